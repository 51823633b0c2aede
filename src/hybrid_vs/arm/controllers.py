"""Which of the UR driver's arm controllers runs, and the controller manager's rule for switching.

ur_robot_driver's bring-up starts ``scaled_pos_joint_traj_controller`` and loads
``joint_group_vel_controller`` stopped (../shared/DRIVERS.md). Both claim the six joints, so at
most one of them runs: a switch that would leave both running is refused whole as a resource
conflict, and one switch call stops one and starts the other. Starting a controller fails while
the robot cannot run it (no robot program, a protective stop). With STRICT, an unknown name, a
start of a running controller or a stop of a stopped one fails the switch; with BEST_EFFORT
those are skipped. ``hybrid_vs.sim.arm_controller`` follows this rule; the bridge serves it as
/controller_manager/switch_controller (controller_manager_msgs/SwitchController).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

TRAJECTORY_CONTROLLER = "scaled_pos_joint_traj_controller"
VELOCITY_CONTROLLER = "joint_group_vel_controller"
ARM_CONTROLLERS = (TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER)   # both claim the six arm joints
# The controllers' types and claimed interfaces, as the controller manager lists them
CONTROLLER_TYPES = {TRAJECTORY_CONTROLLER: "position_controllers/ScaledJointTrajectoryController",
                    VELOCITY_CONTROLLER: "velocity_controllers/JointGroupVelocityController"}
CONTROLLER_INTERFACES = {TRAJECTORY_CONTROLLER: "hardware_interface::ScaledPositionJointInterface",
                         VELOCITY_CONTROLLER: "hardware_interface::VelocityJointInterface"}
STRICT, BEST_EFFORT = 2, 1   # controller_manager_msgs/SwitchController's strictness


class SwitchRefused(ValueError):
    """The controller manager refuses the switch; the message says why."""


@dataclass(frozen=True)
class SwitchPlan:
    """What a switch does: the controller that runs after it ('' for none)."""

    running: str
    started: str
    stopped: str


def plan_switch(running: str, start: Iterable[str], stop: Iterable[str], strictness: int = STRICT,
                blocked: str = "") -> SwitchPlan:
    """The switch from ``running`` ('' for none) that starts ``start`` and stops ``stop``.

    ``blocked`` says why no controller can start now ('' if one can). SwitchRefused if the
    switch breaks the rule (module docstring); a refused switch changes nothing."""
    start, stop = list(start), list(stop)
    if strictness not in (STRICT, BEST_EFFORT):
        raise SwitchRefused(f"strictness {strictness} is neither STRICT ({STRICT}) nor BEST_EFFORT ({BEST_EFFORT})")
    strict = strictness == STRICT
    unknown = [n for n in start + stop if n not in ARM_CONTROLLERS]
    if unknown and strict:
        raise SwitchRefused(f"no controller named {', '.join(unknown)} (known: {', '.join(ARM_CONTROLLERS)})")
    start = [n for n in start if n in ARM_CONTROLLERS]
    stop = [n for n in stop if n in ARM_CONTROLLERS]
    not_running = [n for n in stop if n != running]
    if not_running and strict:
        raise SwitchRefused(f"cannot stop {', '.join(not_running)}: it is not running")
    already = [n for n in start if n == running and n not in stop]
    if already and strict:
        raise SwitchRefused(f"cannot start {', '.join(already)}: it is already running")
    after = {running} - {""} - set(stop) | set(start)
    if len(after) > 1:
        raise SwitchRefused(f"{' and '.join(sorted(after))} both claim the arm's joints: stop one in the "
                            "same switch that starts the other")
    new: str = next(iter(after), "")
    started = new if new and new != running or (new and new in stop) else ""
    if started and blocked:
        raise SwitchRefused(f"cannot start {started}: {blocked}")
    stopped = running if running and (running != new or running in stop) else ""
    return SwitchPlan(running=new, started=started, stopped=stopped)
