#!/usr/bin/env python3
"""rostest (tests/malformed.test): malformed messages (a wrong frame, a wrong size or encoding,
NaN, a value out of range, a stamp in the future) on every topic that the package's nodes
subscribe to, during an experiment. Every one is refused and counted on /diagnostics by each
subscriber, which logs a line that names the topic; no callback raises (no traceback on
/rosout); no node dies or restarts; the servo goes on, and every trial is written and touches
the ball.

The Bool topics (/master/target_lost, /replanner/enabled) are left out: a Bool
has no malformed value."""
import csv
import math
import threading
import time
import unittest
import xmlrpc.client
from pathlib import Path

import rosgraph
import rospy
import rostest
import waits  # tests/rostest/waits.py
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rosgraph_msgs.msg import Log
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray, Header, String
from stereo_msgs.msg import DisparityImage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybrid_vs.msg import MasterSelection, StereoEstimate, TrialStageActionGoal, TrialStageGoal

JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint",
          "wrist_3_joint"]
NAN = math.nan
KINECTS = ["kinect1", "kinect2", "kinect3", "kinect4"]


FUTURE_S = 100.0  # the stamp of the "in the future" cases, s ahead of now


def header(frame, stamp=None):
    return Header(stamp=stamp if stamp is not None else rospy.Time.now(), frame_id=frame)


def point(frame, xyz, ahead_s=0.0):
    msg = PointStamped(header=header(frame, rospy.Time.now() + rospy.Duration(ahead_s)))
    msg.point.x, msg.point.y, msg.point.z = xyz
    return msg


def image(frame, encoding, width, height, channels_bytes, data_bytes=None, ahead_s=0.0):
    step = width * channels_bytes
    size = step * height if data_bytes is None else data_bytes
    return Image(header=header(frame, rospy.Time.now() + rospy.Duration(ahead_s)), height=height, width=width,
                 encoding=encoding, is_bigendian=0, step=step,
                 data=bytes(size))


def info(frame, fx, width=512, height=424, cx=None):
    cx = width / 2.0 if cx is None else cx
    return CameraInfo(header=header(frame), width=width, height=height,
                      K=[fx, 0.0, cx, 0.0, fx, height / 2.0, 0.0, 0.0, 1.0])


def disparity(frame, f, encoding="32FC1", width=720, height=480):
    msg = DisparityImage(header=header(frame), f=f, T=0.06, min_disparity=1.0, max_disparity=128.0, delta_d=0.1)
    msg.image = image(frame, encoding, width, height, 4 if encoding == "32FC1" else 2)
    return msg


def joints(names, positions, stamp_s=0.5):
    # An old stamp, so that robot_state_publisher's tf from it falls outside every tf cache. (No
    # case here is stamped in the future: robot_state_publisher, not ours, would put the arm's tf
    # there; tests/unit/test_conversions.py covers the nodes' check.)
    return JointState(header=header("", rospy.Time.from_sec(stamp_s)), name=list(names), position=list(positions),
                      velocity=[0.0] * len(positions))


def trajectory(names, positions):
    msg = JointTrajectory(joint_names=list(names))
    msg.points = [JointTrajectoryPoint(positions=list(positions), time_from_start=rospy.Duration(1.0))]
    return msg


POINT_CASES = [("a wrong frame", lambda: point("base_link", (0.3, 0.0, 0.5))),
               ("NaN", lambda: point("world", (NAN, 0.0, 0.5))),
               ("out of range", lambda: point("world", (0.3, 250.0, 0.5))),
               ("a stamp in the future", lambda: point("world", (0.3, 0.0, 0.5), FUTURE_S))]


def estimate(frame, world, optical=(0.0, 0.0, 0.3), distance=0.05, ahead_s=0.0):
    msg = StereoEstimate(header=header(frame, rospy.Time.now() + rospy.Duration(ahead_s)),
                         frustum_distance_m=distance)
    msg.position_world.x, msg.position_world.y, msg.position_world.z = world
    msg.position_optical.x, msg.position_optical.y, msg.position_optical.z = optical
    return msg


def selection(frame, xyz, mode="EtoH", ahead_s=0.0):
    msg = MasterSelection(header=header(frame, rospy.Time.now() + rospy.Duration(ahead_s)), mode=mode,
                          has_target=True, source="etoh", target_lost=False)
    msg.position.x, msg.position.y, msg.position.z = xyz
    return msg


ESTIMATE_CASES = [("a wrong frame", lambda: estimate("base_link", (0.3, 0.0, 0.5))),
                  ("NaN", lambda: estimate("world", (NAN, 0.0, 0.5))),
                  ("an optical point out of range", lambda: estimate("world", (0.3, 0.0, 0.5), (0.0, 0.0, -400.0))),
                  ("a NaN distance", lambda: estimate("world", (0.3, 0.0, 0.5), distance=NAN)),
                  ("a stamp in the future", lambda: estimate("world", (0.3, 0.0, 0.5), ahead_s=FUTURE_S))]
