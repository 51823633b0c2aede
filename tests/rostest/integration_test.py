#!/usr/bin/env python3
"""rostest (tests/integration.test): the whole workcell of workcell.launch on the ball scenario.

- every node of CONTRACT.md is up, and every topic that streams is live at its rate (sim time);
- tf gives world -> tip, world -> kinect{i}_ir_optical_frame, world -> stereo_optical_frame and
  world -> target;
- the servo touches the moving ball (the tip within 5 mm of its true surface) and the Master
  switches to EinH and back to EtoH when the ball moves on;
- every node of ours reports on /diagnostics, with its rates where it has any;
- no process of the graph listens beyond loopback (ss), since ROS 1 has no authentication.
"""
import re
import subprocess
import threading
import time
import unittest
import xmlrpc.client

import numpy as np
import rosgraph
import rosnode
import rospy
import rostest
import tf2_ros
import waits  # tests/rostest/waits.py
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String
from stereo_msgs.msg import DisparityImage
from visualization_msgs.msg import MarkerArray

from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES

SIM = load_config("sim")
MASTER = load_config("master")
NODES = (["/pybullet_bridge", "/robot_state_publisher", "/calibration_publisher", "/etoh_fusion", "/stereo_tracker",
          "/master", "/replanner"] + [f"/{k}_tracker" for k in KINECT_NAMES])
RATES = {  # topic: (type, expected Hz of sim time); each must reach half of it
    "/clock": (Clock, SIM["clock_rate"]),
    "/joint_states": (JointState, SIM["joint_state_rate"]),
    "/sim/target_truth": (PoseStamped, SIM["truth_rate"]),
    "/stereo/left/image_rect_color": (Image, SIM["stereo"]["rate"]),
    "/stereo/left/camera_info": (CameraInfo, SIM["stereo"]["rate"]),
    "/stereo/disparity": (DisparityImage, SIM["stereo"]["rate"]),
    "/etoh/target": (PointStamped, SIM["kinect"]["rate"]),
    "/master/target": (PointStamped, MASTER["rate_hz"]),  # one per decision while there is a target
    "/hybrid_vs/markers": (MarkerArray, 1.0),
    "/diagnostics": (DiagnosticArray, 1.0),
}
for _k in KINECT_NAMES:
    RATES[f"/{_k}/sd/image_color_rect"] = (Image, SIM["kinect"]["rate"])
    RATES[f"/{_k}/sd/image_depth_rect"] = (Image, SIM["kinect"]["rate"])
    RATES[f"/{_k}/sd/camera_info"] = (CameraInfo, SIM["kinect"]["rate"])
DIAGNOSED = {  # node: a key its status must carry
    "pybullet_bridge": "real_time_factor_measured", "etoh_fusion": "fused_hz", "stereo_tracker": "frames_hz",
    "master": "targets_hz", "replanner": "segments_hz", "calibration_publisher": "calibration_file",
    **{f"{k}_tracker": "frames_hz" for k in KINECT_NAMES}}
FRAMES = (["tip", "stereo_optical_frame", "target"] + [f"{k}_ir_optical_frame" for k in KINECT_NAMES]
          + [f"{k}_rgb_optical_frame" for k in KINECT_NAMES])
COUNT_WINDOW_S = 4.0  # sim s over which the rates are counted


class IntegrationTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("integration_test")
        cls.wall_timeout = float(rospy.get_param("~wall_timeout", 240.0))
        cls.lock = threading.Lock()
        cls.arrivals = {topic: [] for topic in RATES}
        cls.modes, cls.truth = [], None
        for topic, (kind, _) in RATES.items():
            rospy.Subscriber(topic, kind, cls._on_msg, callback_args=topic, queue_size=20)
        rospy.Subscriber("/master/mode", String, cls._on_mode, queue_size=20)
        cls.diagnosed = {}
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls._on_diagnostics, queue_size=50)
        cls.tf = tf2_ros.Buffer()
        cls.listener = tf2_ros.TransformListener(cls.tf)

    @classmethod
    def _on_msg(cls, msg, topic):
        with cls.lock:
            cls.arrivals[topic].append(rospy.get_time())
            if topic == "/sim/target_truth":
                p = msg.pose.position
                cls.truth = np.array([p.x, p.y, p.z])

    @classmethod
    def _on_diagnostics(cls, msg):
        with cls.lock:
            for status in msg.status:
                node = status.name.split(":")[0].strip()
                cls.diagnosed.setdefault(node, set()).update(kv.key for kv in status.values)

    @classmethod
    def _on_mode(cls, msg):
        with cls.lock:
            if not cls.modes or cls.modes[-1] != msg.data:
                cls.modes.append(msg.data)

    def _wait(self, predicate, what):
        """Wait (wall s) until predicate(); fail naming ``what`` (a string, or a callable for one
        that says how far it got)."""
        waits.wait_for(predicate, what, self.wall_timeout)

    def _tip(self):
        try:
            t = self.tf.lookup_transform("world", "tip", rospy.Time(0), rospy.Duration(0.1)).transform.translation
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
            return None
        return np.array([t.x, t.y, t.z])

    def test_1_every_node_is_up_and_every_topic_at_its_rate(self):
        self._wait(lambda: rospy.get_time() > 2.0, "2 s of sim time")
        names = set(rosnode.get_node_names())
        for node in NODES:
            self.assertIn(node, names, f"{node} is not up")
        start = rospy.get_time()
        self._wait(lambda: rospy.get_time() > start + COUNT_WINDOW_S, f"{COUNT_WINDOW_S} s of sim time")
        end = rospy.get_time()
        with self.lock:
            counts = {topic: sum(start <= t <= end for t in times) for topic, times in self.arrivals.items()}
        slow = {topic: round(counts[topic] / (end - start), 1) for topic, (_, hz) in RATES.items()
                if counts[topic] / (end - start) < 0.5 * hz}
        rospy.loginfo("rates over %.1f s of sim time: %s", end - start,
                      {t: round(c / (end - start), 1) for t, c in counts.items()})
        self.assertFalse(slow, f"topics below half their rate (Hz): {slow}")

    def test_2_tf_gives_every_frame_in_world(self):
        missing = {}
        for frame in FRAMES:
            deadline = time.monotonic() + 30.0
            while True:
                try:
                    self.tf.lookup_transform("world", frame, rospy.Time(0), rospy.Duration(0.2))
                    break
                except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException) as err:
                    if time.monotonic() > deadline:
                        missing[frame] = str(err)
                        break
        self.assertFalse(missing, f"no tf world -> {missing}")

    def test_3_the_servo_touches_the_ball_and_switches_to_einh_and_back(self):
        radius = float(rospy.get_param("~radius", 0.04))
        tolerance = float(rospy.get_param("~tolerance", 0.005))
        best = [float("inf")]

        def touched_then_back():
            tip = self._tip()
            with self.lock:
                ball, modes = self.truth, list(self.modes)
            if tip is not None and ball is not None:
                best[0] = min(best[0], abs(float(np.linalg.norm(tip - ball)) - radius))
            return best[0] < tolerance and modes[:1] == ["EtoH"] and "EinH" in modes and modes[-1] == "EtoH" \
                and len(modes) >= 3
        self._wait(touched_then_back, lambda: f"a touch within {1000 * tolerance:.0f} mm and EtoH -> EinH -> EtoH "
                                              f"(closest {1000 * best[0]:.1f} mm, modes {self.modes})")
        rospy.loginfo("closest to the ball's surface %.1f mm; modes %s", 1000 * best[0], self.modes)

    def test_4_every_node_reports_on_diagnostics(self):
        def all_in():
            with self.lock:
                return all(key in self.diagnosed.get(node, ()) for node, key in DIAGNOSED.items())
        self._wait(all_in, lambda: "diagnostics from " + ", ".join(
            f"{n} ({k})" for n, k in DIAGNOSED.items() if k not in self.diagnosed.get(n, ())))

    def test_5_nothing_listens_beyond_loopback(self):
        pids = {rosgraph.Master("/integration_test").getPid()}
        for node in rosnode.get_node_names():
            uri = rosnode.get_api_uri(rosgraph.Master("/integration_test"), node, skip_cache=True)
            if not uri:
                continue
            try:
                code, _msg, pid = xmlrpc.client.ServerProxy(uri).getPid("/integration_test")
            except ConnectionRefusedError:
                # exited since the master listed it (a finished hztest): it listens on nothing
                rospy.loginfo("%s at %s has exited; not checked", node, uri)
                continue
            if code == 1:
                pids.add(int(pid))
        self.assertGreater(len(pids), len(NODES), f"pids of the graph: {pids}")
        sockets = subprocess.run(["ss", "-Hltnp"], capture_output=True, text=True, timeout=30, check=True).stdout
        open_to_all, checked = [], 0
        for line in sockets.splitlines():
            owners = {int(p) for p in re.findall(r"pid=(\d+)", line)}
            if not owners & pids:
                continue
            checked += 1
            address = line.split()[3].rsplit(":", 1)[0].strip("[]")
            if not re.fullmatch(r"127(\.\d+){3}|::1", address):
                open_to_all.append(line)
        self.assertGreater(checked, len(NODES), f"too few of the graph's sockets found by ss:\n{sockets}")
        self.assertFalse(open_to_all, "the graph listens beyond loopback:\n" + "\n".join(open_to_all))

if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "integration_test", IntegrationTest)
