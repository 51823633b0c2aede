#!/usr/bin/env python3
"""rostest against a running pybullet bridge (tests/bridge.test): sim time, every topic at its
rate, trajectory execution to 1 mrad, refusals of malformed commands, the controller switching, tf of
the arm."""
import threading
import time
import unittest

import actionlib
import fuzz  # tests/rostest/fuzz.py
import numpy as np
import rospy
import rostest
import tf2_ros
import waits  # tests/rostest/waits.py
from actionlib_msgs.msg import GoalStatus
from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal, FollowJointTrajectoryResult
from controller_manager_msgs.srv import ListControllers, SwitchController, SwitchControllerRequest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64MultiArray
from stereo_msgs.msg import DisparityImage
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER
from hybrid_vs.arm.trajectory import ArmLimits
from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.kinematics import IKSolver, load_ur_model
from hybrid_vs.ros import conversions as conv
from hybrid_vs.urdf_chain import UrdfModel

NAMES = list(load_ur_model().joint_names)
SCENARIO = load_config("scenarios")["scenarios"]["idle"]
FUZZ_MESSAGES = 1000
FUZZ_PERIOD_S = 0.01
HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
SIM = load_config("sim")
WALL_TIMEOUT_S = 60.0

RATES = {  # topic: (type, expected Hz in sim time)
    "/joint_states": (JointState, SIM["joint_state_rate"]),
    "/sim/target_truth": (PoseStamped, SIM["truth_rate"]),
    "/stereo/left/image_rect_color": (Image, SIM["stereo"]["rate"]),
    "/stereo/left/camera_info": (CameraInfo, SIM["stereo"]["rate"]),
    "/stereo/disparity": (DisparityImage, SIM["stereo"]["rate"]),
}
for i in range(1, 5):
    RATES[f"/kinect{i}/sd/image_color_rect"] = (Image, SIM["kinect"]["rate"])
    RATES[f"/kinect{i}/sd/image_depth_rect"] = (Image, SIM["kinect"]["rate"])
    RATES[f"/kinect{i}/sd/camera_info"] = (CameraInfo, SIM["kinect"]["rate"])


def wait_for(predicate, wall_timeout_s=WALL_TIMEOUT_S, what="condition"):
    waits.wait_for(predicate, what, wall_timeout_s, poll_s=0.02)


class BridgeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("bridge_test")
        cls.lock = threading.Lock()
        cls.joint_state = None
        cls.stamps = {topic: [] for topic in RATES}
        cls.last = {}
        cls.diagnostics = None
        for topic, (kind, _) in RATES.items():
            rospy.Subscriber(topic, kind, cls._on_msg, callback_args=topic, queue_size=5)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls._on_diag, queue_size=5)
        cls.traj_pub = rospy.Publisher("/scaled_pos_joint_traj_controller/command", JointTrajectory, queue_size=5)
        cls.vel_pub = rospy.Publisher("/joint_group_vel_controller/command", Float64MultiArray, queue_size=5)
        cls.tf_buffer = tf2_ros.Buffer()
        cls.tf_listener = tf2_ros.TransformListener(cls.tf_buffer)
        wait_for(lambda: cls.joint_state is not None, what="/joint_states")
        # every subscription connected before the rates are measured (under load a connection
        # can take longer than the 4 s of sim time the rate test counts over)
        def every_topic():
            with cls.lock:
                return all(cls.stamps[topic] for topic in RATES)
        wait_for(every_topic, what="a first message on every topic")

    @classmethod
    def _on_msg(cls, msg, topic):
        with cls.lock:
            stamp = msg.header.stamp.to_sec()
            cls.stamps[topic].append(stamp)
            cls.last[topic] = msg
            if topic == "/joint_states":
                cls.joint_state = msg

    @classmethod
    def _on_diag(cls, msg):
        for status in msg.status:
            if "simulation" in status.name:
                cls.diagnostics = {kv.key: kv.value for kv in status.values}

    def q_now(self):
        with self.lock:
            msg = self.joint_state
        order = [msg.name.index(n) for n in NAMES]
        return np.array(msg.position)[order]

    def q_after(self, stamp_s):
        """The joint positions of the first joint state stamped at or after ``stamp_s`` (sim s):
        the one in hand may have left the bridge before the event that the test looks at."""
        def fresh():
            with self.lock:
                return self.joint_state.header.stamp.to_sec() >= stamp_s
        wait_for(fresh, what=f"a joint state stamped after {stamp_s:.3f} s")
        return self.q_now()

    def sim_sleep(self, seconds):
        end = rospy.get_time() + seconds
        wait_for(lambda: rospy.get_time() >= end, what=f"{seconds} s of sim time")

    def send(self, names, points):
        msg = JointTrajectory(joint_names=names)
        for positions, t, velocities in points:
            msg.points.append(JointTrajectoryPoint(positions=list(positions), velocities=list(velocities or []),
                                                   time_from_start=conv.duration(t)))
        self.traj_pub.publish(msg)

    def test_01_sim_time_and_every_topic_at_its_rate(self):
        self.assertTrue(rospy.get_param("/use_sim_time"))
        clock = rospy.wait_for_message("/clock", Clock, timeout=WALL_TIMEOUT_S)
        self.assertGreater(clock.clock.to_sec(), 0.0)
        with self.lock:
            for topic in self.stamps:
                self.stamps[topic] = []
        self.sim_sleep(4.0)
        with self.lock:
            stamps = {t: list(s) for t, s in self.stamps.items()}
        for topic, (_, hz) in RATES.items():
            s = np.array(stamps[topic])
            self.assertGreater(len(s), 3, f"{topic}: only {len(s)} messages in 4 s of sim time")
            rate = (len(s) - 1) / (s[-1] - s[0])
            self.assertAlmostEqual(rate, hz, delta=0.08 * hz, msg=f"{topic}: {rate:.2f} Hz, expected {hz}")
        depth = conv.image_from_msg(self.last["/kinect1/sd/image_depth_rect"], ["16UC1"])
        self.assertEqual(depth.shape, (424, 512))
        self.assertGreater(np.count_nonzero(depth), 0.2 * depth.size)
        color = conv.image_from_msg(self.last["/stereo/left/image_rect_color"], ["bgr8"])
        self.assertEqual(color.shape, (480, 720, 3))
        disparity = self.last["/stereo/disparity"]
        self.assertGreater(disparity.max_disparity, disparity.min_disparity)

    def test_02_tf_gives_the_arm_and_sensor_frames(self):
        kinects = [f"kinect{i}_ir_optical_frame" for i in range(1, 5)]
        for frame in ["tip", "tool0", "base", "stereo_optical_frame"] + kinects:
            self.tf_buffer.lookup_transform("world", frame, rospy.Time(0), rospy.Duration(WALL_TIMEOUT_S))

    def test_03_executes_a_trajectory_to_within_1_mrad(self):
        start = self.q_now()
        goal = start + np.array([0.10, -0.06, 0.08, 0.10, -0.10, 0.20])
        mid = (start + goal) / 2
        self.send(NAMES, [(mid, 1.5, [0.0] * 6), (goal, 3.0, [0.0] * 6)])
        self.sim_sleep(4.0)
        err = np.max(np.abs(self.q_now() - goal))
        self.assertLess(err, 1e-3, f"joint error {err:.5f} rad after the trajectory")

    def test_03b_the_trajectory_action_has_the_controllers_semantics(self):
        client = actionlib.SimpleActionClient("/scaled_pos_joint_traj_controller/follow_joint_trajectory",
                                              FollowJointTrajectoryAction)
        wait_for(lambda: client.wait_for_server(rospy.Duration(0.1)), what="the follow_joint_trajectory server")

        def goal(positions, t):
            msg = JointTrajectory(joint_names=NAMES, points=[JointTrajectoryPoint(
                positions=list(positions), velocities=[0.0] * 6, time_from_start=conv.duration(t))])
            return FollowJointTrajectoryGoal(trajectory=msg)

        def finished():
            return client.get_state() not in (GoalStatus.PENDING, GoalStatus.ACTIVE)

        start = self.q_now()
        client.send_goal(goal(start + 0.05, 1.5))            # a safe goal: succeeds at its end
        wait_for(finished, what="the goal's result")
        done_s = rospy.get_time()
        self.assertEqual(client.get_state(), GoalStatus.SUCCEEDED, client.get_goal_status_text())
        self.assertLess(np.max(np.abs(self.q_after(done_s) - (start + 0.05))), 1e-3)
        client.send_goal(goal(start + np.array([0.0, 0.0, 9.0, 0.0, 0.0, 0.0]), 2.0))   # beyond the elbow's limit
        # the status and the result come on two topics: wait for both
        wait_for(lambda: finished() and client.get_result() is not None, what="the unsafe goal's result")
        self.assertEqual(client.get_state(), GoalStatus.REJECTED)
        self.assertEqual(client.get_result().error_code, FollowJointTrajectoryResult.INVALID_GOAL)
        client.send_goal(goal(start, 3.0))                   # then a topic command cancels it
        wait_for(lambda: client.get_state() == GoalStatus.ACTIVE, what="the goal accepted")
        self.send(NAMES, [(self.q_now(), 0.5, [0.0] * 6)])
        wait_for(finished, what="the cancelled goal's result")
        self.assertIn(client.get_state(), (GoalStatus.PREEMPTED, GoalStatus.RECALLED))
        self.sim_sleep(1.0)

    def test_04_stays_put_under_malformed_commands(self):
        self.sim_sleep(0.5)
        before = self.q_now()
        refused_before = int(self.diagnostics["refused_trajectory_commands"]) if self.diagnostics else 0
        beyond = before.copy()
        beyond[2] = 3.5
        bad = [
            (NAMES[:5], [(before[:5], 2.0, None)]),                           # missing joint
            (NAMES[:5] + ["bogus"], [(before, 2.0, None)]),                  # unknown joint
            (NAMES, [(before[:4], 2.0, None)]),                              # wrong length
            (NAMES, [([np.nan] + before[1:].tolist(), 2.0, None)]),          # NaN
            (NAMES, [(beyond, 20.0, None)]),                                 # beyond a joint limit
            (NAMES, [(before + 1.5, 0.2, None)]),                            # far too fast
            (NAMES, [(before, 2.0, None), (before, 1.0, None)]),             # time goes back
            (NAMES, [(before, 1.0, [0.0] * 6), (before, 2.0, None)]),        # velocities for some points
        ]
        for names, points in bad:
            self.send(names, points)
            self.sim_sleep(0.1)
        self.vel_pub.publish(Float64MultiArray(data=[0.1] * 5))
        self.vel_pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0, 0.0, float("nan")]))
        self.sim_sleep(1.5)
        moved = np.max(np.abs(self.q_now() - before))
        self.assertLess(moved, 1e-6, f"the arm moved {moved} rad under malformed commands")
        wait_for(lambda: self.diagnostics is not None
                 and int(self.diagnostics["refused_trajectory_commands"]) >= refused_before + len(bad),
                 what="the refusals to show in /diagnostics")
        self.assertGreaterEqual(int(self.diagnostics["refused_velocity_commands"]), 2)

    def test_05_the_velocity_controller_runs_only_once_switched_to_and_its_command_persists(self):
        rospy.wait_for_service("/controller_manager/switch_controller", WALL_TIMEOUT_S)
        switch = rospy.ServiceProxy("/controller_manager/switch_controller", SwitchController)
        listed = rospy.ServiceProxy("/controller_manager/list_controllers", ListControllers)

        def running():
            return {c.name for c in listed().controller if c.state == "running"}

        self.assertEqual(running(), {TRAJECTORY_CONTROLLER})
        before = self.q_now()
        spin = Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0, 0.0, 0.2])
        self.vel_pub.publish(spin)                     # the velocity controller is stopped: ignored
        self.sim_sleep(0.5)
        self.assertLess(abs(self.q_now()[5] - before[5]), 1e-6)
        self.assertFalse(switch(start_controllers=[VELOCITY_CONTROLLER], stop_controllers=[],
                                strictness=SwitchControllerRequest.STRICT).ok, "both controllers would run")
        self.assertTrue(switch(start_controllers=[VELOCITY_CONTROLLER], stop_controllers=[TRAJECTORY_CONTROLLER],
                               strictness=SwitchControllerRequest.STRICT).ok)
        self.assertEqual(running(), {VELOCITY_CONTROLLER})
        self.vel_pub.publish(spin)                     # one command: it persists, as the driver's does
        self.sim_sleep(1.0)
        moved = self.q_now()[5] - before[5]
        self.assertGreater(moved, 0.1)
        self.vel_pub.publish(Float64MultiArray(data=[0.0] * 6))
        self.sim_sleep(0.5)
        with self.lock:
            velocity = np.array(self.joint_state.velocity)
        self.assertLess(np.max(np.abs(velocity)), 1e-6)
        self.send(NAMES, [(before, 2.0, [0.0] * 6)])   # the trajectory controller is stopped: ignored
        self.sim_sleep(0.5)
        self.assertGreater(self.q_now()[5] - before[5], 0.1)
        self.assertTrue(switch(start_controllers=[TRAJECTORY_CONTROLLER], stop_controllers=[VELOCITY_CONTROLLER],
                               strictness=SwitchControllerRequest.STRICT).ok)
        self.assertEqual(running(), {TRAJECTORY_CONTROLLER})

    def test_06_fuzz_never_takes_the_arm_beyond_a_limit(self):
        """FUZZ_MESSAGES random trajectories, mostly malformed or unsafe, some small valid moves:
        every joint state meanwhile stays within the position and velocity limits and the tip
        within the workcell bounds."""
        limits = ArmLimits.from_config(0.25)
        tip = IKSolver(UrdfModel.from_string(workcell_urdf(SCENARIO["tool"])), "world", "tip")
        rng = np.random.default_rng(11)
        states = []

        def outside(q):
            return not limits.within_bounds(tip.fk(q)[:3, 3])

        def record(msg):
            order = [msg.name.index(n) for n in NAMES]
            states.append((np.array(msg.position)[order], np.array(msg.velocity)[order]))

        sub = rospy.Subscriber("/joint_states", JointState, record, queue_size=500)
        sent = {kind: 0 for kind in fuzz.KINDS}
        start_q = self.q_now()
        for i in range(FUZZ_MESSAGES):
            kind = fuzz.KINDS[i % len(fuzz.KINDS)] if i < len(fuzz.KINDS) else rng.choice(fuzz.KINDS)
            sent[kind] += 1
            self.traj_pub.publish(fuzz.trajectory(rng, kind, NAMES, self.q_now(), limits.lower, limits.upper,
                                                  limits.velocity, outside))
            time.sleep(FUZZ_PERIOD_S)
        self.sim_sleep(3.0)
        sub.unregister()
        self.assertGreater(len(states), 100, "too few joint states recorded")
        qs = np.array([q for q, _ in states])
        qds = np.array([qd for _, qd in states])
        self.assertTrue(np.all(np.isfinite(qs)) and np.all(np.isfinite(qds)))
        self.assertTrue(np.all(qs >= limits.lower - 1e-6) and np.all(qs <= limits.upper + 1e-6),
                        "a joint went beyond its position limit")
        worst = float(np.max(np.abs(qds) / limits.velocity))
        self.assertLessEqual(worst, 1.02, f"a joint reached {worst:.2f} of its velocity limit")
        outside = [q for q in qs[::5] if not limits.within_bounds(tip.fk(q)[:3, 3], margin=-1e-3)]
        self.assertFalse(outside, f"the tip left the workcell bounds at {len(outside)} sampled states")
        moved = float(np.max(np.abs(qs - start_q)))
        rospy.loginfo("fuzz: %d trajectories %s; the arm moved up to %.3f rad, peak %.2f of a velocity limit",
                      FUZZ_MESSAGES, sent, moved, worst)
        self.assertGreater(moved, 1e-3, "the valid moves among the fuzz did not move the arm: nothing was tested")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "bridge_test", BridgeTest)
