#!/usr/bin/env python3
"""rostest (tests/master*.test): the Master node alone, fed mocked estimates.

The stereo sensor's camera_info and estimates place the target deep inside the EinH frustum,
then outside it (hybrid_vs/StereoEstimate on /einh/estimate, with its frustum distance); the
Kinects agree except kinect3. Checks /master/mode (latched), /master/target and its source,
/master/selection (mode, target and source in one message), the tf frame `target`,
/master/etoh_cameras and /master/target_lost. With
~expect_einh false (mode:=kinect_only) the Master must stay in EtoH throughout."""
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
import tf2_ros
import waits  # tests/rostest/waits.py
from geometry_msgs.msg import PointStamped
from sensor_msgs.msg import CameraInfo
from std_msgs.msg import Bool, String

from hybrid_vs.config import load_config
from hybrid_vs.msg import MasterSelection, StereoEstimate
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.trackers import Frustum
from hybrid_vs.ros import conversions as conv

WALL_TIMEOUT_S = 20.0
K = np.array([[869.0, 0.0, 360.0], [0.0, 869.0, 240.0], [0.0, 0.0, 1.0]])
TARGET = np.array([0.1, 0.2, 0.5])


class MasterTest(unittest.TestCase):
    def setUp(self):
        rospy.init_node("master_test")
        self.lock = threading.Lock()
        self.got = {"mode": [], "source": [], "cameras": [], "lost": [], "target": [], "selection": []}
        rospy.Subscriber("/master/selection", MasterSelection, self._on_selection, queue_size=50)
        rospy.Subscriber("/master/mode", String, self._store, callback_args="mode")
        rospy.Subscriber("/master/target_source", String, self._store, callback_args="source")
        rospy.Subscriber("/master/etoh_cameras", String, self._store, callback_args="cameras")
        rospy.Subscriber("/master/target_lost", Bool, self._store, callback_args="lost")
        rospy.Subscriber("/master/target", PointStamped, self._store, callback_args="target")
        self.pubs = {name: rospy.Publisher(name, PointStamped, queue_size=10) for name in
                     ["/etoh/target"] + [f"/kinect{i}/target" for i in range(1, 5)]}
        self.estimate_pub = rospy.Publisher("/einh/estimate", StereoEstimate, queue_size=10)
        near, far = load_config("workcell")["stereo"]["range"]
        self.frustum = Frustum.from_intrinsics(PinholeIntrinsics(720, 480, K[0, 0], K[1, 1], K[0, 2], K[1, 2]),
                                               near, far)
        self.info_pub = rospy.Publisher("/stereo/left/camera_info", CameraInfo, queue_size=1, latch=True)
        self.tf = tf2_ros.Buffer()
        tf2_ros.TransformListener(self.tf)

    def _store(self, msg, key):
        with self.lock:
            self.got[key].append(msg.data if hasattr(msg, "data") else conv.point_from_msg(msg))

    def _on_selection(self, msg):
        with self.lock:
            self.got["selection"].append((msg.mode, msg.has_target, msg.source, msg.target_lost))

    def _wait(self, predicate, what):
        def how_far():
            with self.lock:
                return f"{what}: {self.got['mode']} {self.got['cameras'][-1:]}"
        waits.wait_for(lambda: predicate(self.got), how_far, WALL_TIMEOUT_S, lock=self.lock,
                       between=self._publish_round)

    def _publish_round(self):
        now = rospy.get_time()
        for i in range(1, 5):
            offset = np.array([0.3, 0.0, 0.0]) if i == 3 else np.zeros(3)  # kinect3 disagrees
            self.pubs[f"/kinect{i}/target"].publish(conv.point_stamped_msg(TARGET + offset, now, "world"))
        self.pubs["/etoh/target"].publish(conv.point_stamped_msg(TARGET + [0.01, 0.0, 0.0], now, "world"))
        if self.stereo_optical is not None:
            distance = self.frustum.signed_distance(self.stereo_optical)
            self.estimate_pub.publish(conv.stereo_estimate_msg(TARGET, self.stereo_optical, distance, now))

    def test_switching_and_outputs(self):
        expect_einh = rospy.get_param("~expect_einh")
        self.info_pub.publish(conv.camera_info_msg(720, 480, K, 0.0, "stereo_optical_frame"))
        self.stereo_optical = None
        self._wait(lambda g: g["mode"] and g["target"], "the first mode and target")
        with self.lock:
            self.assertEqual(self.got["mode"][0], "EtoH")
        # kinect3 disagrees with the others: left out (once all four have been heard).
        self._wait(lambda g: g["cameras"] and g["cameras"][-1] == "kinect1,kinect2,kinect4", "kinect3 left out")
        with self.lock:
            self.assertIn("etoh", self.got["source"])
        world_T_target = conv.matrix_from_transform(self.tf.lookup_transform("world", "target", rospy.Time(0),
                                                                             rospy.Duration(2.0)))
        self.assertLess(np.linalg.norm(world_T_target[:3, 3] - TARGET), 0.05)
        # Deep inside the frustum (0.30 m on the axis): EinH, unless kinect_only.
        self.stereo_optical = np.array([0.0, 0.0, 0.30])
        if expect_einh:
            self._wait(lambda g: g["mode"][-1] == "EinH", "the switch to EinH")
            self._wait(lambda g: g["source"][-1] == "einh", "EinH estimates on /master/target")
            self._wait(lambda g: g["selection"] and g["selection"][-1][:3] == ("EinH", True, "einh"),
                       "an EinH selection on /master/selection")
            # Just outside the far plane: back to EtoH at once.
            self.stereo_optical = np.array([0.0, 0.0, 0.41])
            self._wait(lambda g: g["mode"][-1] == "EtoH", "the switch back to EtoH")
        else:
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                self._publish_round()
                time.sleep(0.05)
            with self.lock:
                self.assertEqual(set(self.got["mode"]), {"EtoH"}, "kinect_only switched to EinH")
        # Nothing at all for longer than the timeout: the Master says the target is lost.
        deadline = time.monotonic() + WALL_TIMEOUT_S
        while time.monotonic() < deadline:
            with self.lock:
                if self.got["lost"] and self.got["lost"][-1]:
                    break
            time.sleep(0.1)
        with self.lock:
            self.assertTrue(self.got["lost"] and self.got["lost"][-1], f"target_lost: {self.got['lost']}")
            self.assertIn(("EtoH", True, "etoh", False), self.got["selection"])
            self.assertTrue(self.got["selection"][-1][3], "the selection does not say the target is lost")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "master_test", MasterTest)
