#!/usr/bin/env python3
"""rostest (tests/safety.test): the safety node forwards only safe commands to the driver."""
import threading
import time
import unittest

import actionlib
import fuzz  # tests/rostest/fuzz.py
import numpy as np
import rospy
import rostest
import waits  # tests/rostest/waits.py
from actionlib_msgs.msg import GoalStatus
from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal, FollowJointTrajectoryResult
from controller_manager_msgs.srv import SwitchController, SwitchControllerResponse
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import JointTrajectory

from hybrid_vs.arm.trajectory import ArmLimits, Trajectory, check_trajectory
from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.ros import conversions as conv
from hybrid_vs.urdf_chain import UrdfModel

LIMITS = ArmLimits.from_config(0.25)
NAMES = list(LIMITS.joint_names)
HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
TIP = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
FUZZ_MESSAGES = 1000
OUTSIDE = lambda q: not LIMITS.within_bounds(TIP.fk(q)[:3, 3])  # noqa: E731
TIMEOUT_S = 30.0


class SafetyTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        rospy.init_node("safety_test")
        cls.lock = threading.Lock()
        cls.forwarded, cls.velocities, cls.diag = [], [], {}
        cls.publish_state = True
        rospy.Subscriber("/mock_driver/scaled_pos_joint_traj_controller/command", JointTrajectory,
                         lambda m: cls._store(cls.forwarded, m), queue_size=2000)
        rospy.Subscriber("/mock_driver/joint_group_vel_controller/command", Float64MultiArray,
                         lambda m: cls._store(cls.velocities, m), queue_size=100)
        rospy.Subscriber("/diagnostics", DiagnosticArray, cls._on_diag, queue_size=10)
        cls.traj_pub = rospy.Publisher("/scaled_pos_joint_traj_controller/command", JointTrajectory, queue_size=2000)
        cls.vel_pub = rospy.Publisher("/joint_group_vel_controller/command", Float64MultiArray, queue_size=10)
        cls.state_pub = rospy.Publisher("/mock_driver/joint_states", JointState, queue_size=10)
        cls.relayed = []
        rospy.Subscriber("/joint_states", JointState, lambda m: cls._store(cls.relayed, m), queue_size=100)
        rospy.Timer(rospy.Duration(0.008), cls._publish_state)
        cls.wait(lambda: cls.traj_pub.get_num_connections() > 0 and cls.vel_pub.get_num_connections() > 0,
                 "the safety node's subscriptions")
        time.sleep(0.5)

    @classmethod
    def _store(cls, box, msg):
        with cls.lock:
            box.append(msg)

    @classmethod
    def _on_diag(cls, msg):
        for status in msg.status:
            if status.name.startswith("safety"):
                with cls.lock:
                    cls.diag = {kv.key: kv.value for kv in status.values}

    @classmethod
    def _publish_state(cls, _event):
        if cls.publish_state and not rospy.is_shutdown():
            try:
                cls.state_pub.publish(conv.joint_state_msg(rospy.get_time(), NAMES, HOME, np.zeros(6)))
            except rospy.ROSException:  # shutting down
                pass

    @staticmethod
    def wait(predicate, what, timeout_s=TIMEOUT_S):
        waits.wait_for(predicate, what, timeout_s, poll_s=0.02)

    def count(self, box):
        with self.lock:
            return len(box)

    def send_safe(self):
        goal = HOME + np.array([0.05, -0.03, 0.04, 0.05, -0.05, 0.1])
        self.traj_pub.publish(conv.joint_trajectory_msg(
            Trajectory(times=np.array([2.0]), positions=goal[None, :]), NAMES))

    def test_0_the_drivers_joint_states_reach_the_graph(self):
        self.wait(lambda: self.count(self.relayed) > 10, "/mock_driver/joint_states relayed on /joint_states")
        with self.lock:
            last = self.relayed[-1]
        self.assertEqual(list(last.name), NAMES)
        np.testing.assert_allclose(last.position, HOME)

    def test_0b_the_action_relays_safe_goals_and_rejects_unsafe_ones(self):
        driver_goals = []

        def execute(goal):   # the mock driver's trajectory controller: every goal succeeds
            driver_goals.append(goal)
            server.set_succeeded(FollowJointTrajectoryResult(error_code=0))

        server = actionlib.SimpleActionServer("/mock_driver/scaled_pos_joint_traj_controller/follow_joint_trajectory",
                                              FollowJointTrajectoryAction, execute, auto_start=False)
        server.start()
        client = actionlib.SimpleActionClient("/scaled_pos_joint_traj_controller/follow_joint_trajectory",
                                              FollowJointTrajectoryAction)
        self.wait(lambda: client.wait_for_server(rospy.Duration(0.1)), "the safety node's action server")

        def goal(q):
            return FollowJointTrajectoryGoal(trajectory=conv.joint_trajectory_msg(
                Trajectory(times=np.array([2.0]), positions=np.asarray(q)[None, :]), NAMES))

        def finished():
            return client.get_state() not in (GoalStatus.PENDING, GoalStatus.ACTIVE)

        client.send_goal(goal(HOME + np.array([0.05, -0.03, 0.04, 0.05, -0.05, 0.1])))
        self.wait(finished, "the safe goal's result")
        self.assertEqual(client.get_state(), GoalStatus.SUCCEEDED, client.get_goal_status_text())
        self.assertEqual(len(driver_goals), 1)
        client.send_goal(goal(HOME + np.array([0.0, 0.0, 9.0, 0.0, 0.0, 0.0])))   # beyond the elbow's limit
        self.wait(finished, "the unsafe goal's result")
        self.assertEqual(client.get_state(), GoalStatus.REJECTED)
        self.assertEqual(client.get_result().error_code, FollowJointTrajectoryResult.INVALID_GOAL)
        self.assertEqual(len(driver_goals), 1, "an unsafe goal reached the driver")

    def test_0c_the_controller_switch_is_the_drivers_own(self):
        requests = []

        def switch(req):   # the mock driver's controller manager: only a stop-and-start switch is ok
            requests.append(req)
            return SwitchControllerResponse(ok=bool(req.start_controllers) and bool(req.stop_controllers))

        client = rospy.ServiceProxy("/controller_manager/switch_controller", SwitchController)
        rospy.wait_for_service("/controller_manager/switch_controller", TIMEOUT_S)
        self.assertFalse(client(start_controllers=["joint_group_vel_controller"]).ok,
                         "a switch with no driver service succeeded")
        service = rospy.Service("/mock_driver/controller_manager/switch_controller", SwitchController, switch)
        try:
            self.assertFalse(client(start_controllers=["joint_group_vel_controller"], stop_controllers=[]).ok)
            self.assertTrue(client(start_controllers=["joint_group_vel_controller"],
                                   stop_controllers=["scaled_pos_joint_traj_controller"], strictness=2).ok)
        finally:
            service.shutdown()
        self.assertEqual([(list(r.start_controllers), list(r.stop_controllers)) for r in requests],
                         [(["joint_group_vel_controller"], []),
                          (["joint_group_vel_controller"], ["scaled_pos_joint_traj_controller"])])
        self.assertEqual(requests[-1].strictness, 2)

    def test_1_a_safe_trajectory_and_velocity_go_through_and_the_velocities_stop(self):
        before = self.count(self.forwarded)
        self.send_safe()
        self.wait(lambda: self.count(self.forwarded) > before, "the forwarded trajectory")
        for _ in range(5):
            self.vel_pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0, 0.0, 0.1]))
            time.sleep(0.02)
        self.wait(lambda: self.count(self.velocities) >= 5, "the forwarded velocities")
        self.wait(lambda: self.velocities and not any(self.velocities[-1].data), "zeros after the stream stopped")

    def test_2_fuzzed_trajectories_never_reach_the_driver_unsafe(self):
        rng = np.random.default_rng(5)
        before = self.count(self.forwarded)
        self.wait(lambda: "refused_trajectory_commands" in self.diag, "the safety node's diagnostics")
        with self.lock:
            handled0 = int(self.diag["refused_trajectory_commands"]) + int(self.diag["forwarded_trajectory_commands"])
        for _ in range(FUZZ_MESSAGES):
            kind = rng.choice([k for k in fuzz.KINDS if k != "valid_small"])
            self.traj_pub.publish(fuzz.trajectory(rng, kind, NAMES, HOME, LIMITS.lower, LIMITS.upper, LIMITS.velocity,
                                                   OUTSIDE))
            time.sleep(0.01)  # the node checks each in a few ms (long moves: tens); its queue holds 100
        self.wait(lambda: int(self.diag.get("refused_trajectory_commands", 0))
                  + int(self.diag.get("forwarded_trajectory_commands", 0)) >= handled0 + FUZZ_MESSAGES,
                  "every fuzzed trajectory to be handled", timeout_s=60.0)
        with self.lock:
            forwarded = self.forwarded[before:]
        tip_of = lambda q: TIP.fk(q)[:3, 3]  # noqa: E731
        for msg in forwarded:  # whatever passed must be safe by the same checks, from HOME
            check_trajectory(conv.trajectory_from_msg(msg, NAMES), LIMITS, tip_of)
        rospy.loginfo("safety fuzz: %d sent, %d forwarded, diagnostics %s", FUZZ_MESSAGES, len(forwarded), self.diag)
        self.assertGreaterEqual(int(self.diag["refused_trajectory_commands"]), FUZZ_MESSAGES - len(forwarded))

    def test_3_a_stale_joint_state_refuses_everything(self):
        type(self).publish_state = False
        time.sleep(0.5)
        before = self.count(self.forwarded)
        self.send_safe()
        time.sleep(1.0)
        self.assertEqual(self.count(self.forwarded), before, "forwarded a trajectory on a stale joint state")
        velocities = self.count(self.velocities)
        self.vel_pub.publish(Float64MultiArray(data=[0.0, 0.0, 0.0, 0.0, 0.0, 0.1]))
        time.sleep(1.0)
        self.assertEqual(self.count(self.velocities), velocities, "forwarded a velocity on a stale joint state")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "safety_test", SafetyTest)
