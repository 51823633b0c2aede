"""The safety layer, independent of the planner: every command to the arm, whoever sent it, is
checked against the joint position, velocity and acceleration limits, the workcell bounds for the
tip and the TCP speed limit, and **refused whole** if it breaks one (never time-scaled: a
refused command leaves the arm doing what it did). The simulator's controllers
(``hybrid_vs.sim.arm_controller.ArmController``) apply the same checks; the ``safety`` node runs
this gate in front of the real driver (sim:=false).

ROS-free. Joint positions in rad, velocities in rad/s, times in s.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hybrid_vs.arm.trajectory import (
    ArmLimits,
    CommandRefused,
    TipFunction,
    TipsFunction,
    Trajectory,
    ValidationTolerances,
    check_trajectory,
    check_velocity_command,
    splice,
)
from hybrid_vs.types import Vector


@dataclass
class SafetyGate:
    """Checks commands against ``limits`` from the arm's measured state. Counts refusals by kind
    (``trajectory``, ``velocity``) and keeps the latest reason."""

    limits: ArmLimits
    tip_of: TipFunction
    state_timeout_s: float = 0.1
    tolerances: ValidationTolerances = field(default_factory=ValidationTolerances)
    tips_of: Optional[TipsFunction] = None   # many tips at once, for the trajectory check's samples
    refusals: dict = field(default_factory=dict)
    passed: dict = field(default_factory=dict)
    last_refusal: str = ""
    _q: Optional[np.ndarray] = None
    _qd: Optional[np.ndarray] = None
    _stamp_s: float = -np.inf

    def joint_state(self, stamp_s: float, q: Vector, qd: Optional[Vector] = None) -> None:
        """The arm's measured state at ``stamp_s`` (s)."""
        q = np.asarray(q, dtype=float)
        qd = np.zeros_like(q) if qd is None or len(qd) != len(q) else np.asarray(qd, dtype=float)
        if q.shape != (len(self.limits.joint_names),) or not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            return
        self._q, self._qd, self._stamp_s = q, qd, float(stamp_s)

    def _state(self, now_s: float, kind: str) -> tuple[np.ndarray, np.ndarray]:
        if self._q is None or self._qd is None:
            raise self.refuse(kind, "no joint state yet")
        if now_s - self._stamp_s > self.state_timeout_s:
            raise self.refuse(kind, f"the joint state is {now_s - self._stamp_s:.2f} s old "
                                     f"(limit {self.state_timeout_s:.2f} s)")
        return self._q, self._qd

    def refuse(self, kind: str, reason: str) -> CommandRefused:
        """Count a refusal of ``kind`` with its reason; the exception to raise."""
        self.refusals[kind] = self.refusals.get(kind, 0) + 1
        self.last_refusal = f"{kind}: {reason}"
        return CommandRefused(reason)

    def trajectory(self, traj: Trajectory, now_s: float) -> Trajectory:
        """``traj`` spliced at the measured state, if it is safe; CommandRefused if not."""
        q, qd = self._state(now_s, "trajectory")
        try:
            spliced = splice(traj, q, qd, self.tolerances)
            check_trajectory(spliced, self.limits, self.tip_of, self.tolerances, self.tips_of)
        except CommandRefused as err:
            raise self.refuse("trajectory", str(err)) from None
        self.passed["trajectory"] = self.passed.get("trajectory", 0) + 1
        return spliced

    def velocity(self, velocities: Vector, now_s: float) -> np.ndarray:
        """The velocity command (rad/s) if it is safe; CommandRefused if not. Besides the joint
        velocity limits, the joint positions, the tip's bounds and its speed are checked over
        ``VELOCITY_HORIZON_S`` of motion at these velocities from the measured state."""
        q, _qd = self._state(now_s, "velocity")
        try:
            v = check_velocity_command(velocities, self.limits, self.tolerances)
            ahead = Trajectory(times=np.array([0.0, VELOCITY_HORIZON_S]),
                               positions=np.vstack([q, q + v * VELOCITY_HORIZON_S]))
            check_trajectory(ahead, self.limits, self.tip_of, self.tolerances, self.tips_of)
        except CommandRefused as err:
            raise self.refuse("velocity", str(err)) from None
        self.passed["velocity"] = self.passed.get("velocity", 0) + 1
        return v


VELOCITY_HORIZON_S = 0.1  # a velocity command is checked over this much motion (the driver's timeout)
