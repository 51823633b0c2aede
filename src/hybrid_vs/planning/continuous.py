"""The hybrid controller's decisions at each joint state, written once for the in-process loop
(:class:`hybrid_vs.experiments.servo.ServoLoop`) and the replanner node.

It holds the handover (:mod:`hybrid_vs.planning.handover`), the velocity servo
(:mod:`hybrid_vs.planning.velocity`) and one target predictor per source
(:mod:`hybrid_vs.perception.prediction`). Feed it each Master selection
(:meth:`ContinuousServo.selection`) and call :meth:`ContinuousServo.cycle` at each joint state;
the caller switches the driver's controllers as the step says (before sending its command),
sends the command on the velocity controller, and lets the segmented replanner plan only while
the phase is ``segmented`` (from the measured state when the step says ``replan``). A switch the
driver refuses is reported back (:meth:`ContinuousServo.switch_failed`).

ROS-free. Units: m, rad, s.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from hybrid_vs.arm.trajectory import ArmLimits
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.master import EINH
from hybrid_vs.perception.prediction import TargetFilter
from hybrid_vs.planning.handover import ARM_CONTROLLER, SEGMENTED, VELOCITY, ContinuousConfig, Handover
from hybrid_vs.planning.hold import ServoInputs
from hybrid_vs.planning.replanner import ScenarioGoal
from hybrid_vs.planning.velocity import VelocityCommand, VelocityServo

SOURCES = ("etoh", "einh")


@dataclass(frozen=True)
class ControllerSwitch:
    """Start ``start`` and stop ``stop`` (the driver's controller names) in one call."""

    start: str
    stop: str


@dataclass
class ContinuousStep:
    """One joint-state cycle: the phase, the switch to make first (None: none), the velocity
    command to send (None: nothing, the trajectory controller has the arm) and whether the
    segmented replanner takes the arm back (plan from the measured state)."""

    phase: str
    switch: Optional[ControllerSwitch] = None
    command: Optional[VelocityCommand] = None
    replan: bool = False


class ContinuousServo:
    """See the module docstring."""

    def __init__(self, solver: IKSolver, limits: ArmLimits, goal: ScenarioGoal,
                 axis_for: Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray],
                 config: ContinuousConfig, dt_s: float, approach_m: tuple = (0.0, 0.0)) -> None:
        """``axis_for`` (tip, target, current axis -> a*, unit, world) is the replanner's eq. 1
        axis; ``dt_s`` the joint-state period (s); ``approach_m`` the segments'
        (approach_clearance_m, approach_margin_m), for the way round a ball."""
        self.solver = solver
        self.goal = goal
        self.axis_for = axis_for
        self.controller = config.controller
        self.handover = Handover(config.controller, config.handover)
        self.velocity_servo = VelocityServo(solver, limits, goal, axis_for, config.servo, dt_s,
                                            float(approach_m[0]), float(approach_m[1]))
        self.predictors = {source: TargetFilter(config.prediction) for source in SOURCES}
        self.command: Optional[VelocityCommand] = None   # the last one returned
        self.mode = ""
        self._selection: Optional[tuple[str, float]] = None   # (source, stamp s) of the Master's target

    @property
    def phase(self) -> str:
        return self.handover.phase

    @property
    def active(self) -> bool:
        """Whether anything here ever runs (controller hybrid)."""
        return self.controller != "segmented"

    def selection(self, mode: str, target_stamp_s: float, target_world: Optional[np.ndarray], lost: bool) -> None:
        """The Master's selection: its mode, its target (stamp s; m, world; None: none) and
        whether it reports the target lost. A new estimate feeds its source's predictor."""
        self.mode = mode
        if target_world is None or lost:
            self._selection = None
            return
        source = "einh" if mode == EINH else "etoh"
        if self._selection != (source, float(target_stamp_s)):
            self.predictors[source].update(float(target_stamp_s), np.asarray(target_world, dtype=float))
        self._selection = (source, float(target_stamp_s))

    def goal_distance(self, now_s: float, q: Optional[np.ndarray]) -> float:
        """The tip's distance (m) from the goal point of the predicted target; NaN without one."""
        if self._selection is None or q is None:
            return float("nan")
        target = self.predictors[self._selection[0]].predict(now_s)
        if target is None:
            return float("nan")
        pose = self.solver.fk_batch(q)[0]
        axis = self.axis_for(pose[:3, 3], target, pose[:3, 2])
        return float(np.linalg.norm(self.goal.touch_point(target, axis) - pose[:3, 3]))

    def arm_condition(self, q: Optional[np.ndarray]) -> float:
        """The tip Jacobian's condition number at the joints ``q`` (rad), which the handover
        weighs; 1 without joints."""
        return 1.0 if q is None else float(np.linalg.cond(self.solver.pose_and_jacobian(q)[1]))

    def _transition(self, old: str, new: str, qd_measured: np.ndarray) -> ContinuousStep:
        switch = None
        if ARM_CONTROLLER[old] != ARM_CONTROLLER[new]:
            switch = ControllerSwitch(ARM_CONTROLLER[new], ARM_CONTROLLER[old])
        if new == VELOCITY and old == SEGMENTED:
            self.velocity_servo.start(qd_measured)
        self.command = None
        return ContinuousStep(new, switch, replan=new == SEGMENTED)

    def cycle(self, now_s: float, inputs: ServoInputs, qd_measured: np.ndarray) -> ContinuousStep:
        """The handover's decision at ``now_s`` (s) and, while the velocity servo has the arm,
        its command, from the servo's inputs (joint state, selection, holds) and the measured
        joint velocities (rad/s)."""
        phase = self.handover.phase
        if not self.active:
            return ContinuousStep(phase)
        q = inputs.q
        last = self.command
        held = bool(inputs.hold_reason(now_s))
        distance = last.distance_m if phase == VELOCITY and last is not None else self.goal_distance(now_s, q)
        def condition() -> float:   # at 125 Hz only where the handover asks
            return self.arm_condition(q)
        qd_measured = np.asarray(qd_measured, dtype=float)
        new = self.handover.decide(now_s, self.mode, self._selection is not None and not held, distance,
                                   last.halt if last is not None else "", float(np.max(np.abs(qd_measured))),
                                   condition)
        step = self._transition(phase, new, qd_measured) if new != phase else ContinuousStep(new)
        if new == SEGMENTED:
            return step
        target, velocity, seen = None, None, None
        if new == VELOCITY and self._selection is not None and not held:
            source, stamp = self._selection
            predicted = self.predictors[source].predict(now_s)
            target = None if predicted is None else (stamp, predicted)
            velocity = self.predictors[source].moving_velocity(now_s)
            seen = self.predictors[source].last_estimate
        self.command = step.command = self.velocity_servo.update(now_s, q, inputs.q_stamp_s, target, velocity,
                                                                 seen)
        return step

    def hand_back(self, why: str) -> Optional[ControllerSwitch]:
        """Back to the segmented replanner at once (the arm is someone else's for a while, or a
        switch failed): the switch to make, None if the trajectory controller has the arm."""
        phase = self.handover.phase
        if phase == SEGMENTED:
            return None
        self.handover.reset(why)
        self.command = None
        return ControllerSwitch(ARM_CONTROLLER[SEGMENTED], ARM_CONTROLLER[phase])

    def switch_failed(self, why: str) -> None:
        """The driver refused the last step's switch: the trajectory controller keeps the arm."""
        self.handover.reset(f"controller switch refused: {why}")
        self.command = None
