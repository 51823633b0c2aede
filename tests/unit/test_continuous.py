"""The hybrid controller's per-joint-state decisions (hybrid_vs.planning.continuous), as the
in-process loop and the replanner node both run them: against a kinematic arm."""
import numpy as np
import pytest

from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER
from hybrid_vs.arm.trajectory import ArmLimits
from hybrid_vs.config import load_config
from hybrid_vs.description import workcell_urdf
from hybrid_vs.kinematics import IKSolver
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.planning.continuous import ContinuousServo, ControllerSwitch
from hybrid_vs.planning.handover import SEGMENTED, STOPPING, VELOCITY, load_continuous_config
from hybrid_vs.planning.hold import ServoInputs
from hybrid_vs.planning.replanner import ReplannerConfig, SegmentPlanner
from hybrid_vs.urdf_chain import UrdfModel

HOME = np.array(load_config("scenarios")["defaults"]["home_q"])
DT = 0.008


@pytest.fixture(scope="module")
def parts():
    solver = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    limits = ArmLimits.from_config(0.25)
    cfg = ReplannerConfig.from_dict(load_config("replanner"), "ball")
    return solver, limits, cfg, SegmentPlanner(solver, limits, cfg)


def make(parts, controller):
    solver, limits, cfg, planner = parts
    servo = ContinuousServo(solver, limits, cfg.goal, planner.axis_for, load_continuous_config(controller), DT)
    return servo, ServoInputs(cfg.hold)


def drive(servo, inputs, q, ball, seconds, t0=0.0, mode=EINH):
    """Run the cycles on a perfect arm integrating the commands; the steps, the final q and t."""
    steps, qd = [], np.zeros(6)
    t = t0
    for k in range(int(round(seconds / DT))):
        t = t0 + k * DT
        if k % 12 == 0:   # ~10 Hz of Master selections
            servo.selection(mode, t, ball, False)
            inputs.selection(t, True, t, ball, False)
        inputs.joint_state(t, q)
        step = servo.cycle(t, inputs, qd)
        steps.append(step)
        qd = step.command.qd if step.command is not None and servo.phase != SEGMENTED else np.zeros(6)
        q = q + qd * DT
    return steps, q, t


def test_segmented_never_switches_nor_commands(parts):
    servo, inputs = make(parts, "segmented")
    ball = parts[0].fk(HOME)[:3, 3] + np.array([0.12, 0.0, -0.03])
    steps, _, _ = drive(servo, inputs, HOME.copy(), ball, 1.0)
    assert all(s.phase == SEGMENTED and s.switch is None and s.command is None for s in steps)


def test_it_takes_the_arm_closes_on_the_goal_and_hands_back_at_rest(parts):
    servo, inputs = make(parts, "hybrid")
    solver = parts[0]
    ball = solver.fk(HOME)[:3, 3] + np.array([0.12, 0.0, -0.03])
    steps, q, t = drive(servo, inputs, HOME.copy(), ball, 3.0)
    switches = [s.switch for s in steps if s.switch is not None]
    assert switches == [ControllerSwitch(VELOCITY_CONTROLLER, TRAJECTORY_CONTROLLER)]
    assert steps[0].phase == VELOCITY and steps[0].command is not None   # within enter_m at once
    assert servo.goal.error_m(solver.fk(q)[:3, 3], ball) < 0.003
    # the Master leaves EinH: stopping on the velocity controller, then back at rest, replanning
    steps, q, _ = drive(servo, inputs, q, ball, 1.0, t0=t + DT, mode=ETOH)
    phases = [s.phase for s in steps]
    assert STOPPING in phases and phases[-1] == SEGMENTED
    back = [s for s in steps if s.switch is not None]
    assert len(back) == 1 and back[0].switch == ControllerSwitch(TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER)
    assert back[0].replan and back[0].command is None


def test_a_refused_switch_leaves_the_arm_to_the_trajectory_controller(parts):
    servo, inputs = make(parts, "hybrid")
    ball = parts[0].fk(HOME)[:3, 3] + np.array([0.12, 0.0, -0.03])
    inputs.joint_state(0.0, HOME)
    servo.selection(EINH, 0.0, ball, False)
    inputs.selection(0.0, True, 0.0, ball, False)
    assert servo.cycle(0.0, inputs, np.zeros(6)).switch is not None
    servo.switch_failed("the controllers are halted")
    assert servo.phase == SEGMENTED and servo.command is None
    assert "refused" in servo.handover.reason


def test_no_target_or_stale_joints_never_take_the_arm_and_pausing_hands_it_back(parts):
    servo, inputs = make(parts, "hybrid")
    ball = parts[0].fk(HOME)[:3, 3] + np.array([0.12, 0.0, -0.03])
    inputs.joint_state(0.0, HOME)
    servo.selection(EINH, 0.0, None, False)          # the Master has no target
    assert servo.cycle(0.0, inputs, np.zeros(6)).phase == SEGMENTED
    servo.selection(EINH, 0.0, ball, True)           # ... or reports it lost
    assert servo.cycle(0.01, inputs, np.zeros(6)).phase == SEGMENTED
    servo.selection(EINH, 0.0, ball, False)
    inputs.selection(0.0, True, 0.0, ball, False)
    assert servo.cycle(5.0, inputs, np.zeros(6)).phase == SEGMENTED   # joint states 5 s old
    inputs.joint_state(5.0, HOME)
    inputs.selection(5.0, True, 5.0, ball, False)
    servo.selection(EINH, 5.0, ball, False)
    assert servo.cycle(5.0, inputs, np.zeros(6)).phase == VELOCITY
    assert servo.hand_back("paused") == ControllerSwitch(TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER)
    assert servo.phase == SEGMENTED and servo.hand_back("again") is None
