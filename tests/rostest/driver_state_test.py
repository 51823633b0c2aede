#!/usr/bin/env python3
"""rostest (tests/driver_state.test): the servo holds on a protective stop and resumes when it
clears, rests at 0 speed scaling without dropping its segment, and converges at 50 %."""
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import waits  # tests/rostest/waits.py
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64
from ur_dashboard_msgs.msg import SafetyMode

RADIUS_M, TOLERANCE_M = 0.04, 0.005


class DriverStateTest(unittest.TestCase):
    def setUp(self):
        rospy.init_node("driver_state_test")
        self.lock = threading.Lock()
        self.diag, self.ball, self.scaling, self.safety = {}, None, [], []
        rospy.Subscriber("/diagnostics", DiagnosticArray, self._on_diag, queue_size=50)
        rospy.Subscriber("/sim/target_truth", PoseStamped, self._on_truth, queue_size=5)
        self.joints = None
        rospy.Subscriber("/joint_states", JointState, lambda m: setattr(self, "joints", np.array(m.position)),
                         queue_size=5)
        rospy.Subscriber("/speed_scaling_factor", Float64, lambda m: self._keep(self.scaling, m.data), queue_size=50)
        rospy.Subscriber("/ur_hardware_interface/safety_mode", SafetyMode,
                         lambda m: self._keep(self.safety, m.mode), queue_size=5)
        self.stop_pub = rospy.Publisher("/sim/set_protective_stop", Bool, queue_size=2, latch=True)
        self.scaling_pub = rospy.Publisher("/sim/set_speed_scaling", Float64, queue_size=2, latch=True)
        self.buffer = tf2_ros.Buffer()
        tf2_ros.TransformListener(self.buffer)
        self.deadline = time.monotonic() + rospy.get_param("~wall_timeout")

    def _keep(self, box, value):
        with self.lock:
            box.append(value)

    def _on_truth(self, msg):
        p = msg.pose.position
        with self.lock:
            self.ball = np.array([p.x, p.y, p.z])

    def _on_diag(self, msg):
        for status in msg.status:
            name = status.name.split(":")[-1].strip()
            with self.lock:
                self.diag[name] = (status.message, {kv.key: kv.value for kv in status.values})

    def wait(self, what, predicate, sim_s=None):
        """Wait (wall-bounded) until predicate() holds, or for sim_s of sim time if given."""
        left = max(1.0, self.deadline - time.monotonic())
        if sim_s is not None:
            waits.wait_sim(sim_s, left)
        else:
            waits.wait_for(predicate, what, left)

    def tip(self):
        try:
            t = self.buffer.lookup_transform("world", "tip", rospy.Time(0), rospy.Duration(0.2)).transform.translation
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
            return None
        return np.array([t.x, t.y, t.z])

    def replanner(self):
        with self.lock:
            return self.diag.get("replanner", ("", {}))

    def bridge_refusals(self):
        with self.lock:
            values = self.diag.get("simulation", ("", {}))[1]
        return int(values.get("refused_trajectory_commands", "0"))

    def test_the_servo_follows_the_drivers_state(self):
        self.stop_pub.publish(Bool(data=True))
        self.wait("the protective stop on /ur_hardware_interface/safety_mode",
                  lambda: self.safety and self.safety[-1] == SafetyMode.PROTECTIVE_STOP)
        self.wait("the tip on tf and the ball's truth", lambda: self.tip() is not None and self.ball is not None)
        self.wait("the replanner holding on the protective stop",
                  lambda: self.replanner()[1].get("driver") == "stopped")
        self.wait("the arm at rest", None, sim_s=1.0)
        start, sent = self.tip(), self.replanner()[1].get("segments_sent")
        self.wait("3 s of sim time", None, sim_s=3.0)
        message, values = self.replanner()
        self.assertIn("protective stop", message)
        self.assertEqual(values.get("segments_sent"), sent, "a segment was sent during the protective stop")
        self.assertLess(np.linalg.norm(self.tip() - start), 1e-3, "the arm moved during a protective stop")

        self.scaling_pub.publish(Float64(data=0.5))
        self.wait("50 % on /speed_scaling_factor", lambda: self.scaling and abs(self.scaling[-1] - 0.5) < 1e-9)
        # a segment sent as the stop came is refused by the halted controller, rightly; from here on none may be
        refused_before = self.bridge_refusals()
        self.stop_pub.publish(Bool(data=False))
        self.wait("the arm moving once the stop clears", lambda: np.linalg.norm(self.tip() - start) > 0.02)
        self.scaling_pub.publish(Float64(data=0.0))
        self.wait("the replanner paused", lambda: self.replanner()[1].get("driver") == "paused")
        self.wait("the arm at rest", None, sim_s=0.5)
        held, sent, q_held = self.tip(), self.replanner()[1].get("segments_sent"), self.joints.copy()
        self.wait("2 s of sim time paused", None, sim_s=2.0)
        rospy.loginfo("driver_state: paused 2 s: the tip moved %.2f mm, the joints %.5f rad",
                      1000 * np.linalg.norm(self.tip() - held), np.abs(self.joints - q_held).max())
        self.assertLess(np.abs(self.joints - q_held).max(), 1e-4, "the joints moved at 0 speed scaling")
        self.assertLess(np.linalg.norm(self.tip() - held), 1e-3, "the arm moved at 0 speed scaling")
        self.assertEqual(self.replanner()[1].get("segments_sent"), sent, "a segment was sent while paused")

        self.scaling_pub.publish(Float64(data=0.5))

        def on_the_ball():
            tip, ball = self.tip(), self.ball
            return tip is not None and abs(np.linalg.norm(tip - ball) - RADIUS_M) < TOLERANCE_M

        since = []

        def settled():   # on the surface for 1 s of sim time on end
            if not on_the_ball():
                since.clear()
                return False
            since.append(rospy.get_time())
            return since[-1] - since[0] >= 1.0

        self.wait("the tip on the ball's surface for 1 s at 50 %", settled)
        values = self.replanner()[1]
        rospy.loginfo("driver_state: replanner %s, bridge refusals %d", values, self.bridge_refusals())
        self.assertEqual(values.get("segments_lost"), "0", values)
        self.assertEqual(self.bridge_refusals() - refused_before, 0, "a segment was refused after the stop cleared")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "driver_state_test", DriverStateTest)
