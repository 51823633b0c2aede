"""Continuous servoing for the final approach: position-based servoing on joint velocities.

The paper's segmented servo stops the arm before each new plan, which limits it to ~1 Hz; its
conclusion names a velocity controller for the final approach as the next step. This is that
controller, for ``/joint_group_vel_controller/command`` at the joint-state rate:

1. the tip's goal point (:class:`~hybrid_vs.planning.replanner.ScenarioGoal`, on the tool axis
   a* of eq. 1) gives a twist: linear, the target's velocity (feed-forward, from the
   prediction; a P controller alone trails a moving goal by speed / gain), less, for a goal
   that touches the target, any part that would advance the tip along the axis, plus the position
   error times ``gain_per_s``; across the tool axis ``moving_gain_per_s`` while the target
   moves (an overshoot along the axis pushes into the target, the stereo's depth noise lies
   along it, and a target at rest needs no haste), capped at
   ``speed_fraction`` x the TCP speed limit; angular ``axis_gain_per_s`` x the tool axis's
   error toward a* (no turn about the axis itself), capped at ``max_axis_rate_rad_s``;
2. a damped-least-squares inverse of the tip Jacobian maps it to joint rates
   (:func:`damped_least_squares`): the damping grows as the smallest singular value falls under
   ``singular_value_threshold``, and, as MoveIt Servo does, the command is scaled down as the
   condition number rises from ``condition_slowdown`` and halts at ``condition_halt``;
3. joints inside ``joint_limit_margin_rad`` of a position limit slow the whole command as they
   move toward it, and the joint velocity and TCP limits scale it as a whole (the direction
   is kept);
4. ruckig limits its acceleration and jerk online (:class:`JerkLimiter`); where its output's
   TCP speed would exceed the cap (each joint follows its own profile), it is scaled back.

Straight at a ball it touches, the tip closes on the ball's surface no faster than ``gain_per_s``
x its gap to it (:func:`closing_limit`; toward the nearer of where the ball is predicted and where
it was last seen, since a stopped ball's prediction runs on past it for a few tenths of a second),
whatever the moving gain and the feed-forward ask, and what is sent is held to that too: the arm
lags its command (ruckig moves every joint together, and a turn of the tool axis can hold the
wrist for a few tenths of a second), and a tip that follows a carried ball would otherwise meet
it at the carry's speed when it stops, and push it.

Toward a ball from beside or behind it (the ball carried past the tip), the goal point is first
the segments' way round it (:func:`hybrid_vs.planning.approach.approach_via`, the replanner's
``segments.approach_clearance_m`` and ``approach_margin_m``), so the tip never cuts through the
ball to reach the side that faces the tool.

It halts (decelerates to zero, jerk-limited) on a stale joint state or a stale target, and
inside ``deadband_m`` of the goal (for a goal that presses on its target, the goal lies
``deadband_m`` beyond the segments' aim, ``press_m`` past the seen surface: the tip, coming along
the axis, rests at the band's near edge, where the segments bring it; for a ball met head on, the
band's near edge lies ``ball_rest_m`` in front of its seen surface, and the halt too keeps to the
closing cap). It never stops sending: the UR's velocity
controller keeps its last command, so a halt is a stream of zeros, not silence.

ROS-free. Units: m, rad, s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np
import ruckig

from hybrid_vs.arm.trajectory import ArmLimits
from hybrid_vs.config import ConfigError, checked_fields, float_in, vector_of
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.planning.approach import approach_via
from hybrid_vs.planning.replanner import ScenarioGoal

N_JOINTS = 6


@dataclass(frozen=True)
class VelocityServoParams:
    """config/velocity_servo.yaml ``servo`` (see the module docstring)."""

    gain_per_s: float = 3.0                # tip velocity per metre of error (1/s)
    moving_gain_per_s: float = 3.0         # ... across the tool axis while the target moves (1/s)
    axis_gain_per_s: float = 2.0           # tool-axis turn rate per radian of error (1/s)
    max_axis_rate_rad_s: float = 0.5       # the tool axis turns no faster than this (rad/s)
    speed_fraction: float = 0.9            # of the TCP speed limit
    limit_fraction: float = 0.9            # of each joint's velocity and acceleration limit
    jerk: tuple = (30.0,) * N_JOINTS       # rad/s^3, per joint (ruckig)
    singular_value_threshold: float = 0.05  # below it the damping grows (Jacobian units)
    damping_max: float = 0.05              # the damping at a singular value of 0
    condition_slowdown: float = 40.0       # condition number where the command starts to slow
    condition_halt: float = 80.0           # ... and where it halts
    joint_limit_margin_rad: float = 0.1    # a joint this close to a limit slows toward it
    deadband_m: float = 0.001              # closer to the goal than this: zero velocity
    ball_rest_m: float = 0.001             # a ball it touches: the band's near edge this far in front of its surface
    joint_state_timeout_s: float = 0.05    # an older joint state halts
    target_timeout_s: float = 0.4          # a target estimate stamped longer ago halts

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], where: str = "velocity_servo.servo") -> "VelocityServoParams":
        """From a mapping (config/velocity_servo.yaml ``servo``); ConfigError naming a bad value."""
        pos = float_in
        fields = checked_fields(spec, {
            "gain_per_s": pos(0.01, 50.0), "moving_gain_per_s": pos(0.01, 50.0), "axis_gain_per_s": pos(0.0, 50.0),
            "max_axis_rate_rad_s": pos(0.0, 10.0),
            "speed_fraction": pos(0.01, 1.0), "limit_fraction": pos(0.01, 1.0),
            "jerk": vector_of(N_JOINTS, 1e-3),
            "singular_value_threshold": pos(1e-6, 10.0), "damping_max": pos(0.0, 10.0),
            "condition_slowdown": pos(1.0, 1e6), "condition_halt": pos(1.0, 1e6),
            "joint_limit_margin_rad": pos(1e-4, 1.0), "deadband_m": pos(0.0, 0.1), "ball_rest_m": pos(0.0, 0.1),
            "joint_state_timeout_s": pos(1e-3, 10.0), "target_timeout_s": pos(1e-3, 10.0)}, where)
        params = cls(**fields)
        if params.condition_halt <= params.condition_slowdown:
            raise ConfigError(f"{where}.condition_halt: {params.condition_halt} must exceed "
                              f"condition_slowdown {params.condition_slowdown}")
        if params.ball_rest_m > params.deadband_m:
            raise ConfigError(f"{where}.ball_rest_m: {params.ball_rest_m} must not exceed "
                              f"deadband_m {params.deadband_m}")
        return params


@dataclass(frozen=True)
class DlsResult:
    """Joint rates (rad/s) for a twist, the scale applied for the singularity (0..1) and the
    Jacobian's condition number."""

    qd: np.ndarray
    scale: float
    condition: float


