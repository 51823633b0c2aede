"""The follow experiment: the closed paths the ball is carried round, the lag estimate, and a
short run through the servo loop with both controllers."""
import numpy as np
import pytest

from hybrid_vs.config import load_config
from hybrid_vs.experiments.follow import CATCH_TIMEOUT_S, Catch, lag_of, run_follow, score_run, summarise_follow
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.sim.demonstrator import PathDemonstrator
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import FollowStage, follow_plan, make_stage

PATHS = load_config("scenarios")["scenarios"]["follow"]["paths"]


@pytest.mark.parametrize("name", sorted(PATHS))
def test_a_path_is_closed_and_run_at_its_speed(name):
    spec = PATHS[name]
    demo = PathDemonstrator(spec["kind"], spec["centre"], spec["width_m"], spec["height_m"], 0.15,
                            lead_from_s=2.0, from_position=np.array([0.0, 0.0, 0.5]), lead_in_s=3.0)
    np.testing.assert_allclose(demo.position(2.0), [0.0, 0.0, 0.5])        # the lead-in starts where the ball was
    np.testing.assert_allclose(demo.position(5.0), demo.waypoints[0])
    np.testing.assert_allclose(demo.position(9.0), demo.waypoints[0])      # held there until started
    demo.start(7.0)
    lap = demo.length_m / 0.15
    assert np.linalg.norm(demo.position(7.5) - demo.waypoints[0]) == pytest.approx(0.075, rel=0.05)
    np.testing.assert_allclose(demo.position(7.0 + lap), demo.waypoints[0], atol=1e-3)   # closed
    t = np.arange(7.0, 7.0 + lap, 0.01)
    pts = np.array([demo.position(x) for x in t])
    speeds = np.linalg.norm(np.diff(pts, axis=0), axis=1) / 0.01
    assert speeds.min() == pytest.approx(0.15, rel=0.02) and speeds.max() == pytest.approx(0.15, rel=0.02)
    assert np.allclose(pts[:, 0], spec["centre"][0])                            # in its vertical plane
    assert np.ptp(pts[:, 1]) == pytest.approx(spec["width_m"], rel=0.01)
    assert np.ptp(pts[:, 2]) == pytest.approx(spec["height_m"], rel=0.01)


def test_a_bad_path_is_refused():
    with pytest.raises(ValueError, match="kind"):
        PathDemonstrator("spiral", [0, 0, 0.5], 0.3, 0.3, 0.1)
    with pytest.raises(ValueError, match="speed"):
        PathDemonstrator("circle", [0, 0, 0.5], 0.3, 0.3, 0.0)


def test_lag_of_finds_the_delay():
    t = np.arange(0.0, 10.0, 0.02)
    goal = np.stack([np.sin(t), np.cos(0.7 * t), 0.1 * t], axis=1)
    tip = np.stack([np.sin(t - 0.25), np.cos(0.7 * (t - 0.25)), 0.1 * (t - 0.25)], axis=1)
    assert lag_of(t, tip, goal) == pytest.approx(0.25, abs=0.011)
    assert lag_of(t, goal, goal) == 0.0


@pytest.mark.slow
def test_a_short_follow_run_through_both_controllers():
    figures = {}
    for controller in ("segmented", "hybrid"):
        sim = Simulation("follow", 0.25, seed=1, render_workers=0)
        sim.scenario.update(duration_s=8.0, warmup_s=3.0, lead_in_s=1.0)
        try:
            runs = run_follow(sim, "hybrid", controller, speeds=[0.1], paths=["circle"])
        finally:
            sim.close()
        (run,) = runs
        assert run.caught and run.samples == pytest.approx(5.0 * 50, abs=2) and run.refused == 0
        assert 0.05 < run.max_tip_speed_mps <= 0.25 * 1.02          # it moved, within tcp_speed_limit
        summary = summarise_follow(runs, controller, "hybrid", 1, {})
        assert summary["rms_mm"] == pytest.approx(run.rms_mm, rel=1e-3) and summary["speed_mps"] == 0.1
        figures[controller] = run
    assert figures["segmented"].velocity_fraction == 0.0 and figures["segmented"].switches == 0
    assert figures["hybrid"].velocity_fraction > 0.9
    # the continuous servo follows closer than the one that stops before each plan
    assert figures["hybrid"].rms_mm < 0.7 * figures["segmented"].rms_mm
    with pytest.raises(ValueError, match="tcp_speed_limit"):
        sim = Simulation("follow", 0.25, seed=1, render_workers=0)
        try:
            run_follow(sim, speeds=[0.5])
        finally:
            sim.close()


