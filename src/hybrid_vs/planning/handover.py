"""Which controller servos: the segmented replanner for the far approach, the velocity servo
(:mod:`hybrid_vs.planning.velocity`) for the final one.

``controller`` (config/velocity_servo.yaml, the ``controller`` launch arg, ``--controller``):

- ``segmented``: the paper's method throughout; nothing here ever switches.
- ``hybrid``: the velocity servo takes over once the Master is in EinH with a target, the
  goal is within ``enter_m`` of the tip and the arm is clear of singularities (the tip
  Jacobian's condition number under ``max_condition``, where the velocity servo runs at full
  speed); it hands back when the Master leaves EinH or loses the
  target, when the goal is farther than ``leave_m``, or when the velocity servo has halted (not
  at its goal) for ``fallback_after_s``. Handing back first brings the arm to rest on the
  velocity controller (``stopping``), since a trajectory must start from rest; then the
  trajectory controller starts and the replanner plans from the measured state.

Each change is one controller switch, through the driver's controller manager
(:func:`hybrid_vs.arm.controllers.plan_switch`'s rule: the two never run at once).

ROS-free. Units: m, s.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional, Union

from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER
from hybrid_vs.config import ConfigError, as_choice, checked_fields, float_in, load_config
from hybrid_vs.master import EINH
from hybrid_vs.perception.prediction import PredictorParams
from hybrid_vs.planning.velocity import VelocityServoParams

CONTROLLERS = ("segmented", "hybrid")
"""The ``controller`` choices: the paper's segmented servo throughout, or with the velocity
servo for the final approach."""

SEGMENTED, VELOCITY, STOPPING = "segmented", "velocity", "stopping"
"""Which servo drives the arm: the replanner, the velocity servo, or the velocity servo bringing
the arm to rest before handing back."""

ARM_CONTROLLER = {SEGMENTED: TRAJECTORY_CONTROLLER, VELOCITY: VELOCITY_CONTROLLER, STOPPING: VELOCITY_CONTROLLER}
"""The driver's controller each phase runs on."""


@dataclass(frozen=True)
class HandoverParams:
    """config/velocity_servo.yaml ``handover`` (see the module docstring)."""

    enter_m: float = 0.30
    leave_m: float = 0.40
    fallback_after_s: float = 0.5
    rest_speed_rad_s: float = 0.01       # the arm is at rest below this joint speed
    max_condition: float = 60.0          # enter only where the tip Jacobian is better conditioned

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], where: str = "velocity_servo.handover") -> "HandoverParams":
        """From a mapping; ConfigError naming a bad value."""
        params = cls(**checked_fields(spec, {
            "enter_m": float_in(0.0, 5.0), "leave_m": float_in(0.0, 5.0),
            "fallback_after_s": float_in(0.0, 60.0), "rest_speed_rad_s": float_in(1e-5, 1.0),
            "max_condition": float_in(1.0, 1e6)}, where))
        if params.leave_m < params.enter_m:
            raise ConfigError(f"{where}.leave_m: {params.leave_m} must be >= enter_m {params.enter_m}")
        return params


@dataclass(frozen=True)
class ContinuousConfig:
    """All of config/velocity_servo.yaml."""

    controller: str
    servo: VelocityServoParams
    prediction: PredictorParams
    handover: HandoverParams

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], controller: Optional[str] = None,
                  where: str = "velocity_servo") -> "ContinuousConfig":
        """From config/velocity_servo.yaml's mapping; ``controller`` overrides its ``controller``."""
        unknown = set(spec) - {"controller", "servo", "prediction", "handover"}
        if unknown:
            raise ConfigError(f"{where}: unknown key(s) {sorted(unknown)}")
        chosen = as_choice(spec.get("controller", "segmented") if controller is None else controller,
                           f"{where}.controller", CONTROLLERS)
        return cls(chosen, VelocityServoParams.from_dict(spec.get("servo", {}), f"{where}.servo"),
                   PredictorParams.from_dict(spec.get("prediction", {}), f"{where}.prediction"),
                   HandoverParams.from_dict(spec.get("handover", {}), f"{where}.handover"))


def load_continuous_config(controller: Optional[str] = None) -> ContinuousConfig:
    """config/velocity_servo.yaml, with ``controller`` (if given) in place of its own."""
    return ContinuousConfig.from_dict(load_config("velocity_servo"), controller)


class Handover:
    """The phase state machine (see the module docstring). Call :meth:`decide` each cycle."""

    def __init__(self, controller: str, params: HandoverParams) -> None:
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: {controller!r} is not one of {', '.join(CONTROLLERS)}")
        self.controller = controller
        self.params = params
        self.phase = SEGMENTED
        self.switches = 0
        self.reason = "the segmented replanner servos"
        self._halted_since = math.inf

    def decide(self, now_s: float, mode: str, has_target: bool, goal_distance_m: float,
               velocity_halt: str, joint_speed_rad_s: float,
               condition: Union[float, Callable[[], float]] = 1.0) -> str:
        """The phase at ``now_s`` (s) from the Master's ``mode`` and whether it has a (not lost)
        target, the goal's distance from the tip (m; NaN: unknown), the velocity servo's halt
        reason ('' servoing or at its goal), the arm's largest joint speed (rad/s) and the tip
        Jacobian's condition number at the arm's joints, or a function that computes it: called
        only where the other conditions for entering the velocity servo hold."""
        p = self.params
        if self.controller == "segmented":
            return self.phase
        if self.phase == SEGMENTED:
            if mode == EINH and has_target and goal_distance_m < p.enter_m \
                    and (condition() if callable(condition) else condition) < p.max_condition:
                self._enter(VELOCITY, f"EinH, goal {goal_distance_m * 1e3:.0f} mm away: the velocity servo")
                self._halted_since = math.inf
        elif self.phase == VELOCITY:
            if velocity_halt:
                self._halted_since = min(self._halted_since, now_s)
            else:
                self._halted_since = math.inf
            why = ""
            if mode != EINH:
                why = "the Master left EinH"
            elif not has_target:
                why = "no target"
            elif goal_distance_m > p.leave_m:
                why = f"goal {goal_distance_m * 1e3:.0f} mm away"
            elif now_s - self._halted_since >= p.fallback_after_s:
                why = f"the velocity servo halted: {velocity_halt}"
            if why:
                self._enter(STOPPING, f"{why}: stopping, then the segmented replanner")
        elif self.phase == STOPPING and joint_speed_rad_s < p.rest_speed_rad_s:
            self._enter(SEGMENTED, "at rest: the segmented replanner servos")
        return self.phase

    def reset(self, reason: str) -> None:
        """Back to the segmented replanner at once (the caller has switched the controllers:
        the arm is someone else's for a while)."""
        self._enter(SEGMENTED, reason)

    def _enter(self, phase: str, reason: str) -> None:
        if ARM_CONTROLLER[phase] != ARM_CONTROLLER[self.phase]:
            self.switches += 1
        self.phase, self.reason = phase, reason
