"""The live side of the calibration's Cell (:class:`RosCell`): the procedure on a running cell.

``hybrid_vs.calibration.procedure`` drives a cell through ``hybrid_vs.calibration.cell.Cell``;
this is that interface on ROS topics, for the real cell and for the simulator alike:

- frames: each Kinect's sd colour and depth (kinect2_bridge's ``kinect{i}/sd/image_color_rect``,
  bgr8, and ``image_depth_rect``, 16UC1 mm) and the stereo sensor's left image and disparity
  (stereo_image_proc's ``stereo/left/image_rect_color`` and ``stereo/disparity``), each pair
  matched by its stamp (message_filters); the intrinsics from their camera_info;
- joint states from ``joint_states``; moves through the trajectory controller's
  ``follow_joint_trajectory`` action (a rejected goal is CommandRefused; the move is over when
  the goal succeeds and the arm is still);
- targets: :class:`BridgeTargets` asks the simulator to place them (the bridge's
  ``sim/calibration_target`` service); :class:`OperatorTargets` asks the operator and waits for
  the confirmation.

Topic names are relative (remap them in the launch file). Every wait is bounded: by the cell's
clock (``timeout_s`` of the Cell methods) and, should that clock stall, by wall time.
"""
from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass
from typing import Callable, Iterable, Optional, Sequence

import actionlib
import message_filters
import numpy as np
import rospy
from actionlib_msgs.msg import GoalStatus
from control_msgs.msg import FollowJointTrajectoryAction, FollowJointTrajectoryGoal
from geometry_msgs.msg import Point
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger, TriggerResponse
from stereo_msgs.msg import DisparityImage

from hybrid_vs.arm.trajectory import ArmLimits, CommandRefused, Trajectory
from hybrid_vs.calibration.cell import CalibrationError
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.ros import conversions as conv
from hybrid_vs.srv import CalibrationTarget, CalibrationTargetRequest
from hybrid_vs.types import Vector
from hybrid_vs.urdf_chain import UrdfModel

ACTION = "scaled_pos_joint_traj_controller/follow_joint_trajectory"
FRAMES_KEPT = 24          # frames kept per camera (the procedure asks for at most 8 at once)
JOINT_STATES_KEPT = 2000  # joint states kept (16 s at the driver's 125 Hz)
STILL_RAD_S = 1e-3        # joint speed (rad/s) below which the arm is at rest
POLL_S = 0.01             # wall s between two looks at what has arrived
GOAL_ANSWER_WALL_S = 10.0  # wall s for the controller to accept or reject a goal
GOAL_STATES = {value: name for name, value in vars(GoalStatus).items() if name.isupper() and isinstance(value, int)}


def wall_guard_s(timeout_s: float) -> float:
    """Wall seconds that bound a wait of ``timeout_s`` on the cell's clock (a stalled clock)."""
    return 60.0 + 20.0 * timeout_s


@dataclass
class RosFrame:
    """One frame as the procedure reads it (hybrid_vs.calibration.cell.CellFrame)."""

    camera: str
    capture_time: float
    bgr: np.ndarray
    depth_mm: Optional[np.ndarray] = None
    disparity: Optional[np.ndarray] = None


@dataclass(frozen=True)
class DisparityGeometryMsg:
    """The stereo driver's DisparityImage geometry (hybrid_vs.calibration.cell.DisparityGeometry)."""

    f_px: float
    baseline_m: float
    min_disparity: float
    max_disparity: float


class OperatorConfirmation:
    """Asks the operator (a warning in the log) and waits for ``~confirm`` (std_srvs/Trigger)
    for at most ``timeout_s`` wall seconds; with ``auto`` every question is answered yes at once
    (the simulator, a test)."""

    def __init__(self, auto: bool, timeout_s: float) -> None:
        self.auto, self.timeout_s = auto, timeout_s
        self._confirmed = threading.Event()
        self._service = None if auto else rospy.Service("~confirm", Trigger, self._on_confirm)

    def _on_confirm(self, _req):
        self._confirmed.set()
        return TriggerResponse(success=True, message="confirmed")

    def __call__(self, question: str) -> None:
        if self.auto:
            rospy.loginfo("calibrate_cell: %s (confirmed: ~auto_confirm)", question)
            return
        self._confirmed.clear()
        rospy.logwarn("calibrate_cell: %s -- then: rosservice call %s", question, rospy.resolve_name("~confirm"))
        if not self._confirmed.wait(self.timeout_s):
            raise CalibrationError(f"no confirmation within {self.timeout_s:.0f} s: {question}")


