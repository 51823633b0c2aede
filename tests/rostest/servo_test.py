#!/usr/bin/env python3
"""rostest (tests/servo.test, tests/servo_hybrid.test): the tip converges on a static ball,
switching EtoH -> EinH; with ~controller hybrid, the final approach on the velocity controller."""
import threading
import time
import unittest
from pathlib import Path

import numpy as np
import rospy
import rostest
import tf2_ros
import waits  # tests/rostest/waits.py
from controller_manager_msgs.srv import ListControllers
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from std_msgs.msg import Float64MultiArray, String


class ServoTest(unittest.TestCase):
    def test_tip_converges_on_the_ball_surface_and_switches_to_einh(self):
        rospy.init_node("servo_test")
        radius = rospy.get_param("~radius")
        tolerance = rospy.get_param("~tolerance")
        hold_s = rospy.get_param("~hold")
        wall_timeout = rospy.get_param("~wall_timeout")
        controller = rospy.get_param("~controller", "segmented")
        refined_output = rospy.get_param("~refined_output", "")
        lock = threading.Lock()
        modes, truth, goals, replanner = [], [], [], {}

        def on_mode(msg):
            with lock:
                modes.append((rospy.get_time(), msg.data))

        def on_truth(msg):
            with lock:
                truth.append(np.array([msg.pose.position.x, msg.pose.position.y, msg.pose.position.z]))

        refinement = {}

        def on_diag(msg):
            for status in msg.status:
                if status.name.startswith("replanner"):
                    with lock:
                        replanner.update({kv.key: kv.value for kv in status.values})
                elif "kinect refinement" in status.name:
                    with lock:
                        refinement.update({kv.key: kv.value for kv in status.values})

        rospy.Subscriber("/master/mode", String, on_mode, queue_size=20)
        rospy.Subscriber("/sim/target_truth", PoseStamped, on_truth, queue_size=20)
        rospy.Subscriber("/replanner/goal", PoseStamped, lambda m: goals.append(m), queue_size=20)
        rospy.Subscriber("/diagnostics", DiagnosticArray, on_diag, queue_size=50)
        velocities = []
        rospy.Subscriber("/joint_group_vel_controller/command", Float64MultiArray,
                         lambda m: velocities.append(max(abs(v) for v in m.data)), queue_size=200)
        buffer = tf2_ros.Buffer()
        tf2_ros.TransformListener(buffer)

        deadline = time.monotonic() + wall_timeout
        within_since, error, best = None, float("inf"), float("inf")
        converged = False
        while time.monotonic() < deadline and not rospy.is_shutdown():
            time.sleep(0.05)
            with lock:
                ball = truth[-1] if truth else None
            if ball is None:
                continue
            try:
                tf = buffer.lookup_transform("world", "tip", rospy.Time(0), rospy.Duration(0.1))
            except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException):
                continue
            t = tf.transform.translation
            error = abs(float(np.linalg.norm(np.array([t.x, t.y, t.z]) - ball)) - radius)
            best = min(best, error)
            now = rospy.get_time()
            if error < tolerance:
                within_since = now if within_since is None else within_since
                if now - within_since >= hold_s:
                    converged = True
                    break
            else:
                within_since = None
        with lock:
            seen = [m for _, m in modes]
            diag = dict(replanner)
        rospy.loginfo("servo: modes %s, final error %.1f mm (best %.1f), %d goals, replanner %s",
                      seen, 1000 * error, 1000 * best, len(goals), diag)
        self.assertTrue(converged, f"the tip did not stay within {1000 * tolerance:.0f} mm of the ball's surface "
                                   f"for {hold_s} s (last {1000 * error:.1f} mm, best {1000 * best:.1f} mm)")
        self.assertGreater(len(seen), 0, "no /master/mode")
        self.assertEqual(seen[0], "EtoH", f"the Master did not start in EtoH: {seen}")
        self.assertIn("EinH", seen, f"the Master never switched to EinH: {seen}")
        self.assertGreater(len(goals), 0, "no /replanner/goal")
        self.assertGreater(int(diag.get("segments_sent", "0")), 0, f"replanner diagnostics: {diag}")
        self.assertIn("plan_ms_median", diag)
        self.assertEqual(diag.get("controller"), controller, f"replanner diagnostics: {diag}")
        rospy.wait_for_service("/controller_manager/list_controllers", timeout=10.0)
        listed = rospy.ServiceProxy("/controller_manager/list_controllers", ListControllers)()
        running = {c.name for c in listed.controller if c.state == "running"}
        if controller == "hybrid":   # the final approach ran on the velocity controller, and still does
            self.assertEqual(running, {"joint_group_vel_controller"}, f"running: {running}")
            # the diagnostics come once a (sim) second: the next says the velocity servo has the arm
            waits.wait_for(lambda: replanner.get("phase") == "velocity",
                     lambda: f"the replanner's diagnostics to say phase velocity ({replanner})", 30.0, lock=lock)
            with lock:
                self.assertGreaterEqual(int(replanner["controller_switches"]), 1, f"{replanner}")
                self.assertEqual(replanner["controller_switches_refused"], "0", f"{replanner}")
            self.assertGreater(len(velocities), 100, "hardly any /joint_group_vel_controller/command")
            self.assertGreater(max(velocities), 0.01, "the velocity commands never moved the arm")
        else:
            self.assertEqual(running, {"scaled_pos_joint_traj_controller"}, f"running: {running}")
            self.assertEqual(velocities, [], "the segmented servo sent velocity commands")
        if refined_output:
            self._check_refinement(refinement, lock, refined_output)

    def _check_refinement(self, refinement, lock, refined_output):
        """In EinH on the still ball, the Kinects' sightings were paired with the stereo's, and
        ~save writes a calibration that loads, its Kinect frames within the rate limit of the
        calibration's."""
        from std_srvs.srv import Trigger

        from hybrid_vs.calibration.io import load_calibration, shipped_calibration_file

        def pairs():
            return sum(int(refinement.get(f"kinect{i}_pairs", "0")) for i in range(1, 5))
        waits.wait_for(lambda: pairs() > 0, lambda: f"the refinement's diagnostics to count pairs ({refinement})",
                       30.0, lock=lock)
        rospy.wait_for_service("/calibration_publisher/save", timeout=10.0)
        Path(refined_output).unlink(missing_ok=True)
        answer = rospy.ServiceProxy("/calibration_publisher/save", Trigger)()
        self.assertTrue(answer.success, answer.message)
        self.assertEqual(answer.message, refined_output)
        written = load_calibration(refined_output)
        shipped = load_calibration(shipped_calibration_file("ideal"))   # servo.test's world:=ideal publishes it
        for i in range(1, 5):
            moved = np.linalg.norm(written.frame(f"kinect{i}_ir_optical_frame").parent_T_child[:3, 3]
                                   - shipped.frame(f"kinect{i}_ir_optical_frame").parent_T_child[:3, 3])
            self.assertLess(moved, 0.05, f"kinect{i} moved {moved:.3f} m")


if __name__ == "__main__":
    rostest.rosrun("hybrid_vs", "servo_test", ServoTest)
