"""The follow experiment: the closed paths the ball is carried round, the lag estimate, and a
short run through the servo loop with both controllers."""
import numpy as np
import pytest

from hybrid_vs.config import load_config
from hybrid_vs.experiments.follow import lag_of, run_follow, summarise_follow
from hybrid_vs.sim.demonstrator import PathDemonstrator
from hybrid_vs.sim.simulation import Simulation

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
