"""The experiments' stages: set-ups and verdicts in the simulator, without the servo."""
import numpy as np
import pytest
from stepping import run

from hybrid_vs.arm.trajectory import CommandRefused, check_trajectory, rest_to_rest
from hybrid_vs.config import ConfigError
from hybrid_vs.sim import props as props_mod
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import (
    MOVE_FRACTION,
    STATIC_SETTLE_S,
    HandStage,
    StaticStage,
    StrawStage,
    make_stage,
    stage_class,
)


@pytest.fixture
def bullseye():
    sim = Simulation("bullseye", 0.25, seed=1, enable_cameras=False)
    yield sim
    sim.close()


def test_every_scenario_of_table_one_has_a_stage_and_others_are_refused():
    assert stage_class("straw") is StrawStage and stage_class("hand") is HandStage
    assert stage_class("ball").pauses_servo is False and StaticStage.pauses_servo
    with pytest.raises(ConfigError, match="tracking_etoh"):
        stage_class("tracking_etoh")


def test_a_static_trial_moves_the_arm_to_its_start_pose_then_places_the_target(bullseye):
    stage = make_stage(bullseye)
    trial = 5  # location 0 (4 start poses x 2 repeats per location), start pose 5 % 4 = 1
    stage.begin(trial)
    took = run(bullseye, stage)
    tip = bullseye.tip_position(bullseye.controller.q)
    assert np.linalg.norm(tip - np.asarray(bullseye.scenario["start_tips"][1])) < 1e-3
    assert took > STATIC_SETTLE_S
    # Four start poses x 2 repeats per location: trial 8 is at the second location.
    assert np.allclose(stage.location(8), bullseye.scenario["locations"][1])
    assert np.allclose(stage.truth(), bullseye.scenario["locations"][0], atol=1e-6)
    assert stage.outcome() == (True, "")


def test_a_set_up_whose_straight_move_leaves_the_bounds_goes_through_home(bullseye):
    stage, controller = make_stage(bullseye), bullseye.controller
    # an arm pose (its tip near the +y wall) from which the straight move in joint space to start
    # pose 2 takes the tip out of the bounds; the moves to and from home are within them
    q_far = np.array([-1.78, -0.205, -1.271, -0.4, -1.608, -2.008])
    straight = rest_to_rest(q_far, stage.start_qs[2], bullseye.limits, bullseye.tip_position, MOVE_FRACTION)
    with pytest.raises(CommandRefused, match="outside the workcell bounds"):
        check_trajectory(straight, controller.limits, controller.tip_of, controller.tolerances, controller.tips_of)
    stage._move(q_far)
    run(bullseye, stage)
    assert np.allclose(controller.q, q_far, atol=1e-3)
    stage.begin(2)
    stage.step()
    lowest = np.inf
    while stage.busy:
        bullseye.step()
        stage.step()
        tip = bullseye.tip_position(controller.q)
        assert bullseye.limits.within_bounds(tip), tip
        lowest = min(lowest, float(np.linalg.norm(controller.q - bullseye.home_q)))
    assert lowest < 1e-2   # it went through home
    tip = bullseye.tip_position(controller.q)
    assert np.linalg.norm(tip - np.asarray(bullseye.scenario["start_tips"][2])) < 1e-3
    assert stage.outcome() == (True, "")


def test_a_pushed_box_fails_the_straw_trial():
    sim = Simulation("straw", 0.25, seed=1, enable_cameras=False)
    try:
        stage = make_stage(sim)
        stage.begin(0)
        run(sim, stage)
        mouth = stage.truth()
        assert np.linalg.norm(mouth - np.asarray(sim.scenario["locations"][0])) < props_mod.SMILEY_BOX_M
        ok, why = stage.outcome()
        assert not ok and "short of the mouth" in why            # the straw is at its start pose
        # the straw's tip on the mouth's surface, then 5 mm beside the mouth's outline, on the face
        world_T_box = sim.world.prop_pose("smiley")
        for offset_y, expect in ((0.0, (True, "")), (props_mod.SMILEY_MOUTH_HALF_M[0] + 0.005, "outside the mouth")):
            on = np.asarray(props_mod.SMILEY_MOUTH_IN_BOX) + [props_mod.SMILEY_MOUTH_THICK_M / 2 + 0.001, offset_y, 0.0]
            goal = sim.tip_solver.fk(sim.controller.q)
            goal[:3, 3] = (world_T_box @ np.append(on, 1.0))[:3]
            q = sim.tip_solver.solve(goal, sim.controller.q)
            assert q is not None
            sim.teleport_arm(q)
            if expect == (True, ""):
                assert stage.outcome() == expect
            else:
                ok, why = stage.outcome()
                assert not ok and expect in why, why
        box = world_T_box[:3, 3]
        sim.world.place("smiley", box + [0.03, 0.0, 0.0])  # as a straw that hits the face would
        sim.step()
        stage.step()
        ok, why = stage.outcome()
        assert not ok and "pushed the box" in why
    finally:
        sim.close()


def test_the_hand_stage_picks_the_cube_and_a_release_off_the_palm_fails():
    sim = Simulation("hand", 0.25, seed=1, enable_cameras=False)
    try:
        stage = make_stage(sim)
        stage.begin(1)
        run(sim, stage)
        cube = sim.world.prop_pose("cube")[:3, 3]
        tip = sim.world.link_pose("tip")[:3, 3]
        assert np.linalg.norm(cube - tip) < 0.03, "the cube is not in the gripper"
        assert cube[2] > np.asarray(sim.scenario["pick"]["cube"])[2] + 0.05, "the cube was not lifted"
        assert not stage.arrived(), "the demonstrator should be carrying the hand to its next location"
        stage.end(1)  # released here, far from the palm: it falls on the table
        run(sim, stage)
        ok, why = stage.outcome()
        assert not ok and "from the palm" in why
    finally:
        sim.close()


def test_a_resumed_ball_run_starts_from_the_previous_waypoint():
    sim = Simulation("ball", 0.25, seed=1, enable_cameras=False)
    try:
        stage = make_stage(sim)
        waypoints = np.asarray(sim.demonstrator.waypoints)
        stage.start_at(3)
        assert np.allclose(sim.demonstrator.position(sim.time), waypoints[2]) and stage.arrived()
        stage.begin(3)
        run(sim, stage)
        assert sim.time >= 1.0 - 1e-9, "the trackers get their settling time first"
        assert sim.demonstrator.index == 3 and not stage.arrived(), "not carrying the ball to waypoint 3"
    finally:
        sim.close()


def test_the_ball_is_held_still_once_carried_to_its_waypoint_and_the_push_counts_from_then():
    sim = Simulation("ball", 0.25, seed=1, enable_cameras=False)
    try:
        stage = make_stage(sim)
        stage.start_at(3)
        stage.begin(3)
        run(sim, stage)
        assert not stage.held_still, "still being carried to waypoint 3"
        sim.push_m = 0.004   # what the carry met: the demonstrator's doing
        t0 = sim.time
        while not stage.held_still:
            assert sim.time - t0 < 20.0, "the ball never arrived"
            sim.step()
            stage.step()
        assert stage.arrived() and sim.push_m == 0.0
        stage.begin(4)
        assert not stage.held_still, "a new trial's carry starts"
    finally:
        sim.close()
