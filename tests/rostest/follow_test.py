#!/usr/bin/env python3
"""rostest (tests/experiment_follow.test): the follow experiment through ROS (follow_runner)
writes its runs, the servo caught the ball and followed it in EinH on the velocity controller,
and the in-process runner on the same seed, speed and length follows it as closely (each path's
RMS within 5 mm of the other's; a servo that lost the ball is 100 mm and more off). Params:
~speed, ~duration, ~seed, ~results_dir, ~wall_timeout."""
import json
import tempfile
import time
import unittest
from pathlib import Path

import rospy
import rostest
import waits  # tests/rostest/waits.py

from hybrid_vs.experiments import cli

FOLLOWED_MM = 25.0    # a path's RMS below this: the tip followed the ball (lost, it is 100-200 mm off)
AGREE_MM = 5.0


class FollowTest(unittest.TestCase):
    def test_ros_and_inprocess_runners_follow_alike(self):
        rospy.init_node("follow_test")
        out = Path(rospy.get_param("~results_dir"))
        speed, duration = float(rospy.get_param("~speed")), float(rospy.get_param("~duration"))
        seed = int(rospy.get_param("~seed"))
        started = time.time()
        summary_path = out / "summary.json"
        nodes = waits.wait_for_new_file(summary_path, started, rospy.get_param("~wall_timeout"))
        self.assertTrue(waits.is_new(summary_path, started), f"no new {summary_path} within the timeout")
        self.assertIn("/follow_runner", nodes)
        self.assertNotIn("/experiment_runner", nodes)
        ros = json.loads(summary_path.read_text())
        self.assertEqual((ros["runner"], ros["scenario"], ros["speed_mps"]), ("ros", "follow", speed))
        self.assertEqual(ros.get("kinematics"), "nominal", "the arm's model, recorded (no kinematics_file)")
        self.assertEqual([r["path"] for r in ros["runs"]], ["circle", "figure_eight"])
        for run in ros["runs"]:
            self.assertTrue(run["caught"], run)
            self.assertGreater(run["einh_fraction"], 0.9, run)
            self.assertGreater(run["velocity_fraction"], 0.9, run)
            self.assertLess(run["rms_mm"], FOLLOWED_MM, run)
            self.assertLessEqual(run["max_tip_speed_mps"], 0.25 + 1e-3, run)
            # 50 Hz over the scored part (the warm-up left out), a few lost to the pairing of the truths
            self.assertGreater(run["samples"], 0.8 * 50.0 * (duration - 5.0), run)

        with tempfile.TemporaryDirectory() as tmp:
            self.assertEqual(cli.main(["--scenario", "follow", "--controller", "hybrid", "--speed", str(speed),
                                       "--duration", str(duration), "--seed", str(seed), "--world", "ideal",
                                       "--workers", "0", "--out", tmp]), 0)
            inproc = json.loads((Path(tmp) / "summary.json").read_text())
        for r, i in zip(ros["runs"], inproc["runs"]):
            self.assertEqual(r["path"], i["path"])
            self.assertTrue(i["caught"], i)
            self.assertAlmostEqual(r["rms_mm"], i["rms_mm"], delta=AGREE_MM, msg=(r, i))


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "follow_test", FollowTest)