def damped_least_squares(jacobian: np.ndarray, twist: np.ndarray, params: VelocityServoParams) -> DlsResult:
    """qd = J^T (J J^T + lambda^2 I)^-1 twist, with lambda^2 = damping_max^2 (1 - (s_min / s0)^2)
    where the smallest singular value s_min is under s0 (``singular_value_threshold``), else 0;
    then scaled by 1 below ``condition_slowdown``, linearly to 0 at ``condition_halt``."""
    u, s, vt = np.linalg.svd(np.asarray(jacobian, dtype=float))
    s_min = float(s[-1])
    s0 = params.singular_value_threshold
    lam2 = params.damping_max ** 2 * (1.0 - (s_min / s0) ** 2) if s_min < s0 else 0.0
    inv = s / (s * s + lam2) if lam2 > 0.0 else np.where(s > 0.0, 1.0 / np.maximum(s, 1e-300), 0.0)
    qd = vt.T @ (inv * (u.T @ np.asarray(twist, dtype=float)))
    condition = float(s[0] / s_min) if s_min > 0.0 else math.inf
    lo, hi = params.condition_slowdown, params.condition_halt
    scale = 1.0 if condition <= lo else max(0.0, (hi - condition) / (hi - lo))
    return DlsResult(qd * scale, scale, condition)


