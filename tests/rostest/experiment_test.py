#!/usr/bin/env python3
"""rostest (tests/experiment*.test): the ROS runner's summary, the bag's replay and the
in-process runner agree on a short experiment. Params: ~scenario, ~trials, ~results_dir,
~wall_timeout, ~waypoints (YAML list, or empty for the scenario's own)."""
import csv
import json
import shutil
import subprocess
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
import waits  # tests/rostest/waits.py
import yaml

from hybrid_vs.experiments import analysis, cli

SUMMARY_KEYS = {"scenario", "mode", "runner", "trials", "seed", "success_rate", "median_time_to_goal_s",
                "median_iterations", "median_error_mm", "sim_time_s", "wall_time_s"}


class ExperimentTest(unittest.TestCase):
    def test_ros_runner_bag_and_inprocess_agree(self):
        rospy.init_node("experiment_test")
        out = Path(rospy.get_param("~results_dir"))
        scenario = rospy.get_param("~scenario", "ball")
        trials = int(rospy.get_param("~trials", 2))
        waypoints = yaml.safe_load(rospy.get_param("~waypoints", "") or "null")
        deadline = time.monotonic() + rospy.get_param("~wall_timeout")
        started = time.time()
        summary_path = out / "summary.json"
        waits.wait_for_new_file(summary_path, started, rospy.get_param("~wall_timeout"))
        self.assertTrue(waits.is_new(summary_path, started), f"no new {summary_path} within the timeout")
        ros = json.loads(summary_path.read_text())
        self.assertTrue(SUMMARY_KEYS <= set(ros), f"summary lacks {SUMMARY_KEYS - set(ros)}")
        self.assertEqual((ros["runner"], ros["scenario"], ros["trials"]), ("ros", scenario, trials))
        rows = (out / "trials.csv").read_text().strip().splitlines()
        self.assertEqual(len(rows), trials + 1, rows)

        # Stop the recorder as roslaunch would (SIGINT): the bag must close without a reindex.
        subprocess.run(["rosnode", "kill", "/recorder"], check=True, timeout=30, capture_output=True)
        bag = None
        while time.monotonic() < deadline:
            bags = sorted(b for b in out.glob("hybrid_vs_*.bag") if b.stat().st_mtime >= started)
            if bags and not list(out.glob("*.active")):
                bag = bags[-1]
                break
            time.sleep(0.5)
        self.assertIsNotNone(bag, f"no closed bag in {out}: {list(out.iterdir())}")
        info = subprocess.run(["rosbag", "info", str(bag)], capture_output=True, text=True, timeout=60)
        self.assertEqual(info.returncode, 0, info.stderr)
        replayed = analysis.analyse(bag, out / "from_bag")
        self.assertEqual(replayed["trials"], ros["trials"])
        self.assertEqual(replayed["success_rate"], ros["success_rate"])
        if ros["median_time_to_goal_s"] is not None:
            self.assertAlmostEqual(replayed["median_time_to_goal_s"], ros["median_time_to_goal_s"], delta=0.3)

        # The in-process runner on the same seed and waypoints.
        # the .test files run the graph in the ideal world (world:=ideal); so does the in-process run
        args = ["--scenario", scenario, "--mode", "hybrid", "--trials", str(trials), "--seed", str(ros["seed"]),
                "--world", "ideal"]
        if waypoints is not None:
            wp_file = out / "waypoints.yaml"
            wp_file.write_text(yaml.safe_dump(waypoints))
            args += ["--waypoints", str(wp_file)]
        inprocess_dir = out / "inprocess"
        shutil.rmtree(inprocess_dir, ignore_errors=True)
        self.assertEqual(cli.main(args + ["--out", str(inprocess_dir), "--workers", "0"]), 0)
        inproc = json.loads((inprocess_dir / "summary.json").read_text())
        # both record the model of the arm they ran on (the launch's kinematics_file: none here)
        self.assertEqual((ros.get("kinematics"), inproc.get("kinematics")), ("nominal", "nominal"))
        rospy.loginfo("success: ros %.2f, bag %.2f, in-process %.2f; time to goal: ros %s, in-process %s",
                      ros["success_rate"], replayed["success_rate"], inproc["success_rate"],
                      ros["median_time_to_goal_s"], inproc["median_time_to_goal_s"])
        # The runners agree on what the servo did: each trial converged onto the goal. A ball
        # trial that converged onto the surface and failed only the push rule counts as converged:
        # the first approach's transient into the ball is where the runners' timings part (README,
        # "Where we fall short"); the strict success rates are logged above.
        def converged(folder):
            rows = list(csv.DictReader((folder / "trials.csv").open()))
            return np.mean([r["time_to_goal_s"] != ""
                            and (r["success"] == "1" or r["note"].startswith("pushed the ball"))
                            for r in rows])
        ros_ok, inproc_ok = converged(out), converged(inprocess_dir)
        rospy.loginfo("converged: ros %.2f, in-process %.2f", ros_ok, inproc_ok)
        self.assertLessEqual(abs(inproc_ok - ros_ok), 0.15)
        self.assertGreaterEqual(ros_ok, 0.5)


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "experiment_test", ExperimentTest)
