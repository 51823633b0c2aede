#!/usr/bin/env python3
"""rostest (tests/experiment_tracking.test): a tracking experiment through ROS (tracking_runner)
writes its results, no servo ran, and the in-process runner on the same seed and world gives
the same trials within a millimetre. Params: ~scenario, ~trials, ~seed, ~results_dir,
~wall_timeout."""
import csv
import json
import tempfile
import time
import unittest
from pathlib import Path

import rospy
import rostest
import waits  # tests/rostest/waits.py

from hybrid_vs.experiments import cli

SUMMARY_KEYS = {"scenario", "mode", "runner", "trials", "seed", "success_rate", "median_error_mm",
                "sim_time_s", "wall_time_s"}


class TrackingTest(unittest.TestCase):
    def test_ros_and_inprocess_runners_agree(self):
        rospy.init_node("tracking_test")
        out = Path(rospy.get_param("~results_dir"))
        scenario = rospy.get_param("~scenario")
        trials, seed = int(rospy.get_param("~trials")), int(rospy.get_param("~seed"))
        started = time.time()
        summary_path = out / "summary.json"
        nodes = waits.wait_for_new_file(summary_path, started, rospy.get_param("~wall_timeout"))
        self.assertTrue(waits.is_new(summary_path, started), f"no new {summary_path} within the timeout")
        self.assertIn("/tracking_runner", nodes)
        self.assertFalse({"/master", "/replanner", "/experiment_runner"} & nodes, sorted(nodes))
        ros = json.loads(summary_path.read_text())
        self.assertTrue(SUMMARY_KEYS <= set(ros), f"summary lacks {SUMMARY_KEYS - set(ros)}")
        self.assertEqual((ros["runner"], ros["scenario"], ros["trials"]), ("ros", scenario, trials))
        self.assertEqual(ros.get("kinematics"), "nominal", "the arm's model, recorded (no kinematics_file)")
        ros_rows = list(csv.DictReader((out / "trials.csv").open()))
        self.assertEqual(len(ros_rows), trials)
        self.assertTrue(all(int(r["detections"]) > 0 for r in ros_rows), ros_rows)

        with tempfile.TemporaryDirectory() as tmp:
            self.assertEqual(cli.main(["--scenario", scenario, "--trials", str(trials), "--seed", str(seed),
                                       "--world", "ideal", "--workers", "0", "--out", tmp]), 0)
            inproc_rows = list(csv.DictReader((Path(tmp) / "trials.csv").open()))
        for r, i in zip(ros_rows, inproc_rows):
            self.assertEqual(r["success"], i["success"], (r, i))
            self.assertAlmostEqual(float(r["error_mm"]), float(i["error_mm"]), delta=1.0, msg=(r, i))


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "tracking_test", TrackingTest)