SELECTION_CASES = [("a wrong frame", lambda: selection("base_link", (0.3, 0.0, 0.5))),
                   ("NaN", lambda: selection("world", (NAN, 0.0, 0.5))),
                   ("an unknown mode", lambda: selection("world", (0.3, 0.0, 0.5), mode="Both")),
                   ("a stamp in the future", lambda: selection("world", (0.3, 0.0, 0.5), ahead_s=FUTURE_S))]


def trial_goal(trial, phase):
    """A sim/trial action goal, as actionlib's client would send it (its own goal id)."""
    msg = TrialStageActionGoal()
    msg.header.stamp = rospy.Time.now()
    msg.goal_id.stamp = msg.header.stamp
    msg.goal_id.id = f"malformed-{trial}-{phase}-{time.monotonic_ns()}"
    msg.goal = TrialStageGoal(trial=trial, phase=phase)
    return msg


def cases():
    """(topic, message class, [(what, message factory)], the nodes that must refuse it)."""
    out = []
    for cam in KINECTS:
        out.append((f"/{cam}/target", PointStamped, POINT_CASES, ["/etoh_fusion", "/master"]))
    out.append(("/etoh/target", PointStamped, POINT_CASES, ["/master"]))
    out.append(("/einh/estimate", StereoEstimate, ESTIMATE_CASES, ["/master"]))
    out.append(("/master/target", PointStamped, POINT_CASES, ["/experiment_runner"]))
    out.append(("/master/selection", MasterSelection, SELECTION_CASES, ["/replanner"]))
    out.append(("/sim/goal_truth", PointStamped, POINT_CASES, ["/experiment_runner"]))
    out.append(("/sim/tip_truth", PointStamped, POINT_CASES, ["/experiment_runner"]))
    out.append(("/sim/demonstrator/arrived", PointStamped, POINT_CASES, ["/experiment_runner"]))
    k1 = "kinect1_ir_optical_frame"
    out.append(("/kinect1/sd/image_color_rect", Image,
                [("a wrong frame", lambda: image("kinect2_ir_optical_frame", "bgr8", 512, 424, 3)),
                 ("a wrong encoding", lambda: image(k1, "mono8", 512, 424, 1)),
                 ("a wrong size", lambda: image(k1, "bgr8", 64, 48, 3)),
                 ("truncated data", lambda: image(k1, "bgr8", 512, 424, 3, data_bytes=100)),
                 ("a stamp in the future", lambda: image(k1, "bgr8", 512, 424, 3, ahead_s=FUTURE_S))],
                ["/kinect1_tracker"]))
    out.append(("/kinect1/sd/image_depth_rect", Image,
                [("a wrong frame", lambda: image("world", "16UC1", 512, 424, 2)),
                 ("a wrong encoding", lambda: image(k1, "32FC1", 512, 424, 4)),
                 ("a wrong size", lambda: image(k1, "16UC1", 100, 10, 2))], ["/kinect1_tracker"]))
    out.append(("/kinect1/sd/camera_info", CameraInfo,
                [("a wrong frame", lambda: info("kinect3_ir_optical_frame", 365.0)),
                 ("NaN", lambda: info(k1, NAN)), ("out of range", lambda: info(k1, -365.0)),
                 ("a wrong size", lambda: info(k1, 365.0, width=0)),
                 ("the principal point outside", lambda: info(k1, 365.0, cx=900.0)),
                 ("another size than the sensor's", lambda: info(k1, 365.0, width=640, height=480))],
                ["/kinect1_tracker"]))
    st = "stereo_optical_frame"
    out.append(("/stereo/left/image_rect_color", Image,
                [("a wrong frame", lambda: image("tool0", "bgr8", 720, 480, 3)),
                 ("a wrong size", lambda: image(st, "bgr8", 320, 240, 3)),
                 ("truncated data", lambda: image(st, "bgr8", 720, 480, 3, data_bytes=7))], ["/stereo_tracker"]))
    out.append(("/stereo/disparity", DisparityImage,
                [("a wrong frame", lambda: disparity("tool0", 500.0)), ("NaN", lambda: disparity(st, NAN)),
                 ("a wrong encoding", lambda: disparity(st, 500.0, "16UC1")),
                 ("a wrong size", lambda: disparity(st, 500.0, width=32, height=24))], ["/stereo_tracker"]))
    out.append(("/stereo/left/camera_info", CameraInfo,
                [("a wrong frame", lambda: info("tool0", 500.0, 720, 480)), ("NaN", lambda: info(st, NAN, 720, 480)),
                 ("out of range", lambda: info(st, 0.0, 720, 480))], ["/stereo_tracker", "/master"]))
    out.append(("/master/etoh_cameras", String,
                [("an unknown camera", lambda: String(data="kinect1,kinect9")), ("empty", lambda: String(data=""))],
                ["/etoh_fusion"]))
    out.append(("/master/mode", String, [("an unknown mode", lambda: String(data="EyeToNowhere"))],
                ["/experiment_runner"]))
    out.append(("/sim/trial/goal", TrialStageActionGoal,
                [("a negative trial", lambda: trial_goal(-1, TrialStageGoal.BEGIN)),
                 ("an unknown phase", lambda: trial_goal(3, 7))],
                ["/pybullet_bridge"]))
    out.append(("/scaled_pos_joint_traj_controller/command", JointTrajectory,
                [("NaN", lambda: trajectory(JOINTS, [0.0, -1.5, NAN, -1.5, 1.57, 0.0])),
                 ("a wrong size", lambda: trajectory(JOINTS[:5], [0.0, -1.5, 1.5, -1.5, 1.57])),
                 ("an unknown joint", lambda: trajectory(JOINTS[:5] + ["wrist_4_joint"], [0.0] * 6))],
                ["/pybullet_bridge", "/experiment_runner", "/safety"]))
    out.append(("/joint_group_vel_controller/command", Float64MultiArray,
                [("a wrong size", lambda: Float64MultiArray(data=[0.01] * 3)),
                 ("NaN", lambda: Float64MultiArray(data=[0.0, 0.0, NAN, 0.0, 0.0, 0.0])),
                 ("out of range", lambda: Float64MultiArray(data=[9.0] * 6))], ["/pybullet_bridge", "/safety"]))
    bad_joints = [("NaN", lambda: joints(JOINTS, [0.0, -1.5, NAN, -1.5, 1.57, 0.0])),
                  ("a wrong size", lambda: joints(JOINTS, [0.0] * 5)),
                  ("a missing joint", lambda: joints(JOINTS[:5], [0.0] * 5)),
                  ("a joint named twice", lambda: joints(JOINTS + JOINTS[:1], [0.0, -1.5, 1.5, -1.5, 1.57, 0.0, 0.0])),
                  ("out of range", lambda: joints(JOINTS, [0.0, -1.5, 40.0, -1.5, 1.57, 0.0]))]
    out.append(("/joint_states", JointState, bad_joints, ["/replanner"]))
    # the safety node reads the driver's own joint states, in its namespace (malformed.test)
    out.append(("/malformed_test_driver/joint_states", JointState, bad_joints, ["/safety"]))
    return out


class MalformedInputTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("malformed_test")
        cls.wall_timeout = float(rospy.get_param("~wall_timeout", 120.0))
        cls.results_dir = Path(rospy.get_param("~results_dir"))
        cls.trials = int(rospy.get_param("~trials"))
        cls.lock = threading.Lock()
        cls.logs = []  # (node, level, text)
        cls.targets = []  # wall s of each /master/target
        cls.refused = {}  # diagnostic status name -> the sum of its refused_* values
        rospy.Subscriber("/rosout", Log, cls._on_log, queue_size=2000)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls._on_diagnostics, queue_size=50)
        rospy.Subscriber("/master/target", PointStamped, cls._on_target, queue_size=20)
        cls.master = rosgraph.Master("/malformed_test")

    @classmethod
    def _on_log(cls, msg):
        with cls.lock:
            cls.logs.append((msg.name, msg.level, msg.msg))

    @classmethod
    def _on_diagnostics(cls, msg):
        with cls.lock:
            for status in msg.status:
                cls.refused[status.name] = sum(int(kv.value) for kv in status.values if kv.key.startswith("refused_"))

    def refused_by(self, node):
        """The refusals a node reports on /diagnostics (its statuses are named "node: task")."""
        with self.lock:
            return sum(n for name, n in self.refused.items() if name.startswith(node[1:] + ":"))

    @classmethod
    def _on_target(cls, _msg):
        with cls.lock:
            cls.targets.append(time.monotonic())

    def _wait(self, predicate, what, timeout_s=None):
        waits.wait_for(predicate, what, timeout_s or self.wall_timeout, poll_s=0.1)

    def _subscribers(self):
        _pubs, subs, _srvs = self.master.getSystemState()
        return {topic: set(nodes) for topic, nodes in subs}

    def _pids(self, nodes):
        pids = {}
        for node in nodes:
            uri = self.master.lookupNode(node)
            _code, _text, pid = xmlrpc.client.ServerProxy(uri).getPid("/malformed_test")
            pids[node] = pid
        return pids

    def _refused(self, node, topic):
        with self.lock:
            return any(name == node and level >= Log.WARN and "refused" in text and topic in text
                       for name, level, text in self.logs)

    def test_malformed_input_is_refused_on_every_subscribed_topic(self):
        # The runner's topics first: it ends with the experiment, and its count must reach
        # /diagnostics (once a second) before it does.
        all_cases = sorted(cases(), key=lambda case: "/experiment_runner" not in case[3])
        # Fuzz while the experiment runs: wait until every subscriber is up.
        need = {topic: set(nodes) for topic, _cls, _msgs, nodes in all_cases}
        self._wait(lambda: all(nodes <= self._subscribers().get(topic, set()) for topic, nodes in need.items()),
                   lambda: "the subscribers: missing " + str({t: sorted(n - self._subscribers().get(t, set()))
                                                               for t, n in need.items()
                                                               if not n <= self._subscribers().get(t, set())}))
        nodes = sorted(set().union(*need.values()) | {"/kinect2_tracker", "/kinect3_tracker", "/kinect4_tracker"})
        pids_before = self._pids(nodes)
        subscribers = sorted(set().union(*need.values()))
        self._wait(lambda: all(any(name.startswith(n[1:] + ":") for name in self.refused) for n in subscribers),
                   "every subscriber's diagnostics", timeout_s=30.0)
        refused_before = {n: self.refused_by(n) for n in subscribers}
        expected = {n: 0 for n in subscribers}
        publishers = {topic: rospy.Publisher(topic, cls, queue_size=50) for topic, cls, _msgs, _n in all_cases}
        self._wait(lambda: all(publishers[t].get_num_connections() >= len(n) for t, n in need.items()),
                   "the test's publishers to connect", timeout_s=30.0)
        sent = 0
        for topic, cls, msgs, topic_nodes in all_cases:
            for _repeat in range(2):
                for _what, make in msgs:
                    publishers[topic].publish(make())
                    sent += 1
                    for n in topic_nodes:
                        expected[n] += 1
                    # Well apart: the subscribers keep short queues (images: 2 of about 1 MB).
                    time.sleep(0.3 if cls in (Image, DisparityImage) else 0.1)
        rospy.loginfo("malformed_test: sent %d malformed messages on %d topics", sent, len(all_cases))
        def missing():
            return sorted((n, t) for t, n_all in need.items() for n in n_all if not self._refused(n, t))
        self._wait(lambda: not missing(), lambda: f"a refusal line from each subscriber; none yet from {missing()}",
                   timeout_s=60.0)
        # Every malformed message was refused, not just the first on each topic: the counts.
        def short():
            return {n: (self.refused_by(n) - refused_before[n], expected[n]) for n in subscribers
                    if self.refused_by(n) - refused_before[n] < expected[n]}
        self._wait(lambda: not short(), lambda: f"the refusals on /diagnostics (counted, sent): {short()}",
                   timeout_s=30.0)
        with self.lock:
            tracebacks = [(n, t[:300]) for n, _l, t in self.logs if "Traceback" in t or "bad callback" in t]
            refusal_lines = sum("refused" in t for _n, _l, t in self.logs)
        self.assertEqual(tracebacks, [], "a callback raised on malformed input")
        self.assertLessEqual(refusal_lines, 2 * sent, "more refusal lines than malformed messages: a log loop")
        # No node died or restarted (respawn would give a new pid), and the servo goes on. The
        # runner ends with the experiment: its rows below show that it lived to the end.
        lasting = [n for n in nodes if n != "/experiment_runner"]
        self.assertEqual(self._pids(lasting), {n: pids_before[n] for n in lasting},
                         "a node restarted during the malformed input")
        since = time.monotonic()
        self._wait(lambda: sum(t > since for t in self.targets) >= 5, "/master/target after the malformed input",
                   timeout_s=60.0)
        # Nothing lost: the runner writes every trial's row.
        trials_csv = self.results_dir / "trials.csv"

        def rows():
            if not trials_csv.exists():
                return []
            with trials_csv.open() as stream:
                return list(csv.DictReader(stream))
        self._wait(lambda: len(rows()) == self.trials, lambda: f"{self.trials} rows in {trials_csv} (have {rows()})")
        # every trial converged onto the ball's surface (a trial that failed only the push rule,
        # the experiments' scoring, converged too: see tests/rostest/experiment_test.py)
        self.assertEqual([r["time_to_goal_s"] != "" and (r["success"] == "1" or r["note"].startswith("pushed the ball"))
                          for r in rows()], [True] * self.trials, rows())
        summary = self.results_dir / "summary.json"
        self._wait(lambda: summary.exists(), f"the runner's {summary}", timeout_s=60.0)
        rospy.loginfo("malformed_test: %d malformed messages, refused as counted on /diagnostics %s; %d refusal "
                      "lines; every node but the runner (which ended with the experiment) kept its pid", sent,
                      {n: self.refused_by(n) - refused_before[n] for n in subscribers}, refusal_lines)


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "malformed_test", MalformedInputTest)
