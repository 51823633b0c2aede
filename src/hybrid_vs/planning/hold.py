"""When the servo holds: the replanner's inputs and the rules that stop it from planning on them.

The replanner node and the in-process servo loop both keep their latest inputs in a
:class:`ServoInputs` and ask it, at each tick, what to plan on: the arm holds (no new segment;
a segment executing is stopped) while there is no joint state or it is stale, while the Master
reports no target, and while its target is stale. The limits are config/replanner.yaml `hold`.

The driver's state holds it too (ur_robot_driver; each only where the driver gives it):

- ``/speed_scaling_factor`` 0 (the pendant paused): ``driver`` "paused"; the segment executing
  waits with the arm and goes on when the slider comes back. Between 0 and 1 the trajectory
  controller runs slower: :meth:`ServoInputs.controller_time` is its clock (the integral of
  the factor), on which the scheduler times its segments, so nothing overruns or is dropped.
- ``robot_program_running`` false or a safety mode of PROTECTIVE_STOP: ``driver`` "stopped";
  the driver has dropped the trajectory, so the scheduler forgets it and plans from the
  measured state once the stop clears.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from hybrid_vs.config import as_float, checked_fields
from hybrid_vs.types import Vector


@dataclass(frozen=True)
class HoldRules:
    """joint_state_timeout_s: an older joint state holds the arm (s). target_timeout_s: a target
    received longer ago holds it (s)."""

    joint_state_timeout_s: float = 0.5
    target_timeout_s: float = 1.0

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], where: str = "replanner.hold") -> "HoldRules":
        """From config/replanner.yaml's ``hold`` section; ConfigError naming a bad value."""
        return cls(**checked_fields(spec, {
            "joint_state_timeout_s": lambda v, n: as_float(v, n, 0.01, 10.0),
            "target_timeout_s": lambda v, n: as_float(v, n, 0.05, 30.0)}, where))


PROTECTIVE_STOP = 3     # ur_dashboard_msgs/SafetyMode.PROTECTIVE_STOP
PAUSED_BELOW = 1e-6     # a speed scaling factor this small is the pendant's pause


@dataclass(frozen=True)
class TickInputs:
    """What one tick plans on: the joint positions (rad; None before the first joint state), the
    target (stamp s, position m world) or None, why it holds ('' when it does not), the
    driver's state ('' running, 'paused' or 'stopped') and the controller's clock (s)."""

    q: Optional[np.ndarray]
    target: Optional[tuple[float, np.ndarray]]
    hold: str
    driver: str = ""
    controller_s: float = 0.0


class ServoInputs:
    """The replanner's latest inputs, with the times they came (s, the node's clock)."""

    def __init__(self, rules: HoldRules) -> None:
        self.rules = rules
        self.q: Optional[np.ndarray] = None
        self.q_stamp_s = -math.inf
        self.target: Optional[tuple[float, np.ndarray]] = None
        self.target_received_s = -math.inf
        self.target_lost = False
        self.scaling = 1.0              # the latest /speed_scaling_factor (1 until one comes)
        self._lost_s = 0.0              # time the controller's clock fell behind by (s), up to:
        self._scaling_stamp_s: Optional[float] = None
        self.program_running: Optional[bool] = None   # None: the driver does not say
        self.safety_mode: Optional[int] = None

    def speed_scaling(self, stamp_s: float, factor: float) -> None:
        """The driver's speed scaling factor (in [0, 1]) from ``stamp_s`` (s) on."""
        stamp_s = float(stamp_s)
        if self._scaling_stamp_s is None:
            self._scaling_stamp_s = stamp_s
        elif stamp_s > self._scaling_stamp_s:
            if self.scaling != 1.0:   # at full speed the clock is the node's, exactly
                self._lost_s += (stamp_s - self._scaling_stamp_s) * (1.0 - self.scaling)
            self._scaling_stamp_s = stamp_s
        self.scaling = min(1.0, max(0.0, float(factor)))

    def controller_time(self, now_s: float) -> float:
        """The trajectory controller's clock at ``now_s`` (s): it runs at the speed scaling
        factor; ``now_s`` itself where the driver gives no factor."""
        if self._scaling_stamp_s is None or self.scaling == 1.0:
            return float(now_s) - self._lost_s
        return float(now_s) - self._lost_s - max(0.0, now_s - self._scaling_stamp_s) * (1.0 - self.scaling)

    def driver_state(self, program_running: Optional[bool] = None, safety_mode: Optional[int] = None) -> None:
        """robot_program_running and the safety mode (ur_dashboard_msgs/SafetyMode), as they come."""
        if program_running is not None:
            self.program_running = bool(program_running)
        if safety_mode is not None:
            self.safety_mode = int(safety_mode)

    def driver_hold(self) -> tuple[str, str]:
        """('paused' or 'stopped' or '', why) from the driver's state."""
        if self.program_running is False:
            return "stopped", "the robot program is not running"
        if self.safety_mode == PROTECTIVE_STOP:
            return "stopped", "protective stop"
        if self.scaling <= PAUSED_BELOW:
            return "paused", "speed scaling 0: the robot is paused"
        return "", ""

    def joint_state(self, stamp_s: float, q: Vector) -> None:
        """The arm's joint positions (rad) measured at ``stamp_s``."""
        self.q, self.q_stamp_s = np.asarray(q, dtype=float), float(stamp_s)

    def new_target(self, received_s: float, stamp_s: float, position_world: Vector) -> None:
        """The Master's target (m, world), stamped ``stamp_s``, received at ``received_s``."""
        self.target = (float(stamp_s), np.asarray(position_world, dtype=float))
        self.target_received_s = float(received_s)

    def lost(self, lost: bool) -> None:
        """Whether the Master reports the target lost."""
        self.target_lost = bool(lost)

    def selection(self, received_s: float, has_target: bool, stamp_s: float, position_world: Vector,
                  lost: bool) -> None:
        """One Master decision (the MasterSelection message, or the in-process Decision): its
        target (m, world, stamped ``stamp_s``) when it has one, else none (the arm holds)."""
        self.lost(lost)
        if has_target:
            self.new_target(received_s, stamp_s, position_world)
        else:
            self.target = None

    def hold_reason(self, now_s: float) -> str:
        """Why the arm holds at ``now_s``, or '' when it may servo."""
        if self.q is None:
            return "no joint states yet"
        if now_s - self.q_stamp_s > self.rules.joint_state_timeout_s:
            return f"joint states {now_s - self.q_stamp_s:.2f} s old"
        driver, why = self.driver_hold()
        if driver:
            return why
        if self.target_lost:
            return "the Master reports no target"
        if self.target is None:
            return "the Master has no current target"
        if now_s - self.target_received_s > self.rules.target_timeout_s:
            return f"no /master/target for {now_s - self.target_received_s:.2f} s"
        return ""

    def tick(self, now_s: float) -> TickInputs:
        """What a scheduler tick at ``now_s`` plans on (the target None while it holds)."""
        hold = self.hold_reason(now_s)
        return TickInputs(self.q, None if hold else self.target, hold, self.driver_hold()[0],
                          self.controller_time(now_s))
