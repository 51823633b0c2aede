#!/usr/bin/env python3
"""rostest (tests/resume.test): an experiment through ROS (roslaunch experiment.launch, ball,
3 trials) is interrupted with SIGINT once its first trial is written; its finished trials stay
in results_dir, and `resume:=true` with the same seed runs only the rest. The test runs both
launches itself, on rostest's master."""
import csv
import json
import os
import shutil
import signal
import subprocess
import time
import unittest
from pathlib import Path

import rospy
import rostest

WAYPOINTS = "[[0.15, 0.25, 0.55], [0.15, 0.05, 0.65], [0.25, -0.1, 0.55]]"


def rows(path: Path) -> list:
    if not path.exists():
        return []
    with path.open() as stream:
        return list(csv.DictReader(stream))


class RosResumeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("resume_test")
        cls.out = Path(rospy.get_param("~results_dir"))
        cls.wall_timeout = float(rospy.get_param("~wall_timeout", 300.0))
        cls.trials = 3

    def launch(self, *extra, log_name):
        args = ["roslaunch", "hybrid_vs", "experiment.launch", "scenario:=ball", f"trials:={self.trials}", "seed:=7",
                "world:=ideal",
                f"results_dir:={self.out}", f"waypoints:={WAYPOINTS}", f"wall_timeout:={self.wall_timeout:.0f}",
                *extra]
        with (self.out.parent / f"{self.out.name}_{log_name}.log").open("w") as log:
            proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.addCleanup(self.stop, proc)
        return proc

    @staticmethod
    def stop(proc):
        """End a launch that is still up (a failed assertion or a timeout), all of its session."""
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=10)

    def test_an_interrupted_experiment_keeps_its_trials_and_resumes(self):
        shutil.rmtree(self.out, ignore_errors=True)
        self.out.mkdir(parents=True)
        trials_csv = self.out / "trials.csv"
        first = self.launch(log_name="first")
        deadline = time.monotonic() + self.wall_timeout
        while not rows(trials_csv) and first.poll() is None and time.monotonic() < deadline:
            time.sleep(0.2)
        self.assertIsNone(first.poll(), "the first launch ended before its first trial was written")
        self.assertTrue(rows(trials_csv), f"no trial written within {self.wall_timeout:.0f} s")
        os.killpg(first.pid, signal.SIGINT)  # as Ctrl-C in the terminal
        first.wait(timeout=60)
        kept = rows(trials_csv)
        self.assertGreaterEqual(len(kept), 1)
        self.assertLess(len(kept), self.trials, "the interruption came too late to leave trials to resume")
        run = json.loads((self.out / "run.json").read_text())
        self.assertEqual((run["scenario"], run["seed"]), ("ball", 7))

        second = self.launch("resume:=true", log_name="resumed")
        self.assertEqual(second.wait(timeout=self.wall_timeout + 60), 0, "the resumed launch failed")
        after = rows(trials_csv)
        self.assertEqual(len(after), self.trials, f"the resumed run wrote {len(after)} of {self.trials} trials")
        self.assertEqual(after[:len(kept)], kept, "the resumed run changed the finished trials")
        self.assertEqual([int(r["trial"]) for r in after], list(range(self.trials)))
        summary = json.loads((self.out / "summary.json").read_text())
        self.assertEqual(summary["trials"], self.trials)
        resumed_log = (self.out.parent / f"{self.out.name}_resumed.log").read_text()
        self.assertIn(f"resuming after {len(kept)} finished trials", resumed_log)
        rospy.loginfo("resume_test: %d trial(s) kept after SIGINT, %d run on resume; success %s", len(kept),
                      self.trials - len(kept), [r["success"] for r in after])


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "resume_test", RosResumeTest)