def test_the_plan_goes_through_each_path_at_each_speed():
    scen = load_config("scenarios")["scenarios"]["follow"]
    assert follow_plan(scen, 0.25, [0.1, 0.15]) == [("circle", 0.1), ("figure_eight", 0.1),
                                                    ("circle", 0.15), ("figure_eight", 0.15)]
    assert follow_plan(scen, 0.25, paths=["figure_eight"]) == [("figure_eight", s) for s in scen["speeds_mps"]]
    with pytest.raises(ValueError, match="spiral"):
        follow_plan(scen, 0.25, paths=["spiral"])
    with pytest.raises(ValueError, match="tcp_speed_limit"):
        follow_plan(scen, 0.25, [0.3])


def test_the_catch_needs_a_second_in_einh_and_gives_up_after_twenty():
    catch = Catch(at_start_s=2.0)
    assert not catch.update(1.5, EINH) and not catch.update(2.0, EINH)   # EinH before the start does not count
    assert not catch.update(2.6, EINH) and not catch.update(2.8, ETOH)   # a break starts it again
    assert not catch.update(3.0, EINH) and not catch.update(3.9, EINH)
    assert catch.update(4.0, EINH) and catch.caught
    never = Catch(at_start_s=0.0)
    assert not any(never.update(0.1 * k, ETOH) for k in range(199))
    assert never.update(CATCH_TIMEOUT_S, ETOH) and not never.caught


def test_a_run_is_scored_from_its_samples():
    t = np.arange(0.0, 4.0, 0.02)
    goal = np.stack([0.1 * np.cos(t), 0.1 * np.sin(t), np.full_like(t, 0.5)], axis=1)
    tip = goal + np.array([0.003, -0.004, 0.0])                       # 5 mm off throughout
    einh = t > 1.0
    run = score_run("circle", 0.1, t, tip, goal, einh, np.ones_like(t, dtype=bool), 2, None, True)
    assert run.rms_mm == pytest.approx(5.0) and run.p95_mm == pytest.approx(5.0)
    assert run.einh_fraction == pytest.approx(np.mean(einh)) and run.velocity_fraction == 1.0
    assert run.samples == len(t) and run.refused is None and run.switches == 2
    assert run.max_tip_speed_mps == pytest.approx(0.1, rel=1e-3)


def test_the_stage_carries_the_ball_onto_the_start_and_round_the_path():
    sim = Simulation("follow", 0.25, seed=1, render_workers=0, enable_cameras=False)
    try:
        sim.scenario = {**sim.scenario, "speeds_mps": [0.1], "duration_s": 2.0}
        stage = make_stage(sim)
        assert isinstance(stage, FollowStage) and stage.plan == [("circle", 0.1), ("figure_eight", 0.1)]
        stage.begin(0)
        stage.run_until_idle(sim.step)
        assert stage.demo is not None and sim.time >= stage.demo.at_start_s - 1e-6 and stage.demo.start_s is None
        start = sim.world.prop_pose(sim.target)[:3, 3].copy()
        np.testing.assert_allclose(start, stage.demo.position(sim.time), atol=1e-3)
        stage.end(0)
        stage.run_until_idle(sim.step)
        assert sim.time == pytest.approx(stage.demo.start_s + 2.0, abs=0.01)
        moved = np.linalg.norm(sim.world.prop_pose(sim.target)[:3, 3] - start)
        assert 0.15 < moved < 0.21                                      # 0.2 m of arc round the circle
        stage.begin(1)                                                   # the figure eight, from where it is
        stage.run_until_idle(sim.step)
        assert stage.demo.kind == "figure_eight"
    finally:
        sim.close()