class OperatorTargets:
    """The real cell's targets: the operator has ``available`` ones, and places or removes them
    when asked (each confirmed through ``confirm``)."""

    def __init__(self, available: Iterable[str], confirm: Callable[[str], None]) -> None:
        self.available, self.confirm = set(available), confirm

    def has(self, name: str) -> bool:
        return name in self.available

    def place(self, name: str, position_world: Vector) -> None:
        x, y, z = (float(v) for v in position_world)
        self.confirm(f"place the {name} on its stand with its centre at world ({x:.3f}, {y:.3f}, {z:.3f}) m")

    def remove(self, name: str) -> None:
        self.confirm(f"take the {name} out of every camera's view")

    def hold_on_tip(self, name: str, offset_m: float) -> None:
        self.confirm(f"hold the {name} against the tool's tip, on the tool's axis (its centre {1e3 * offset_m:.0f} mm "
                     "past the tip), still")


class BridgeTargets:
    """The simulator's targets, placed by the bridge (``sim/calibration_target``, hybrid_vs/
    CalibrationTarget); each call returns once the cell's clock is past the change, so that a
    frame captured after :attr:`RosCell.time` shows it."""

    def __init__(self, wait_s: float) -> None:
        rospy.wait_for_service("sim/calibration_target", wait_s)
        self.proxy = rospy.ServiceProxy("sim/calibration_target", CalibrationTarget)

    def _call(self, action: int, name: str, position: Sequence[float] = (0.0, 0.0, 0.0), offset_m: float = 0.0) -> bool:
        try:
            reply = self.proxy(action=action, name=name, position=Point(*(float(v) for v in position)),
                               offset_m=float(offset_m))
        except rospy.ServiceException as err:
            raise CalibrationError(f"sim/calibration_target failed: {err}") from None
        if action == CalibrationTargetRequest.QUERY:
            return bool(reply.ok)
        if not reply.ok:
            raise CalibrationError(f"sim/calibration_target: {reply.why}")
        effective, wall_deadline = reply.stamp.to_sec(), time.monotonic() + wall_guard_s(0.0)
        while rospy.get_time() < effective:
            if time.monotonic() > wall_deadline or rospy.is_shutdown():
                raise CalibrationError("the cell's clock stopped after placing a calibration target")
            time.sleep(POLL_S)
        return True

    def has(self, name: str) -> bool:
        return self._call(CalibrationTargetRequest.QUERY, name)

    def place(self, name: str, position_world: Vector) -> None:
        self._call(CalibrationTargetRequest.PLACE, name, position_world)

    def remove(self, name: str) -> None:
        self._call(CalibrationTargetRequest.REMOVE, name)

    def hold_on_tip(self, name: str, offset_m: float) -> None:
        self._call(CalibrationTargetRequest.ON_TIP, name, offset_m=offset_m)


