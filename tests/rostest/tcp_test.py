#!/usr/bin/env python3
"""rostest (tests/tcp.test): calibrate.launch measures the straw's tip with the wrist stereo
through ROS (the bridge holding the marker on the tip, the live stereo topics, the trajectory
action for the wrist turns) and writes what the in-process measurement of the same cell gives, to
within 1 mm."""
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration.io import load_calibration
from hybrid_vs.calibration.procedure import CalibrationParams
from hybrid_vs.calibration.tcp import TcpParams, load_tcp, measure_tcp
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.sim.calibration_cell import SimCell, prepare_cell
from hybrid_vs.sim.simulation import Simulation

MAX_DIFFERENCE_M = 0.001


class TcpThroughRos(unittest.TestCase):
    def test_the_tip_measured_through_ros_is_the_in_process_one(self):
        rospy.init_node("tcp_test")
        output = Path(rospy.get_param("~tcp_output"))
        wall_timeout = float(rospy.get_param("~wall_timeout", 240.0))
        start = time.monotonic()
        params = CalibrationParams()
        sim = Simulation("idle", default_tcp_speed_limit(), seed=int(rospy.get_param("~seed")), render_workers=0,
                         tool="straw")
        try:   # the same cell in-process, meanwhile
            prepare_cell(sim, params)
            in_process = measure_tcp(SimCell(sim), "straw", load_calibration(), load_profiles()[params.profile],
                                     params.marker_radius_m, TcpParams(), params)
        finally:
            sim.close()
        while not output.exists():
            self.assertLess(time.monotonic() - start, wall_timeout,
                            f"calibrate.launch wrote no {output} within {wall_timeout:.0f} s")
            time.sleep(0.5)
        through_ros = load_tcp(output)
        self.assertEqual(through_ros.tool, "straw")
        self.assertEqual(through_ros.frames, in_process.frames)
        difference = float(np.linalg.norm(np.subtract(through_ros.tool0_p_tip_m, in_process.tool0_p_tip_m)))
        rospy.loginfo("tcp_test: through ROS vs in-process: %.2f mm", 1e3 * difference)
        self.assertLess(difference, MAX_DIFFERENCE_M, f"{through_ros} vs {in_process}")
        np.testing.assert_allclose(through_ros.design_tool0_p_tip_m, in_process.design_tool0_p_tip_m, atol=1e-9)


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "tcp_through_ros", TcpThroughRos)
