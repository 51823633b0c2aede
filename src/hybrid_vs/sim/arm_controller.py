"""The simulated arm's controllers, as the UR driver offers them.

- ``scaled_pos_joint_traj_controller``: executes a joint trajectory; a new one replaces the one
  executing (spliced at the current state, as ros_control's JointTrajectoryController does).
- ``joint_group_vel_controller``: joint velocities. As the driver's forward_command_controller,
  the last command persists (``velocity_timeout_s`` 0, the default) unless a timeout is set;
  the controller starts at zero velocity.

At most one of them runs (``hybrid_vs.arm.controllers``): the trajectory controller at first, as
ur_robot_driver's bring-up starts it; ``switch_controllers`` switches as the controller manager's
switch_controller does. A command to a controller that is not running is refused.

Both follow the driver's speed scaling (the pendant's slider, ``speed_scaling`` in [0, 1]): the
trajectory's time runs at that rate (the scaled trajectory controller), a velocity command is
scaled by it, and at 0 (paused) the arm rests where it is until the slider comes back. The factor
ramps to a new setting over ``SCALING_RAMP_S`` (the path decelerates instead of its reference
stopping dead, which the position servo would overshoot); ``speed_scaling`` is the factor in
effect, what the driver publishes.

A protective stop, or the robot program not running, halts the controllers (``set_halted``): the
trajectory executing is dropped, the arm decelerates to rest, and every command is refused until
it clears, as ur_robot_driver's controller_stopper and the robot do.

Every command passes ``hybrid_vs.arm.trajectory``'s checks first. Joint acceleration is also
enforced while executing: the executed motion is rate-limited to the velocity and acceleration
limits, which only smooths corners of a linearly interpolated trajectory.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from hybrid_vs.arm.controllers import (
    STRICT,
    TRAJECTORY_CONTROLLER,
    VELOCITY_CONTROLLER,
    SwitchPlan,
    plan_switch,
)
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

SCALING_RAMP_S = 0.25   # s from 0 to full speed scaling (chosen: no figure found for the UR's ramp)


@dataclass
class ArmController:
    """Executes trajectories and velocity commands on a joint state (q, qd), within the limits.

    ``tip_of`` maps joint positions to the tip position in world (m), for the bounds checks;
    ``tips_of``, when given, maps many at once (the trajectory check's samples).
    """

    limits: ArmLimits
    tip_of: TipFunction
    q: np.ndarray
    velocity_timeout_s: float = 0.0   # s; 0: a velocity command persists until the next
    tolerances: ValidationTolerances = field(default_factory=ValidationTolerances)
    tips_of: Optional[TipsFunction] = None
    qd: np.ndarray = field(init=False)
    refusals: dict = field(init=False, default_factory=dict)
    trajectory: Optional[Trajectory] = field(init=False, default=None)
    _velocity: Optional[np.ndarray] = field(init=False, default=None)
    _velocity_stamp: float = field(init=False, default=-np.inf)
    speed_scaling: float = field(init=False, default=1.0)
    _scaling_set: float = field(init=False, default=1.0)
    halted: str = field(init=False, default="")       # why the controllers are stopped ('' running)
    running: str = field(init=False, default=TRAJECTORY_CONTROLLER)   # the arm controller running
    trajectory_id: int = field(init=False, default=0)  # counts the trajectories accepted
    _ended_id: int = field(init=False, default=-1)     # the last one that reached its end
    _lost_s: float = field(init=False, default=0.0)   # trajectory time not run (s): the scaling's

    def __post_init__(self) -> None:
        self.q = np.asarray(self.q, dtype=float).copy()
        self.qd = np.zeros_like(self.q)

    def refuse(self, kind: str, reason: str) -> CommandRefused:
        """Count a refusal of ``kind`` and return the exception to raise."""
        self.refusals[kind] = self.refusals.get(kind, 0) + 1
        return CommandRefused(reason)

    @property
    def busy(self) -> bool:
        """True while a trajectory or a velocity command is moving the arm (a persisting zero
        velocity command holds it still)."""
        moving_command = self._velocity is not None and bool(np.any(self._velocity != 0.0))
        return self.trajectory is not None or moving_command or bool(np.any(self.qd != 0.0))

    def command_trajectory(self, traj: Trajectory, now: float) -> None:
        """Replace what is executing with ``traj`` (starting at ``now``, s); CommandRefused if unsafe."""
        if self.halted:
            raise self.refuse("trajectory", f"the controller is stopped: {self.halted}")
        if self.running != TRAJECTORY_CONTROLLER:
            raise self.refuse("trajectory", f"{TRAJECTORY_CONTROLLER} is not running ({self.running or 'none'} is)")
        try:
            spliced = splice(traj, self.q, self.qd, self.tolerances)
            check_trajectory(spliced, self.limits, self.tip_of, self.tolerances, self.tips_of)
        except CommandRefused as err:
            raise self.refuse("trajectory", str(err)) from None
        spliced.start_time = now
        self.trajectory = spliced
        self.trajectory_id += 1
        self._lost_s = 0.0
        self._velocity = None

    def command_velocity(self, velocities: Sequence[float], now: float) -> None:
        """Move at joint ``velocities`` (rad/s) until a newer command (or the timeout, if set)."""
        if self.halted:
            raise self.refuse("velocity", f"the controller is stopped: {self.halted}")
        if self.running != VELOCITY_CONTROLLER:
            raise self.refuse("velocity", f"{VELOCITY_CONTROLLER} is not running ({self.running or 'none'} is)")
        try:
            v = check_velocity_command(velocities, self.limits, self.tolerances)
        except CommandRefused as err:
            raise self.refuse("velocity", str(err)) from None
        self._velocity = v
        self._velocity_stamp = now
        self.trajectory = None

    def trajectory_state(self, trajectory_id: int) -> str:
        """Where trajectory ``trajectory_id`` (as :attr:`trajectory_id` was after accepting it)
        stands: 'executing', 'done' (reached its end), 'replaced' (by a newer command or a
        stop) or 'aborted' (the controllers were halted)."""
        if trajectory_id != self.trajectory_id:
            return "replaced"
        if self.trajectory is not None:
            return "executing"
        if self.halted:
            return "aborted"
        return "done" if self._velocity is None and self._ended_id == trajectory_id else "replaced"

    def switch_controllers(self, start: Sequence[str], stop: Sequence[str], strictness: int = STRICT) -> SwitchPlan:
        """Stop ``stop`` and start ``start`` in one step, by the controller manager's rule
        (``hybrid_vs.arm.controllers``); SwitchRefused (nothing changes) if it breaks it. Stopping
        a controller drops what it executes (the arm decelerates to rest); the velocity controller
        starts at zero."""
        plan = plan_switch(self.running, start, stop, strictness, blocked=self.halted)
        if plan.stopped or plan.started:
            self.stop()
        self.running = plan.running
        return plan

    def set_speed_scaling(self, factor: float) -> None:
        """The pendant's speed slider times the controller's scaling, in [0, 1]."""
        factor = float(factor)
        if not 0.0 <= factor <= 1.0:
            raise ValueError(f"speed scaling {factor} is not in [0, 1]")
        self._scaling_set = factor

    def set_halted(self, why: str) -> None:
        """Stop the controllers for ``why`` (a protective stop, no robot program), or run them
        again when ``why`` is ''."""
        self.halted = str(why)
        if self.halted:
            self.stop()

    def stop(self) -> None:
        """Drop the trajectory and velocity command; the arm decelerates to rest."""
        self.trajectory = None
        self._velocity = None

    def step(self, now: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Advance to ``now`` (s) by ``dt`` (s); returns the new (q, qd)."""
        if self.speed_scaling != self._scaling_set:
            step = dt / SCALING_RAMP_S
            self.speed_scaling = min(self._scaling_set, self.speed_scaling + step) \
                if self._scaling_set > self.speed_scaling else max(self._scaling_set, self.speed_scaling - step)
        if self.trajectory is not None:
            if self.speed_scaling != 1.0:
                self._lost_s += dt * (1.0 - self.speed_scaling)
            t_rel = now - self.trajectory.start_time - self._lost_s
            q_ref, _ = self.trajectory.sample(t_rel)
            qd_des = (q_ref - self.q) / dt
            if t_rel >= self.trajectory.duration and np.max(np.abs(q_ref - self.q)) < 1e-9:
                self.trajectory = None
                self._ended_id = self.trajectory_id
        elif self._velocity is not None and (self.velocity_timeout_s <= 0.0
                                             or now - self._velocity_stamp <= self.velocity_timeout_s):
            qd_des = self._velocity * self.speed_scaling
        else:
            self._velocity = None
            qd_des = np.zeros_like(self.q)
        qd_new = self._rate_limit(qd_des, dt)
        q_new = self.q + qd_new * dt
        if self._velocity is not None or self.trajectory is None:
            # Velocity mode (or braking): never cross a position limit or the bounds.
            if np.any(q_new < self.limits.lower) or np.any(q_new > self.limits.upper) \
                    or not self.limits.within_bounds(self.tip_of(q_new), margin=-self.tolerances.bounds_m):
                if self._velocity is not None:
                    self.refusals["velocity"] = self.refusals.get("velocity", 0) + 1
                self._velocity = None
                qd_new = np.zeros_like(self.q)
                q_new = self.q
        self.q, self.qd = q_new, qd_new
        return self.q.copy(), self.qd.copy()

    def _rate_limit(self, qd_des: np.ndarray, dt: float) -> np.ndarray:
        dv_max = self.limits.acceleration * dt
        qd = np.clip(qd_des, self.qd - dv_max, self.qd + dv_max)
        return np.clip(qd, -self.limits.velocity, self.limits.velocity)
