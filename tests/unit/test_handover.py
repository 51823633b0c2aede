"""Which servo drives the arm: the handover between the segmented replanner and the velocity
servo, and the controller switches it makes on the simulated arm."""
import numpy as np
import pytest

from hybrid_vs.arm.controllers import TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER
from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.planning.handover import (
    SEGMENTED,
    STOPPING,
    VELOCITY,
    ContinuousConfig,
    Handover,
    HandoverParams,
)
from hybrid_vs.sim.simulation import Simulation

P = HandoverParams(enter_m=0.3, leave_m=0.4, fallback_after_s=0.5, rest_speed_rad_s=0.01, max_condition=60.0)


def test_segmented_never_switches():
    h = Handover("segmented", P)
    assert h.decide(0.0, EINH, True, 0.05, "", 0.0) == SEGMENTED
    assert h.switches == 0


def test_hybrid_hands_over_in_einh_near_the_goal_and_back_through_a_stop():
    h = Handover("hybrid", P)
    assert h.decide(0.0, ETOH, True, 0.1, "", 0.0) == SEGMENTED        # EtoH: the replanner
    assert h.decide(0.1, EINH, True, 0.5, "", 0.0) == SEGMENTED        # too far
    assert h.decide(0.2, EINH, True, 0.2, "", 0.3) == VELOCITY
    assert h.decide(0.3, EINH, True, 0.35, "", 0.3) == VELOCITY        # hysteresis
    assert h.decide(0.4, ETOH, True, 0.2, "", 0.3) == STOPPING         # the Master left EinH
    assert h.decide(0.5, ETOH, True, 0.2, "", 0.05) == STOPPING        # still moving
    assert h.decide(0.6, ETOH, True, 0.2, "", 0.001) == SEGMENTED      # at rest: hand back
    assert h.switches == 2


@pytest.mark.parametrize("mode,has_target,distance,halt,t_halted", [
    (EINH, False, 0.1, "", 0.0), (EINH, True, 0.45, "", 0.0), (EINH, True, 0.1, "target 1.0 s old", 0.6)])
def test_it_hands_back_when_the_target_is_gone_far_or_the_servo_halted(mode, has_target, distance, halt, t_halted):
    h = Handover("hybrid", P)
    h.decide(0.0, EINH, True, 0.1, "", 0.0)
    assert h.phase == VELOCITY
    if halt:
        assert h.decide(0.1, mode, has_target, distance, halt, 0.0) == VELOCITY   # not yet
    assert h.decide(0.1 + t_halted, mode, has_target, distance, halt, 0.0) == STOPPING


def test_the_config_is_checked():
    spec = load_config("velocity_servo")
    assert ContinuousConfig.from_dict(spec).controller in ("segmented", "hybrid")
    assert ContinuousConfig.from_dict(spec, "hybrid").controller == "hybrid"
    with pytest.raises(ConfigError, match="controller"):
        ContinuousConfig.from_dict(spec, "teleop")
    with pytest.raises(ConfigError, match="leave_m"):
        ContinuousConfig.from_dict({**spec, "handover": {**spec["handover"], "leave_m": 0.1}})
    with pytest.raises(ConfigError, match="unknown"):
        ContinuousConfig.from_dict({**spec, "extra": 1})
    with pytest.raises(ValueError, match="controller"):
        Handover("teleop", P)


@pytest.mark.slow
def test_the_hybrid_loop_switches_the_arm_to_velocity_and_touches_a_static_ball():
    ball = [0.15, 0.25, 0.55]
    sim = Simulation("ball", 0.25, seed=3, waypoints=[ball], render_workers=0)
    try:
        loop = ServoLoop(sim, "hybrid", controller="hybrid")
        goal = loop.config.goal
        running, errors, tips = set(), [], []
        while sim.time < 6.0:
            loop.step()
            running.add(sim.controller.running)
            tip = sim.tip_position(sim.controller.q)
            tips.append(tip)
            errors.append(goal.error_m(tip, np.array(ball)))
            assert sim.limits.within_bounds(tip)
    finally:
        sim.close()
    assert running == {TRAJECTORY_CONTROLLER, VELOCITY_CONTROLLER}
    assert loop.handover.phase == VELOCITY and loop.handover.switches == 1
    assert max(errors[-125:]) < goal.tolerance_m          # the last half second within 5 mm
    speeds = np.linalg.norm(np.diff(np.array(tips), axis=0), axis=1) / sim.dt
    assert speeds.max() <= sim.limits.tcp_speed_limit * 1.01
    assert not loop.refused
    # pausing (the runner moves the arm) hands the arm back to the trajectory controller
    loop.pause()
    assert sim.controller.running == TRAJECTORY_CONTROLLER and loop.handover.phase == SEGMENTED


def test_it_does_not_take_over_near_a_singularity():
    h = Handover("hybrid", P)
    assert h.decide(0.0, EINH, True, 0.1, "", 0.0, condition=P.max_condition * 2) == SEGMENTED
    assert h.decide(0.1, EINH, True, 0.1, "", 0.0, condition=P.max_condition / 2) == VELOCITY


def test_the_condition_number_is_computed_only_where_entering_is_otherwise_allowed():
    calls = []

    def condition():
        calls.append(1)
        return 200.0                        # ill-conditioned: no entry

    h = Handover("hybrid", HandoverParams())
    assert h.decide(0.0, ETOH, True, 0.1, "", 0.0, condition) == SEGMENTED     # EtoH
    assert h.decide(0.1, EINH, False, 0.1, "", 0.0, condition) == SEGMENTED    # no target
    assert h.decide(0.2, EINH, True, 0.5, "", 0.0, condition) == SEGMENTED     # too far
    assert calls == []
    assert h.decide(0.3, EINH, True, 0.1, "", 0.0, condition) == SEGMENTED     # asked, too high
    assert calls == [1]
    assert h.decide(0.4, EINH, True, 0.1, "", 0.0, lambda: 10.0) == VELOCITY
