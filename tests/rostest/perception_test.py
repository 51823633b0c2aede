#!/usr/bin/env python3
"""rostest (tests/perception.test): estimates of a static ball against the simulator's truth."""
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from geometry_msgs.msg import PointStamped, PoseStamped
from std_msgs.msg import Bool

SOURCES = {f"/kinect{i}/target": 0.050 for i in range(1, 5)}
SOURCES["/etoh/target"] = 0.050
SOURCES["/einh/target"] = 0.020
SAMPLES = 8
WALL_TIMEOUT_S = 150.0


class PerceptionTest(unittest.TestCase):
    def test_static_ball_estimates_against_truth(self):
        rospy.init_node("perception_test")
        lock = threading.Lock()
        got = {topic: [] for topic in SOURCES}
        truth = []
        in_frustum = []

        def on_estimate(msg, topic):
            with lock:
                self.assertEqual(msg.header.frame_id, "world")
                got[topic].append(np.array([msg.point.x, msg.point.y, msg.point.z]))

        def on_truth(msg):
            with lock:
                truth.append(np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z]))

        for topic in SOURCES:
            rospy.Subscriber(topic, PointStamped, on_estimate, callback_args=topic, queue_size=20)
        rospy.Subscriber("/sim/target_truth", PoseStamped, on_truth, queue_size=20)
        rospy.Subscriber("/einh/in_frustum", Bool, lambda m: in_frustum.append(m.data), queue_size=20)

        deadline = time.monotonic() + WALL_TIMEOUT_S
        while time.monotonic() < deadline and not rospy.is_shutdown():
            with lock:
                if truth and all(len(v) >= SAMPLES for v in got.values()):
                    break
            time.sleep(0.1)
        with lock:
            counts = {t: len(v) for t, v in got.items()}
            self.assertTrue(truth, "no /sim/target_truth")
            ball = truth[-1]
            errors = {t: [float(np.linalg.norm(p - ball)) for p in v[-SAMPLES:]] for t, v in got.items()}
        for topic, limit in SOURCES.items():
            self.assertGreaterEqual(counts[topic], SAMPLES, f"{topic}: {counts[topic]} estimates in {WALL_TIMEOUT_S} s")
            median = float(np.median(errors[topic]))
            rospy.loginfo("%s: median error %.1f mm over %d", topic, 1000 * median, len(errors[topic]))
            self.assertLess(median, limit, f"{topic}: median error {1000 * median:.1f} mm, limit {1000 * limit:.0f} mm")
        self.assertTrue(any(in_frustum), "the stereo tracker never reported the ball inside its frustum")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "perception_test", PerceptionTest)