def joint_limit_scale(q: np.ndarray, qd: np.ndarray, limits: ArmLimits, margin_rad: float) -> float:
    """The factor (0..1) for ``qd``: for each joint within ``margin_rad`` of a position limit and
    moving toward it, its distance to the limit over the margin; the smallest of them."""
    scale = 1.0
    for i, (qi, vi) in enumerate(zip(q, qd)):
        room = limits.upper[i] - qi if vi > 0.0 else qi - limits.lower[i] if vi < 0.0 else math.inf
        if room < margin_rad:
            scale = min(scale, max(0.0, room) / margin_rad)
    return scale


class JerkLimiter:
    """ruckig on joint velocities: each call moves the command one cycle toward the wanted
    velocities within the acceleration and jerk limits, from the state it last gave."""

    def __init__(self, dt_s: float, max_velocity: np.ndarray, max_acceleration: np.ndarray,
                 max_jerk: np.ndarray) -> None:
        self.dt_s = float(dt_s)
        self._otg = ruckig.Ruckig(N_JOINTS, self.dt_s)
        self._inp = ruckig.InputParameter(N_JOINTS)
        self._out = ruckig.OutputParameter(N_JOINTS)
        self._inp.control_interface = ruckig.ControlInterface.Velocity
        self._inp.max_velocity = [float(v) for v in max_velocity]
        self._inp.max_acceleration = [float(a) for a in max_acceleration]
        self._inp.max_jerk = [float(j) for j in max_jerk]
        self._inp.target_acceleration = [0.0] * N_JOINTS
        self.velocity = np.zeros(N_JOINTS)
        self.acceleration = np.zeros(N_JOINTS)

    def reset(self, velocity: np.ndarray) -> None:
        """Start from ``velocity`` (rad/s) at zero acceleration (the measured state at a switch)."""
        self.velocity = np.asarray(velocity, dtype=float).copy()
        self.acceleration = np.zeros(N_JOINTS)

    def scale(self, factor: float) -> None:
        """Scale the state it gives (velocity and acceleration) by ``factor`` (0..1): the
        caller sends less than it gave."""
        self.velocity = self.velocity * float(factor)
        self.acceleration = self.acceleration * float(factor)

    def step(self, wanted: np.ndarray) -> np.ndarray:
        """The next cycle's velocities (rad/s) toward ``wanted``."""
        inp = self._inp
        inp.current_position = [0.0] * N_JOINTS
        inp.current_velocity = self.velocity.tolist()
        inp.current_acceleration = self.acceleration.tolist()
        inp.target_velocity = [float(v) for v in wanted]
        result = self._otg.update(inp, self._out)
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise RuntimeError(f"ruckig failed on the velocity command: {result}")
        self.velocity = np.array(self._out.new_velocity)
        self.acceleration = np.array(self._out.new_acceleration)
        return self.velocity.copy()


def closing_limit(tip: np.ndarray, centre: np.ndarray, radius_m: float, gain_per_s: float) -> tuple[np.ndarray, float]:
    """How fast the tip (m, world) may close on a sphere's surface about ``centre`` (m, world):
    (the unit direction to the centre, the speed cap m/s), the cap ``gain_per_s`` x the gap to
    the surface (m; 0 inside it), so the tip closes on the surface as the gain alone closes on a
    goal at rest, whatever else the twist does (the moving gain across the axis, the feed-forward)."""
    to_centre = np.asarray(centre, dtype=float) - np.asarray(tip, dtype=float)
    distance = float(np.linalg.norm(to_centre))
    normal = to_centre / distance if distance > 0.0 else np.zeros(3)
    return normal, gain_per_s * max(0.0, distance - radius_m)


def approach_capped(linear: np.ndarray, normal: np.ndarray, cap_mps: float) -> np.ndarray:
    """``linear`` (m/s) with its part along ``normal`` (unit) no faster than ``cap_mps``; the rest
    (along the surface, or away from it) left alone."""
    toward = float(linear @ normal)
    return linear - (toward - cap_mps) * normal if toward > cap_mps else linear