class RosCell:
    """The cell on ROS topics (module docstring); ``kinects`` and ``stereo`` name the cameras as
    the procedure does (``kinect1``..., ``stereo``). ``confirm`` is asked once before the arm first
    moves."""

    def __init__(self, urdf: UrdfModel, limits: ArmLimits, targets, confirm: Callable[[str], None],
                 kinects: Sequence[str], stereo: str = "stereo") -> None:
        self.urdf, self.limits, self.targets, self.confirm = urdf, limits, targets, confirm
        self.seed: Optional[int] = None
        self.intrinsics: dict[str, PinholeIntrinsics] = {}
        self._lock = threading.Lock()
        self._frames: dict[str, collections.deque] = {c: collections.deque(maxlen=FRAMES_KEPT)
                                                       for c in (*kinects, stereo)}
        self._joints: collections.deque = collections.deque(maxlen=JOINT_STATES_KEPT)
        self._geometry: Optional[DisparityGeometryMsg] = None
        self._refused: dict[str, str] = {}
        self._tip = IKSolver(urdf, "world", "tip", calibrated=True)   # robot_description: maybe the factory kinematics
        self._moved = False
        self._subs = []
        for name in kinects:
            self._pair(name, f"{name}/sd/image_color_rect", f"{name}/sd/image_depth_rect", Image,
                       f"{name}/sd/camera_info")
        self._pair(stereo, "stereo/left/image_rect_color", "stereo/disparity", DisparityImage,
                   "stereo/left/camera_info")
        self._subs.append(rospy.Subscriber("joint_states", JointState, self._on_joints, queue_size=50))
        self.action = actionlib.SimpleActionClient(ACTION, FollowJointTrajectoryAction)

    # --- inputs ------------------------------------------------------------------------------
    def _pair(self, camera: str, color_topic: str, data_topic: str, data_class: type, info_topic: str) -> None:
        color = message_filters.Subscriber(color_topic, Image, queue_size=4, buff_size=2 ** 24)
        data = message_filters.Subscriber(data_topic, data_class, queue_size=4, buff_size=2 ** 24)
        sync = message_filters.TimeSynchronizer([color, data], 8)
        sync.registerCallback(lambda c, d: self._on_frame(camera, c, d))
        self._subs.append(rospy.Subscriber(info_topic, CameraInfo, self._on_info, callback_args=camera,
                                           queue_size=2))
        self._subs.extend([color, data, sync])

    def _refuse(self, camera: str, err: Exception) -> None:
        with self._lock:
            self._refused[camera] = str(err)
        rospy.logerr_throttle(5.0, f"calibrate_cell: {camera}: a frame refused: {err}")

    def _on_info(self, msg: CameraInfo, camera: str) -> None:
        if camera in self.intrinsics:
            return
        try:
            w, h, fx, fy, cx, cy = conv.intrinsics_from_camera_info(msg)
        except conv.MessageError as err:
            self._refuse(camera, err)
            return
        self.intrinsics[camera] = PinholeIntrinsics(w, h, fx, fy, cx, cy)

    def _on_frame(self, camera: str, color: Image, data) -> None:
        try:
            bgr = conv.image_from_msg(color, ["bgr8"]).copy()
            if isinstance(data, DisparityImage):
                conv.check_disparity(data)
                frame = RosFrame(camera, color.header.stamp.to_sec(), bgr,
                                 disparity=conv.image_from_msg(data.image, ["32FC1"]).copy())
                geometry = DisparityGeometryMsg(float(data.f), float(data.T), float(data.min_disparity),
                                                float(data.max_disparity))
            else:
                frame = RosFrame(camera, color.header.stamp.to_sec(), bgr,
                                 depth_mm=conv.image_from_msg(data, ["16UC1"]).copy())
                geometry = None
        except conv.MessageError as err:
            self._refuse(camera, err)
            return
        with self._lock:
            self._frames[camera].append(frame)
            if geometry is not None:
                self._geometry = geometry

    def _on_joints(self, msg: JointState) -> None:
        try:
            q = conv.joint_positions_from_msg(msg, self.limits.joint_names, self.limits.lower, self.limits.upper)
        except conv.MessageError as err:
            rospy.logerr_throttle(5.0, f"calibrate_cell: a joint state refused: {err}")
            return
        order = [list(msg.name).index(n) for n in self.limits.joint_names]
        qd = np.array([msg.velocity[i] for i in order]) if len(msg.velocity) == len(msg.name) else None
        with self._lock:
            self._joints.append((msg.header.stamp.to_sec(), np.asarray(q, dtype=float), qd))

    def wait_ready(self, timeout_s: float) -> None:
        """Return once every camera's intrinsics and frames, a joint state and the trajectory
        action are there; CalibrationError naming what is missing after ``timeout_s`` wall s."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                missing = [c for c, frames in self._frames.items() if not frames or c not in self.intrinsics]
                if not self._joints:
                    missing.append("joint_states")
                if self._geometry is None:
                    missing.append("the stereo disparity's geometry")
            if not missing and self.action.wait_for_server(rospy.Duration(0.05)):
                return
            if not missing:
                missing.append(rospy.resolve_name(ACTION))
            if time.monotonic() > deadline or rospy.is_shutdown():
                refused = "; ".join(f"{c}: {why}" for c, why in self._refused.items())
                raise CalibrationError(f"no {', '.join(missing)} within {timeout_s:.0f} s"
                                       + (f" (refused: {refused})" if refused else ""))
            time.sleep(POLL_S)

    # --- the Cell interface -------------------------------------------------------------------
    @property
    def time(self) -> float:
        return rospy.get_time()

    def stereo_geometry(self) -> DisparityGeometryMsg:
        with self._lock:
            if self._geometry is None:
                raise CalibrationError("no stereo disparity image yet")
            return self._geometry

    def _wait(self, done: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline, wall_deadline = self.time + timeout_s, time.monotonic() + wall_guard_s(timeout_s)
        while not done():
            if self.time > deadline or time.monotonic() > wall_deadline or rospy.is_shutdown():
                raise CalibrationError(f"{what} within {timeout_s:.1f} s")
            time.sleep(POLL_S)

    def frames_after(self, cameras: Sequence[str], since: float, count: int,
                     timeout_s: float) -> dict[str, list[RosFrame]]:
        got: dict[str, list[RosFrame]] = {c: [] for c in cameras}

        def collect() -> bool:
            with self._lock:
                for c in cameras:
                    newest = got[c][-1].capture_time if got[c] else since + 1e-9
                    got[c].extend(f for f in self._frames[c] if f.capture_time > newest)
                    del got[c][count:]
            return all(len(v) >= count for v in got.values())

        self._wait(collect, timeout_s, f"no {count} fresh frames from {', '.join(cameras)}")
        return got

    def joint_state_at(self, stamp: float) -> np.ndarray:
        with self._lock:
            for t, q, _ in reversed(self._joints):
                if t <= stamp + 1e-9:
                    return q.copy()
        raise CalibrationError(f"no joint state at or before t = {stamp:.3f} s")

    def joint_positions(self) -> np.ndarray:
        with self._lock:
            if not self._joints:
                raise CalibrationError("no joint state yet")
            return self._joints[-1][1].copy()

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        return self._tip.fk(q)[:3, 3]

    def command_trajectory(self, traj: Trajectory) -> None:
        if not self._moved:
            self.confirm("the arm will move through the calibration poses: clear its workspace")
            self._moved = True
        self.action.send_goal(FollowJointTrajectoryGoal(
            trajectory=conv.joint_trajectory_msg(traj, self.limits.joint_names)))
        deadline = time.monotonic() + GOAL_ANSWER_WALL_S
        while self.action.get_state() == GoalStatus.PENDING:
            if time.monotonic() > deadline or rospy.is_shutdown():
                self.action.cancel_goal()
                raise CalibrationError(f"the controller did not answer a goal within {GOAL_ANSWER_WALL_S:.0f} s")
            time.sleep(POLL_S)
        if self.action.get_state() in (GoalStatus.REJECTED, GoalStatus.RECALLED):
            raise CommandRefused(self.action.get_goal_status_text() or "the controller rejected the goal")

    def wait_until_still(self, timeout_s: float) -> None:
        finished = (GoalStatus.SUCCEEDED, GoalStatus.ABORTED, GoalStatus.PREEMPTED, GoalStatus.REJECTED,
                    GoalStatus.RECALLED, GoalStatus.LOST)
        self._wait(lambda: self.action.get_state() in finished, timeout_s, "the move did not end")
        state = self.action.get_state()
        if state != GoalStatus.SUCCEEDED:
            raise CalibrationError(f"the move ended {GOAL_STATES.get(state, state)}: "
                                   f"{self.action.get_goal_status_text()}")

        def still() -> bool:   # a driver that gives no velocities: the goal's success says it
            with self._lock:
                if not self._joints:
                    return False
                qd = self._joints[-1][2]
            return qd is None or float(np.max(np.abs(qd))) < STILL_RAD_S

        self._wait(still, timeout_s, "the arm did not come to rest")

    def jump_arm(self, q: np.ndarray) -> None:
        raise CalibrationError("a live cell cannot set the arm at a pose: use motion 'trajectory'")

    def has_target(self, name: str) -> bool:
        return self.targets.has(name)

    def place_target(self, name: str, position_world: Vector) -> None:
        self.targets.place(name, position_world)

    def remove_target(self, name: str) -> None:
        self.targets.remove(name)

    def hold_on_tip(self, name: str, offset_m: float) -> None:
        self.targets.hold_on_tip(name, offset_m)
