"""The segmented replanner (the paper's "Position Based Motion Control" and "Planning Strategy",
Fig. 4), ROS-free: the replanner node and the in-process runner both drive it.

A segment k goes from q*_{k-1} to q*_k:

1. the goal position y*_k follows eq. 1 from where the segment starts toward the scenario's goal
   point s_{k-1} (the ball's surface point facing the tip, the bulls-eye's centre, ...), clamped to
   the workcell bounds; the tool axis a*_k follows the yaw limit (:mod:`hybrid_vs.planning.eq1`);
2. q*_k minimises eq. 2 from q*_{k-1} within the joint limits (:mod:`hybrid_vs.planning.eq2`);
3. the joint-space line q*_{k-1} -> q*_k is time-parametrised under the joint and TCP limits
   (:mod:`hybrid_vs.planning.timing`).

:class:`SegmentScheduler` runs planning and execution in parallel: while segment k executes,
segment k+1 is planned from k's expected end state q*_k with the newest target estimate
(re-planned whenever a newer estimate arrives), and it is sent when k has been executed. A
segment ends when both are done.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Mapping, Optional

import numpy as np

from hybrid_vs.arm.trajectory import ArmLimits, Trajectory
from hybrid_vs.config import (
    ConfigError,
    as_bool,
    as_float,
    checked_fields,
    choice_of,
    float_in,
    reject_unknown,
    vector_of,
)
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.planning.approach import approach_via
from hybrid_vs.planning.eq1 import GoalParams, goal_position, goal_yaw, tool_axis
from hybrid_vs.planning.eq2 import Eq2Result, Eq2Weights, solve_eq2
from hybrid_vs.planning.hold import HoldRules, TickInputs
from hybrid_vs.planning.timing import TimingParams, stop_trajectory, time_line

GOAL_KINDS = ("point", "sphere_surface")
AXIS_MODES = ("horizontal", "down")
DOWN = np.array([0.0, 0.0, -1.0])
REPLAN_START_TOL_RAD = 1e-4  # a planned segment whose start moved more than this is planned again


@dataclass(frozen=True)
class ScenarioGoal:
    """Where the tip goes relative to the tracked target (m, world) and when it is there.

    ``point``: the estimate plus ``offset_m`` (the bulls-eye's centre, the mouth, above the palm).
    ``sphere_surface``: the point of a sphere of ``radius_m`` about the estimate that faces the
    approaching tool, i.e. the centre less ``radius_m`` along the tool axis a*.
    ``axis``: ``horizontal`` (eq. 1's yaw toward the operator) or ``down`` (the hand delivery).
    ``tolerance_m``: the scored distance at which the servo has converged.
    ``touches``: the tip ends in contact with the target (false: it keeps off it, as the follow
    experiment's standoff does); the velocity servo never feeds the target's motion forward
    along the axis of a goal that touches, since a target that yields moves away when pushed.
    ``press_m``: the segmented replanner aims a ``point`` goal this far beyond the seen surface
    along the tool axis a* (m, :meth:`segment_point`): it holds anywhere within
    ``segments.hold_m`` in front of its aim, and half of that centres the band where the tip
    comes to rest on the surface (the straw's mouth). The velocity servo, which rests where
    it enters its deadband, puts the band's near edge at that aim (:mod:`hybrid_vs.planning.velocity`); the trial
    monitor takes :meth:`touch_point` itself."""

    kind: str = "point"
    radius_m: float = 0.0
    offset_m: tuple = (0.0, 0.0, 0.0)
    axis: str = "horizontal"
    tolerance_m: float = 0.005
    touches: bool = True
    press_m: float = 0.0

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "goal") -> "ScenarioGoal":
        goal = cls(**checked_fields(spec, {"kind": choice_of(GOAL_KINDS), "axis": choice_of(AXIS_MODES),
                                           "radius_m": float_in(0.0, 1.0), "offset_m": vector_of(3),
                                           "tolerance_m": float_in(1e-4, 0.5), "touches": as_bool,
                                           "press_m": float_in(0.0, 0.02)}, where))
        if goal.kind == "sphere_surface" and goal.radius_m <= 0.0:
            raise ConfigError(f"{where}.radius_m: a sphere_surface goal needs a radius > 0")
        if goal.press_m > 0.0 and (goal.kind != "point" or not goal.touches):
            raise ConfigError(f"{where}.press_m: only a point goal that touches presses on its target")
        return goal

    def touch_point(self, target_world: np.ndarray, axis_world: np.ndarray) -> np.ndarray:
        """The tip's goal point s (m, world) for a target estimate and the tool axis a*."""
        target_world = np.asarray(target_world, dtype=float)
        if self.kind == "sphere_surface":
            return target_world - self.radius_m * np.asarray(axis_world, dtype=float)
        return target_world + np.asarray(self.offset_m)

    def segment_point(self, target_world: np.ndarray, axis_world: np.ndarray) -> np.ndarray:
        """Where a segment aims the tip (m, world): :meth:`touch_point`, ``press_m`` further
        along the tool axis a*."""
        return self.touch_point(target_world, axis_world) + self.press_m * np.asarray(axis_world, dtype=float)

    def error_m(self, tip_world: np.ndarray, target_world: np.ndarray) -> float:
        """The scored distance (m): tip to the sphere's surface, or tip to the goal point."""
        d = np.asarray(tip_world, dtype=float) - np.asarray(target_world, dtype=float)
        if self.kind == "sphere_surface":
            return abs(float(np.linalg.norm(d)) - self.radius_m)
        return float(np.linalg.norm(d - np.asarray(self.offset_m)))


@dataclass(frozen=True)
class SegmentParams:
    """Segment rules: no segment for a goal closer than ``hold_m`` (m) to where it would start;
    an eq. 2 solution farther than ``max_goal_error_m`` (m) from y* means the goal is out of
    reach; a segment counts as executed once the arm is within ``arrive_tol_rad`` of q*_k, and
    as lost (the driver refused it) ``overrun_s`` after its planned end. Once the arm rests where
    the last segment or stop ended (the controller's reference), the next starts there, not at
    the measured joints, which lag the reference and may be late, if they are within
    ``reference_tol_rad`` of it. After the controller refuses a segment, none is sent for
    ``refusal_backoff_s`` (s), doubled at each refusal in a row up to ``overrun_s``, so that the
    next is planned from joints that have caught up rather than re-sent into the same refusal.
    A ball (a ``sphere_surface`` goal that touches) is approached from in front: where the line
    to its surface point would dig more than ``approach_margin_m`` into it, the segment goes
    first to ``approach_clearance_m`` off the surface and around it (0: straight, the paper;
    :mod:`hybrid_vs.planning.approach`)."""

    hold_m: float = 0.002
    max_goal_error_m: float = 0.01
    arrive_tol_rad: float = 0.005
    overrun_s: float = 1.0
    reference_tol_rad: float = 0.05
    refusal_backoff_s: float = 0.1
    approach_clearance_m: float = 0.0
    approach_margin_m: float = 0.001

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "segments") -> "SegmentParams":
        return cls(**checked_fields(spec, {"hold_m": float_in(0.0, 0.1), "max_goal_error_m": float_in(1e-4, 1.0),
                                           "arrive_tol_rad": float_in(1e-5, 0.1), "overrun_s": float_in(0.0, 30.0),
                                           "reference_tol_rad": float_in(0.0, 0.5),
                                           "refusal_backoff_s": float_in(0.0, 30.0),
                                           "approach_clearance_m": float_in(0.0, 0.2),
                                           "approach_margin_m": float_in(0.0, 0.05)},
                                    where))


@dataclass(frozen=True)
class ReplannerConfig:
    """Everything the replanner reads from config/replanner.yaml for one scenario goal, and the
    rate (Hz) at which the scheduler ticks."""

    eq1: GoalParams
    eq2: Eq2Weights
    timing: TimingParams
    segments: SegmentParams
    goal: ScenarioGoal
    rate_hz: float = 50.0
    hold: HoldRules = HoldRules()

    @classmethod
    def from_dict(cls, spec: Mapping, goal_name: str, where: str = "replanner",
                  cell: Mapping | None = None) -> "ReplannerConfig":
        """Parse the replanner config; ``goal_name`` picks the entry of ``goals`` (a target)."""
        reject_unknown(spec, ("eq1", "eq2", "timing", "segments", "goals", "rate_hz", "hold"), where)

        def name(key: str) -> str:  # "replanner.eq1", or "~eq1" for a node's private params
            return where + key if where.endswith("~") else f"{where}.{key}"

        goals = spec.get("goals", {})
        if not isinstance(goals, Mapping) or goal_name not in goals:
            raise ConfigError(f"{name('goals')}: no goal for target {goal_name!r}")
        sections = {}
        for key in ("eq1", "eq2", "timing", "segments", "hold"):
            sections[key] = spec.get(key, {})
            if not isinstance(sections[key], Mapping):
                raise ConfigError(f"{name(key)}: expected a mapping, got {sections[key]!r}")
        return cls(eq1=GoalParams.from_dict(sections["eq1"], name("eq1"), cell),
                   eq2=Eq2Weights.from_dict(sections["eq2"], name("eq2")),
                   timing=TimingParams.from_dict(sections["timing"], name("timing")),
                   segments=SegmentParams.from_dict(sections["segments"], name("segments")),
                   goal=ScenarioGoal.from_dict(goals[goal_name], f"{name('goals')}.{goal_name}"),
                   rate_hz=as_float(spec.get("rate_hz", 50.0), name("rate_hz"), 1.0, 500.0),
                   hold=HoldRules.from_dict(sections["hold"], name("hold")))


@dataclass
class Segment:
    """A planned segment: joint start and goal (rad), X*_k = (y*_k (m), a*_k), the goal point
    s_{k-1} (m) it was planned for and that estimate's stamp (s), its trajectory, its eq. 2
    solution and the planning time (ms). ``index`` is set when it is sent. ``kind`` is
    ``segment``, or ``stop`` for the deceleration to rest when the target is lost (no eq. 2;
    its trajectory starts from the controller's current state)."""

    q_start: np.ndarray
    q_goal: np.ndarray
    y_goal: np.ndarray
    axis_goal: np.ndarray
    goal_point: np.ndarray
    target_stamp_s: float
    trajectory: Trajectory
    eq2: Optional[Eq2Result]
    plan_ms: float
    index: int = -1
    kind: str = "segment"

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration


@dataclass
class PlanOutcome:
    """What planning gave: ``planned`` (with a segment), ``hold`` (the goal is already within
    hold_m of the start), or ``unreachable`` (with the reason); and the time it took (ms)."""

    status: str
    segment: Optional[Segment]
    detail: str
    plan_ms: float
    q_start: np.ndarray
    target_stamp_s: float


def goal_axis(goal: ScenarioGoal, eq1: GoalParams, y_start: np.ndarray, target_world: np.ndarray,
              current_axis: Optional[np.ndarray] = None) -> np.ndarray:
    """a* (unit, world): horizontal at eq. 1's clamped yaw from ``y_start`` toward the target
    (the tool's current yaw when the target is under the tip, see :func:`goal_yaw`), or straight
    down for a ``down`` goal."""
    if goal.axis == "down":
        return DOWN.copy()
    current_yaw = None if current_axis is None else math.atan2(current_axis[1], current_axis[0])
    return tool_axis(goal_yaw(y_start, target_world, eq1, current_yaw))


def goal_pose(y_goal: np.ndarray, axis_goal: np.ndarray) -> np.ndarray:
    """X*_k as a 4x4 pose in world: origin y* (m), z axis a*, x axis as close to down as a* allows
    (along +x when a* points down)."""
    z = np.asarray(axis_goal, dtype=float) / np.linalg.norm(axis_goal)
    ref = np.array([0.0, 0.0, -1.0]) if abs(z[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x = ref - (ref @ z) * z
    x /= np.linalg.norm(x)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = x, np.cross(z, x), z, y_goal
    return pose


class SegmentPlanner:
    """Plans one segment from a joint state toward a target estimate (see the module docstring)."""

    def __init__(self, solver: IKSolver, limits: ArmLimits, config: ReplannerConfig) -> None:
        self.solver = solver
        self.limits = limits
        self.config = config

    def tip(self, q: np.ndarray) -> np.ndarray:
        """Tip position (m, world) at q (rad)."""
        return self.solver.fk_batch(q)[0, :3, 3]

    def tips(self, qs: np.ndarray) -> np.ndarray:
        """Tip positions (N, 3) (m, world) at qs (N, 6) (rad)."""
        return self.solver.fk_batch(qs)[:, :3, 3]

    def axis_for(self, y_start: np.ndarray, target_world: np.ndarray,
                 current_axis: Optional[np.ndarray] = None) -> np.ndarray:
        """a* for a segment from ``y_start`` toward ``target_world`` (see :func:`goal_axis`)."""
        return goal_axis(self.config.goal, self.config.eq1, y_start, target_world, current_axis)

    def plan(self, q_start: np.ndarray, target_world: np.ndarray, target_stamp_s: float) -> PlanOutcome:
        """Segment from ``q_start`` (rad) toward the estimate ``target_world`` (m, world)."""
        started = time.perf_counter()
        cfg = self.config
        q_start = np.asarray(q_start, dtype=float).copy()
        world_T_tip = self.solver.fk_batch(q_start)[0]
        y_start = world_T_tip[:3, 3]
        axis = self.axis_for(y_start, target_world, world_T_tip[:3, 2])
        point = cfg.goal.segment_point(target_world, axis)

        def outcome(status: str, segment: Optional[Segment], detail: str) -> PlanOutcome:
            ms = 1e3 * (time.perf_counter() - started)
            if segment is not None:
                segment.plan_ms = ms
            return PlanOutcome(status, segment, detail, ms, q_start, target_stamp_s)

        if float(np.linalg.norm(point - y_start)) < cfg.segments.hold_m:
            return outcome("hold", None, f"goal point within {cfg.segments.hold_m * 1e3:.1f} mm of the tip")
        aims = [point]
        if cfg.goal.kind == "sphere_surface" and cfg.goal.touches and cfg.segments.approach_clearance_m > 0.0:
            via = approach_via(y_start, target_world, cfg.goal.radius_m, -axis, cfg.segments.approach_clearance_m,
                               cfg.segments.approach_margin_m)
            if via is not None:
                aims.insert(0, via)   # around the ball if the arm reaches there, else straight (the paper's)
        for aim in aims:
            y_goal = goal_position(y_start, aim, cfg.eq1)
            eq2 = solve_eq2(self.solver, y_goal, axis, q_start, self.limits.lower, self.limits.upper, cfg.eq2)
            if eq2.position_error_m <= cfg.segments.max_goal_error_m:
                break
        if eq2.position_error_m > cfg.segments.max_goal_error_m:
            # eq. 2 is local: where the joint limits trap it on the way from q_start, it starts
            # again from the closed-form IK's solution nearest q_start, if there is one
            seed = self.solver.solve(goal_pose(y_goal, axis), q_start)
            if seed is not None:
                eq2 = solve_eq2(self.solver, y_goal, axis, seed, self.limits.lower, self.limits.upper, cfg.eq2)
        if eq2.position_error_m > cfg.segments.max_goal_error_m:
            return outcome("unreachable", None,
                           f"y* = {np.round(y_goal, 3).tolist()} m is out of reach: eq. 2 ends "
                           f"{eq2.position_error_m * 1e3:.0f} mm from it "
                           f"(axis {math.degrees(eq2.axis_error_rad):.0f} deg off)")
        trajectory = time_line(q_start, eq2.q, self.limits, self.tips, cfg.timing)
        if trajectory is None:
            return outcome("hold", None, "q* equals the start")
        tips = self.tips(trajectory.positions[:: max(1, len(trajectory.positions) // 8)])
        if np.any(tips < self.limits.bounds_lower) or np.any(tips > self.limits.bounds_upper):
            return outcome("unreachable", None, "the joint-space line leaves the workcell bounds")
        segment = Segment(q_start, eq2.q, y_goal, axis, point, target_stamp_s, trajectory, eq2, 0.0)
        return outcome("planned", segment, "")


@dataclass
class SchedulerStatus:
    """What the scheduler did last and its counters, for diagnostics."""

    state: str = "waiting for a target"
    detail: str = ""
    segments_sent: int = 0
    segments_lost: int = 0
    segments_refused: int = 0
    refused_in_a_row: int = 0
    unreachable: int = 0
    stops: int = 0
    plan_ms: list = field(default_factory=list)


class SegmentScheduler:
    """Fig. 4: plan segment k+1 from q*_k while k executes; send k+1 when k is done.

    Call :meth:`tick` periodically with the time (s), the measured joint positions (rad) and the
    latest target estimate, or None to hold the arm: no new segment, and a segment executing is
    replaced by a stop (:func:`hybrid_vs.planning.timing.stop_trajectory`). It returns what to send now,
    if anything."""

    def __init__(self, planner: SegmentPlanner) -> None:
        self.planner = planner
        self.params = planner.config.segments
        self.executing: Optional[Segment] = None
        self.started_s = 0.0
        self.next: Optional[PlanOutcome] = None
        self.rest_reference: Optional[np.ndarray] = None   # where the last segment or stop ended (rad)
        self.send_after_s = -math.inf                      # no segment before this (s): after a refusal
        self.status = SchedulerStatus()

    def reset(self) -> None:
        """Forget the segment executing and the one planned: someone else moved the arm, so the
        next tick plans from the measured state, at once."""
        self.executing = None
        self.next = None
        self.rest_reference = None
        self.send_after_s = -math.inf
        self.status.refused_in_a_row = 0

    def _start_state(self, q_measured: np.ndarray) -> np.ndarray:
        """Where a segment sent now starts, with nothing executing: the controller's reference
        where the last segment or stop ended, if the measured joints are near it; else them."""
        ref = self.rest_reference
        if ref is not None and float(np.max(np.abs(ref - q_measured))) <= self.params.reference_tol_rad:
            return ref
        return q_measured

    def refused(self, index: int, why: str, now_s: float) -> None:
        """The controller refused (or aborted) segment ``index`` at ``now_s`` (s), as its
        action's result says at once: forget it and what was planned from its end; after the
        back-off (:class:`SegmentParams`) the next tick plans from the measured state."""
        if self.executing is not None and self.executing.index == index:
            self.executing = None
            self.next = None
            self.rest_reference = None
        status = self.status
        status.segments_refused += 1
        status.refused_in_a_row += 1
        backoff = min(self.params.refusal_backoff_s * 2.0 ** (status.refused_in_a_row - 1), self.params.overrun_s)
        self.send_after_s = max(self.send_after_s, now_s + backoff)
        status.detail = (f"segment {index} refused: {why}; re-planning from the measured state in "
                         f"{backoff:.2f} s ({status.refused_in_a_row} refused in a row)")

    def _plan(self, q_start: np.ndarray, target_world: np.ndarray, stamp_s: float) -> PlanOutcome:
        outcome = self.planner.plan(q_start, target_world, stamp_s)
        self.status.unreachable += int(outcome.status == "unreachable")
        self.status.plan_ms.append(outcome.plan_ms)
        del self.status.plan_ms[:-200]
        return outcome

    def _execution_done(self, now_s: float, q_measured: np.ndarray) -> bool:
        seg = self.executing
        if seg is None:
            return True
        if now_s < self.started_s + seg.duration_s:
            return False
        # A stop starts from the controller's own state and ends at its q_goal, which the
        # measured joints reach later (they lag the reference).
        if seg.kind == "stop" or float(np.max(np.abs(q_measured - seg.q_goal))) <= self.params.arrive_tol_rad:
            self.executing = None
            self.rest_reference = seg.q_goal.copy()
            self.status.refused_in_a_row = 0
            return True
        if now_s > self.started_s + seg.duration_s + self.params.overrun_s:
            self.status.segments_lost += 1
            self.status.detail = (f"segment {seg.index} did not reach q* within {self.params.overrun_s:.1f} s "
                                  "of its end (refused by the driver?); re-planning from the measured state")
            self.executing = None
            self.next = None
            self.rest_reference = None
            return True
        return False

    def _stop(self, now_s: float, q_measured: np.ndarray) -> Optional[Segment]:
        """Replace the segment executing with a deceleration to rest along its path."""
        seg = self.executing
        if seg is None or seg.kind == "stop":
            return None
        _, qd_expected = seg.trajectory.sample(now_s - self.started_s)
        stop = stop_trajectory(q_measured, qd_expected, self.planner.limits, self.planner.config.timing,
                               from_current_state=True)
        if stop is None:
            return None
        q_end = stop.positions[-1]
        tip_end = self.planner.tip(q_end)
        segment = Segment(q_measured.copy(), q_end, tip_end, seg.axis_goal, tip_end, seg.target_stamp_s, stop,
                          None, 0.0, index=seg.index, kind="stop")
        self.executing, self.started_s = segment, now_s
        self.status.stops += 1
        return segment

    def tick(self, now_s: float, q_measured: np.ndarray,
             target: Optional[tuple[float, np.ndarray]]) -> Optional[Segment]:
        """``target``: (stamp s, position m world) of the newest estimate, or None to hold."""
        q_measured = np.asarray(q_measured, dtype=float)
        done = self._execution_done(now_s, q_measured)
        if target is None:
            self.next = None
            self.status.state = "holding: no target"
            return None if done else self._stop(now_s, q_measured)
        stamp_s, target_world = target
        q_from = self._start_state(q_measured) if self.executing is None else self.executing.q_goal
        nxt = self.next
        if nxt is None or nxt.target_stamp_s < stamp_s or \
                float(np.max(np.abs(nxt.q_start - q_from))) > REPLAN_START_TOL_RAD:
            nxt = self.next = self._plan(q_from, target_world, stamp_s)
        if not done:
            assert self.executing is not None   # done is True when nothing executes
            self.status.state = f"executing segment {self.executing.index}"
            return None
        if now_s < self.send_after_s:
            self.status.state = "waiting after a refused segment"
            return None
        if nxt.status != "planned":
            self.status.state = nxt.status
            self.status.detail = nxt.detail
            return None
        q_start = self._start_state(q_measured)
        if float(np.max(np.abs(nxt.q_start - q_start))) > self.params.arrive_tol_rad:
            nxt = self._plan(q_start, target_world, stamp_s)
            if nxt.status != "planned":
                self.next = nxt
                return None
        segment = nxt.segment
        assert segment is not None   # a planned outcome has its segment
        segment.index = self.status.segments_sent
        self.status.segments_sent += 1
        self.executing, self.started_s = segment, now_s
        self.status.state = f"executing segment {segment.index}"
        # Planning of the next segment starts at once, from this one's expected end state.
        self.next = self._plan(segment.q_goal, target_world, stamp_s)
        return segment


def servo_tick(scheduler: SegmentScheduler, inputs: TickInputs) -> Optional[Segment]:
    """One tick of ``scheduler`` on ``inputs`` (:meth:`ServoInputs.tick`), on the controller's
    clock; what to send, if anything. Paused (speed scaling 0): nothing is sent and the segment
    executing waits with the arm. Stopped (no robot program, a protective stop): the driver has
    dropped the trajectory, so the scheduler forgets it and plans afresh once it clears."""
    if inputs.q is None:
        return None
    if inputs.driver == "paused":
        scheduler.status.state = f"holding: {inputs.hold}"
        return None
    if inputs.driver == "stopped":
        scheduler.reset()
        scheduler.status.state = f"holding: {inputs.hold}"
        return None
    return scheduler.tick(inputs.controller_s, inputs.q, inputs.target)