@dataclass
class VelocityCommand:
    """One cycle's command: joint velocities (rad/s), why it halts ('' when it servos), the
    goal point (m, world; None while halted without a target) and its distance from the tip (m)."""

    qd: np.ndarray
    halt: str
    goal_world: Optional[np.ndarray] = None
    distance_m: float = math.nan
    condition: float = math.nan
    scale: float = 1.0        # what the limits left of the wanted twist (0..1)


@dataclass
class VelocityServo:
    """The final approach's controller (see the module docstring). Call :meth:`update` at every
    joint state; send what it returns."""

    solver: IKSolver
    limits: ArmLimits
    goal: ScenarioGoal
    axis_for: Any                      # (tip, target, current axis) -> a* (unit, world)
    params: VelocityServoParams
    dt_s: float
    approach_clearance_m: float = 0.0   # the segments' approach around a ball (0: straight at it)
    approach_margin_m: float = 0.0
    limiter: JerkLimiter = field(init=False)
    in_deadband: bool = field(init=False, default=False)

    def __post_init__(self) -> None:
        frac = self.params.limit_fraction
        self.limiter = JerkLimiter(self.dt_s, frac * self.limits.velocity, frac * self.limits.acceleration,
                                   np.asarray(self.params.jerk, dtype=float))

    def start(self, qd_measured: np.ndarray) -> None:
        """The velocity controller has just started, the arm moving at ``qd_measured`` (rad/s)."""
        self.limiter.reset(qd_measured)
        self.in_deadband = False

    def _halt(self, why: str) -> VelocityCommand:
        return VelocityCommand(self.limiter.step(np.zeros(N_JOINTS)), why)

    def _capped(self, command: np.ndarray, jac: np.ndarray, closing: Optional[tuple]) -> np.ndarray:
        """The limiter's ``command`` (rad/s), scaled back (the limiter's state with it) where the
        tip would close on the ball faster than ``closing``'s cap (see :func:`closing_limit`;
        None: no cap). The arm lags its command (a turn of the tool axis can hold the wrist for a
        few tenths of a second): what is sent never closes on the ball faster than the cap either."""
        if closing is None:
            return command
        return self._held_to(command, float((jac[:3] @ command) @ closing[0]), closing[1])

    def _held_to(self, command: np.ndarray, speed: float, cap: float) -> np.ndarray:
        """``command`` (rad/s), whose ``speed`` (m/s) is over ``cap`` (m/s), scaled back to it
        with the limiter's state; else as it is."""
        if speed <= cap:
            return command
        self.limiter.scale(cap / speed)
        return self.limiter.velocity.copy()

    def update(self, now_s: float, q: Optional[np.ndarray], q_stamp_s: float,
               target: Optional[tuple[float, np.ndarray]],
               target_velocity_mps: Optional[np.ndarray] = None,
               seen_world: Optional[np.ndarray] = None) -> VelocityCommand:
        """The command at ``now_s`` (s) from the joint positions ``q`` (rad) measured at
        ``q_stamp_s`` and the target (stamp s, position m world, as predicted for ``now_s``;
        None: none) moving at ``target_velocity_mps`` (m/s, world; None: at rest), last seen at
        ``seen_world`` (m, world, as measured; None: the prediction only)."""
        p = self.params
        if q is None:
            return self._halt("no joint states yet")
        if now_s - q_stamp_s > p.joint_state_timeout_s:
            return self._halt(f"joint states {now_s - q_stamp_s:.3f} s old")
        if target is None:
            return self._halt("no target")
        stamp_s, target_world = target
        if now_s - stamp_s > p.target_timeout_s:
            return self._halt(f"target {now_s - stamp_s:.2f} s old")
        q = np.asarray(q, dtype=float)
        pose, jac = self.solver.pose_and_jacobian(q)
        tip, axis_now = pose[:3, 3], pose[:3, 2]
        axis = self.axis_for(tip, np.asarray(target_world, dtype=float), axis_now)
        goal = self.goal.touch_point(target_world, axis)
        front = self.goal.kind == "sphere_surface" and self.goal.touches   # straight at the ball's front
        if front and self.approach_clearance_m > 0.0:
            # from beside or behind the ball, around it first, as the segments go (planning.approach)
            via = approach_via(tip, target_world, self.goal.radius_m, -axis, self.approach_clearance_m,
                               self.approach_margin_m)
            if via is not None:
                goal, front = via, False
        if self.goal.press_m > 0.0 or front:
            # the tip comes along the axis and rests where it enters the deadband, deadband_m in
            # front of its goal; that edge is put where it should rest: for a goal that presses on
            # its target (the straw's mouth), where the segments aim (press_m beyond the seen
            # surface), so both rest alike; for a ball met head on, ball_rest_m in front of it
            rest_m = self.goal.press_m if self.goal.press_m > 0.0 else -p.ball_rest_m   # beyond the surface
            goal = goal + (rest_m + p.deadband_m) * axis
        closing = None
        if front:   # (on the way round, the path keeps off the ball, and a straight brake would not)
            # the closing cap, toward the nearer of where the ball is predicted and where it was
            # last seen: when a carried ball stops, the prediction runs on past it for a few
            # tenths of a second
            centres = [np.asarray(target_world, dtype=float)]
            if seen_world is not None:
                centres.append(np.asarray(seen_world, dtype=float))
            closing = min((closing_limit(tip, c, self.goal.radius_m, p.gain_per_s) for c in centres),
                          key=lambda limit: limit[1])
        error = goal - tip
        distance = float(np.linalg.norm(error))
        # hysteresis: in at the deadband, out at twice it
        moving = target_velocity_mps is not None and float(np.linalg.norm(target_velocity_mps)) > 0.0
        self.in_deadband = not moving and distance < p.deadband_m * (2.0 if self.in_deadband else 1.0)
        if self.in_deadband:   # halting, the tip still never closes on the ball faster than the cap
            return VelocityCommand(self._capped(self.limiter.step(np.zeros(N_JOINTS)), jac, closing), "",
                                   goal, distance)
        speed_max = p.speed_fraction * self.limits.tcp_speed_limit
        along = float(error @ axis) * axis
        across_gain = p.moving_gain_per_s if moving else p.gain_per_s
        linear = across_gain * (error - along) + p.gain_per_s * along
        if moving:
            # toward a goal that touches, the feed-forward never advances the tip along the axis: a
            # target that yields (a ball in a hand) moves away when pushed, and following it would push on
            feed = np.asarray(target_velocity_mps, dtype=float)
            if self.goal.touches:
                feed = feed - max(0.0, float(feed @ axis)) * axis
            linear = linear + feed
        if closing is not None:
            linear = approach_capped(linear, *closing)
        speed = float(np.linalg.norm(linear))
        if speed > speed_max:
            linear *= speed_max / speed
        angular = p.axis_gain_per_s * np.cross(axis_now, axis)
        rate = float(np.linalg.norm(angular))
        if rate > p.max_axis_rate_rad_s:
            angular *= p.max_axis_rate_rad_s / rate
        dls = damped_least_squares(jac, np.concatenate([linear, angular]), p)
        scale = dls.scale * joint_limit_scale(q, dls.qd, self.limits, p.joint_limit_margin_rad)
        qd = dls.qd * (scale / dls.scale) if dls.scale > 0.0 else dls.qd
        over = float(np.max(np.abs(qd) / (p.limit_fraction * self.limits.velocity)))
        if over > 1.0:
            qd, scale = qd / over, scale / over
        tcp = float(np.linalg.norm(jac[:3] @ qd))
        if tcp > speed_max:
            qd, scale = qd * (speed_max / tcp), scale * speed_max / tcp
        halt = "" if dls.scale > 0.0 else f"near a singularity (condition number {dls.condition:.0f})"
        command = self._capped(self.limiter.step(qd), jac, closing)
        # ruckig moves each joint on its own profile: on the way between two commands within the
        # TCP limit, their mix may exceed it; what is sent never does
        command = self._held_to(command, float(np.linalg.norm(jac[:3] @ command)), speed_max)
        return VelocityCommand(command, halt, goal, distance, dls.condition, scale)
