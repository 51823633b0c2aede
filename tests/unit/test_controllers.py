"""The controller manager's switching rule (hybrid_vs.arm.controllers), as ur_robot_driver's."""
import pytest

from hybrid_vs.arm.controllers import (
    BEST_EFFORT,
    STRICT,
    SwitchRefused,
    plan_switch,
)
from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER as TRAJ
from hybrid_vs.arm.controllers import VELOCITY_CONTROLLER as VEL


def test_one_call_stops_one_and_starts_the_other():
    plan = plan_switch(TRAJ, [VEL], [TRAJ])
    assert (plan.running, plan.started, plan.stopped) == (VEL, VEL, TRAJ)
    back = plan_switch(VEL, [TRAJ], [VEL])
    assert (back.running, back.started, back.stopped) == (TRAJ, TRAJ, VEL)


@pytest.mark.parametrize("strictness", [STRICT, BEST_EFFORT])
def test_both_running_at_once_is_a_resource_conflict(strictness):
    with pytest.raises(SwitchRefused, match="both claim"):
        plan_switch(TRAJ, [VEL], [], strictness)
    with pytest.raises(SwitchRefused, match="both claim"):
        plan_switch("", [VEL, TRAJ], [], strictness)


def test_strict_refuses_what_best_effort_skips():
    for start, stop, why in (([VEL, "gripper_controller"], [TRAJ], "no controller named gripper_controller"),
                             ([VEL], [TRAJ, VEL], "cannot stop joint_group_vel_controller"),
                             ([TRAJ], [], "already running")):
        with pytest.raises(SwitchRefused, match=why):
            plan_switch(TRAJ, start, stop, STRICT)
        plan_switch(TRAJ, start, stop, BEST_EFFORT)   # the rest is switched
    assert plan_switch(TRAJ, [VEL, "gripper_controller"], [TRAJ], BEST_EFFORT).running == VEL
    assert plan_switch(TRAJ, [TRAJ], [], BEST_EFFORT).started == ""


def test_nothing_starts_while_the_robot_cannot_run_it_but_it_can_stop():
    with pytest.raises(SwitchRefused, match="cannot start joint_group_vel_controller: protective stop"):
        plan_switch(TRAJ, [VEL], [TRAJ], blocked="protective stop")
    assert plan_switch(TRAJ, [], [TRAJ], blocked="protective stop").running == ""


def test_a_stop_and_start_of_the_same_controller_restarts_it():
    plan = plan_switch(TRAJ, [TRAJ], [TRAJ])
    assert (plan.running, plan.started, plan.stopped) == (TRAJ, TRAJ, TRAJ)


def test_a_bad_strictness_is_refused():
    with pytest.raises(SwitchRefused, match="strictness 0"):
        plan_switch(TRAJ, [VEL], [TRAJ], 0)
