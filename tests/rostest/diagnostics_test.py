#!/usr/bin/env python3
"""rostest (tests/diagnostics.test): a tracker's input diagnostics judge its camera. Frames at
10 Hz for 6 s: `kinect1 tracker input` OK; then none: ERROR, then STALE (config/diagnostics.yaml)."""
import threading
import time
import unittest

import numpy as np
import rospy
import rostest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import CameraInfo, Image

from hybrid_vs.config import load_config
from hybrid_vs.ros import conversions as conv

FRAME = "kinect1_ir_optical_frame"
K = np.array([[365.0, 0.0, 256.0], [0.0, 365.0, 212.0], [0.0, 0.0, 1.0]])
TASK = "kinect1_tracker: kinect1 tracker input"


class DiagnosticsTest(unittest.TestCase):
    def setUp(self):
        rospy.init_node("diagnostics_test")
        self.lock = threading.Lock()
        self.levels = []   # (wall s, level) of each TASK status
        rospy.Subscriber("/diagnostics", DiagnosticArray, self._on_diagnostics, queue_size=20)
        base = "/kinect1/sd/"
        self.color = rospy.Publisher(base + "image_color_rect", Image, queue_size=2)
        self.depth = rospy.Publisher(base + "image_depth_rect", Image, queue_size=2)
        self.info = rospy.Publisher(base + "camera_info", CameraInfo, queue_size=2, latch=True)

    def _on_diagnostics(self, msg):
        with self.lock:
            self.levels += [(time.monotonic(), s.level) for s in msg.status if s.name == TASK]

    def _publish(self):
        now = rospy.get_time()
        bgr = np.zeros((424, 512, 3), np.uint8)
        self.color.publish(conv.image_msg(bgr, "bgr8", now, FRAME))
        self.depth.publish(conv.image_msg(np.full((424, 512), 1000, np.uint16), "16UC1", now, FRAME))

    def _wait_level(self, level, since, timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not rospy.is_shutdown():
            with self.lock:
                if any(t > since and lv == level for t, lv in self.levels):
                    return time.monotonic()
            time.sleep(0.1)
        with self.lock:
            self.fail(f"no level {level} within {timeout_s} s; levels since: "
                      f"{[lv for t, lv in self.levels if t > since]}")

    def test_ok_then_error_then_stale(self):
        spec = load_config("diagnostics")
        self.info.publish(conv.camera_info_msg(512, 424, K, 0.0, FRAME))
        started = time.monotonic()
        while time.monotonic() < started + 6.0:
            self._publish()
            time.sleep(0.1)
        with self.lock:
            seen = [lv for t, lv in self.levels if t > started + 3.0]
        self.assertIn(DiagnosticStatus.OK, seen, f"never OK while frames came: {seen}")
        stopped = time.monotonic()
        error_at = self._wait_level(DiagnosticStatus.ERROR, stopped, 2.0 * spec["window_s"] + 4.0)
        stale_at = self._wait_level(DiagnosticStatus.STALE, stopped, 2.0 * spec["stale_after_s"] + 4.0)
        self.assertLess(error_at, stale_at, "STALE came before ERROR")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "diagnostics_test", DiagnosticsTest)
