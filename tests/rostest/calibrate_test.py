#!/usr/bin/env python3
"""rostest (tests/calibrate.test): calibrate.launch calibrates the simulated cell through ROS (the
live topics, /joint_states, the follow_joint_trajectory action, the bridge placing the targets),
and its result agrees with the in-process calibration of the same cell (scripts/calibrate's
procedure on hybrid_vs.sim.calibration_cell) to within 5 mm and 0.5 deg on every frame."""
import json
import math
import time
import unittest
from pathlib import Path

import rospy
import rostest

from hybrid_vs.calibration.io import expected_frames, load_calibration
from hybrid_vs.calibration.procedure import calibration_params
from hybrid_vs.kinematics import pose_error
from hybrid_vs.sim.calibration_cell import run

MAX_TRANSLATION_M = 0.005
MAX_ROTATION_RAD = math.radians(0.5)


class CalibrateThroughRos(unittest.TestCase):
    def test_the_live_calibration_agrees_with_the_in_process_one(self):
        rospy.init_node("calibrate_test")
        output = Path(rospy.get_param("~output"))
        params = calibration_params(int(rospy.get_param("~locations")), int(rospy.get_param("~poses")),
                                    frames_per_location=int(rospy.get_param("~frames_per_location")),
                                    frames_per_pose=int(rospy.get_param("~frames_per_pose")))
        wall_timeout = float(rospy.get_param("~wall_timeout", 600.0))
        start = time.monotonic()
        # the same cell in-process (the bridge's seed and world), meanwhile
        in_process = run(int(rospy.get_param("~seed")), params).calibration()
        report = output.with_suffix(".json")
        while not report.exists():   # written after the calibration itself
            self.assertLess(time.monotonic() - start, wall_timeout,
                            f"calibrate.launch wrote no {report} within {wall_timeout:.0f} s")
            time.sleep(0.5)
        through_ros = load_calibration(output)
        self.assertIsNone(json.loads(report.read_text())["seed"], "a live cell has no simulator seed")
        ours = {f.child: f for f in through_ros.frames}
        self.assertEqual(set(ours), set(expected_frames()))
        worst, differences = [], {}
        for frame in in_process.frames:
            other = ours[frame.child]
            self.assertEqual(other.parent, frame.parent, frame.child)
            differences[frame.child] = pose_error(frame.parent_T_child, other.parent_T_child)
            dp, angle = differences[frame.child]
            worst.append(f"{frame.child}: {1000 * dp:.1f} mm, {math.degrees(angle):.2f} deg")
        self.assertLess(max(dp for dp, _ in differences.values()), MAX_TRANSLATION_M, "; ".join(worst))
        self.assertLess(max(angle for _, angle in differences.values()), MAX_ROTATION_RAD, "; ".join(worst))
        rospy.loginfo("calibrate_test: through ROS vs in-process: %s", "; ".join(worst))


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "calibrate_through_ros", CalibrateThroughRos)
