#!/usr/bin/env python3
"""rostest (tests/faults.test): a killed Kinect tracker is respawned and fusion goes on
meanwhile; stale tf makes the stereo tracker refuse its frames and the Master go back from EinH to EtoH."""
import subprocess
import threading
import time
import unittest

import rosnode
import rospy
import rostest
import waits  # tests/rostest/waits.py
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from std_msgs.msg import String


class RosFaultsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("faults_test")
        cls.wall_timeout = float(rospy.get_param("~wall_timeout", 120.0))
        cls.lock = threading.Lock()
        cls.times = {"/etoh/target": [], "/kinect1/target": [], "/einh/target": []}
        cls.mode = None
        cls.stereo_diag = {}
        for topic in cls.times:
            rospy.Subscriber(topic, PointStamped, cls._on_point, callback_args=topic, queue_size=20)
        rospy.Subscriber("/master/mode", String, cls._on_mode, queue_size=5)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls._on_diag, queue_size=20)

    @classmethod
    def _on_point(cls, _msg, topic):
        with cls.lock:
            cls.times[topic].append(time.monotonic())

    @classmethod
    def _on_mode(cls, msg):
        with cls.lock:
            cls.mode = msg.data

    @classmethod
    def _on_diag(cls, msg):
        for status in msg.status:
            if status.name.startswith("stereo_tracker") and not status.name.endswith(" input"):
                with cls.lock:
                    cls.stereo_diag = {"message": status.message, **{kv.key: kv.value for kv in status.values}}

    def _wait(self, predicate, what):
        waits.wait_for(predicate, what, self.wall_timeout, poll_s=0.1, lock=self.lock)

    def count_since(self, topic, since):
        with self.lock:
            return sum(t >= since for t in self.times[topic])

    def test_1_a_killed_kinect_tracker_is_respawned_and_fusion_goes_on(self):
        self._wait(lambda: len(self.times["/kinect1/target"]) > 3 and len(self.times["/etoh/target"]) > 3,
                   "kinect1 and fusion estimates")
        killed = time.monotonic()
        subprocess.run(["rosnode", "kill", "/kinect1_tracker"], check=True, timeout=30, capture_output=True)
        time.sleep(0.5)
        self.assertNotIn("/kinect1_tracker", rosnode.get_node_names(), "the tracker is still up after the kill")
        self._wait(lambda: "/kinect1_tracker" in rosnode.get_node_names(), "the respawned kinect1_tracker")
        back = time.monotonic()
        fused_meanwhile = self.count_since("/etoh/target", killed) - self.count_since("/etoh/target", back)
        self.assertGreater(fused_meanwhile, 0, "fusion published nothing while kinect1's tracker was down")
        self._wait(lambda: sum(t >= back for t in self.times["/kinect1/target"]) > 0,
                   "kinect1 estimates from the respawned tracker")
        rospy.loginfo("kinect1_tracker back after %.1f s wall; %d fused estimates meanwhile", back - killed,
                      fused_meanwhile)

    def test_2_stale_tf_is_refused_and_the_master_uses_etoh(self):
        self._wait(lambda: len(self.times["/einh/target"]) > 3 and self.mode == "EinH",
                   lambda: f"stereo estimates and the Master in EinH (mode {self.mode})")
        with self.lock:
            refused_before = int(self.stereo_diag.get("no_detection_no_tf", 0))
        subprocess.run(["rosnode", "kill", "/robot_state_publisher"], check=True, timeout=30, capture_output=True)
        stale = time.monotonic()
        self._wait(lambda: int(self.stereo_diag.get("no_detection_no_tf", 0)) > refused_before,
                   lambda: f"the stereo tracker to refuse frames for want of tf (diagnostics {self.stereo_diag})")
        time.sleep(2.0)
        quiet_from = time.monotonic()
        time.sleep(3.0)
        self.assertEqual(self.count_since("/einh/target", quiet_from), 0, "stereo estimates on stale tf")
        self._wait(lambda: self.mode == "EtoH", lambda: f"the Master in EtoH (mode {self.mode})")
        rospy.loginfo("stale tf: stereo tracker says %r %.1f s after the kill", self.stereo_diag.get("message"),
                      time.monotonic() - stale)


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "faults_test", RosFaultsTest)
