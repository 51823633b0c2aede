"""The tracking experiments' sequence, written once for both runners: the stages' motion, the
scoring of estimates by their stamps, and the sequence's handling of failed set-ups and legs."""
import numpy as np
import pytest
from stepping import run

from hybrid_vs.experiments.results import TrialResult
from hybrid_vs.experiments.tracking import ErrorLog, run_tracking_sequence, source_of
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import (
    LINE_MARGIN_S,
    SETTLE_START_S,
    CornerTrackingStage,
    PathTrackingStage,
    ViewpointStage,
    line_trajectory,
    make_stage,
    viewpoint_pose,
)


def test_an_estimate_is_scored_against_the_truth_at_its_stamp_even_if_it_came_first():
    log = ErrorLog(keep_s=5.0)
    log.add_estimate(1.0, [0.0, 0.0, 0.010])        # before any truth of its instant
    for t in np.arange(0.0, 3.01, 0.5):
        log.add_truth(float(t), [0.0, 0.0, float(t) / 100.0])   # the target rises 1 cm/s
    log.add_estimate(2.25, [0.0, 0.003, 0.0225])      # 3 mm off the truth interpolated at 2.25 s
    log.add_estimate(0.5, [0.0, 0.0, 0.007])          # late, and out of stamp order
    assert log.between(0.9, 2.5) == pytest.approx([0.0, 3.0])
    assert log.between(0.0, 3.0) == pytest.approx([2.0, 0.0, 3.0])
    assert log.between(2.3, 3.0) == []
    log.add_estimate(4.0, [0.0, 0.0, 0.0])            # no truth at 4 s: left out, not scored as 0
    assert log.between(3.5, 4.5) == []


def test_old_estimates_are_let_go():
    log = ErrorLog(keep_s=1.0)
    for t in range(10):
        log.add_estimate(float(t), [0.0, 0.0, 0.0])
    assert min(log.stamps) >= 9.0 - 2.0 and len(log.stamps) <= 3


class FakeBackend:
    def __init__(self, begins, measures):
        self.begins, self.measures, self.calls = list(begins), list(measures), []

    def begin(self, trial):
        self.calls.append(("begin", trial))
        return self.begins.pop(0)

    def measure(self, trial):
        self.calls.append(("measure", trial))
        return self.measures.pop(0)


def test_the_sequence_fails_a_trial_whose_set_up_or_leg_failed_and_stops_when_cut_short():
    backend = FakeBackend([(True, ""), (False, "no IK for viewpoint 1"), (True, ""), (True, "")],
                          [([1.0, 2.0, 30.0], True, ""), ([1.0], False, "no IK on the line"), None])
    seen = []
    results = run_tracking_sequence(backend, "tracking_einh", 4, progress=lambda r: seen.append(len(r)))
    assert [r.success for r in results] == [True, False, False]
    assert results[0].error_mm == pytest.approx(2.0) and results[0].detections == 3
    assert results[1].note == "no IK for viewpoint 1" and ("measure", 1) not in backend.calls
    assert "no IK on the line" in results[2].note
    assert seen == [1, 2, 3]                            # trial 3's leg was cut short: not recorded


def test_a_trial_whose_median_is_beyond_the_papers_figure_fails_and_one_without_estimates_too():
    backend = FakeBackend([(True, ""), (True, "")], [([17.0, 19.0, 40.0], True, ""), ([], True, "")])
    done = [TrialResult(0, True, error_mm=1.0, detections=4)]
    results = run_tracking_sequence(backend, "tracking_einh", 3, done=done)
    assert results[0] is done[0] and backend.calls[0] == ("begin", 1)
    assert results[1].success is False and results[1].error_mm == pytest.approx(19.0)   # paper: 18 mm
    assert results[2].success is False and results[2].note == "no estimate"


def test_each_tracking_scenario_has_its_stage_and_source():
    scenarios = ("tracking_etoh", "tracking_einh", "tracking_etoh_corners")
    assert [source_of(s) for s in scenarios] == ["etoh", "einh", "etoh"]
    for scenario, cls in (("tracking_etoh", PathTrackingStage), ("tracking_einh", ViewpointStage),
                          ("tracking_etoh_corners", CornerTrackingStage)):
        sim = Simulation(scenario, 0.25, seed=1, enable_cameras=False)
        try:
            assert type(make_stage(sim)) is cls
        finally:
            sim.close()


@pytest.fixture
def einh():
    sim = Simulation("tracking_einh", 0.25, seed=1, enable_cameras=False)
    yield sim
    sim.close()


def test_a_viewpoint_places_the_sensor_on_its_axis_and_holds_it(einh):
    stage = make_stage(einh)
    stage.begin(1)
    assert run(einh, stage) > SETTLE_START_S
    assert stage.set_up() == (True, "")
    view = viewpoint_pose(einh.fixed_target_pose, *einh.scenario["viewpoints"][1])
    optical = einh.model_solver("tool0").fk(einh.controller.q) @ stage.tool0_T_optical
    assert np.linalg.norm(optical[:3, 3] - view[:3, 3]) < 1e-3
    q = einh.controller.q.copy()
    stage.end(1)
    assert run(einh, stage) == pytest.approx(float(einh.scenario["hold"]), abs=0.01)
    assert np.allclose(einh.controller.q, q) and stage.outcome() == (True, "")


def test_an_unreachable_viewpoint_is_a_failed_set_up_and_the_arm_stays(einh):
    stage = make_stage(einh)
    stage.viewpoints = [(3.0, 0.0, 0.0)]   # 3 m from the bulls-eye: out of the arm's reach
    q = einh.controller.q.copy()
    stage.begin(0)
    run(einh, stage)
    ok, why = stage.set_up()
    assert not ok and "no IK for viewpoint 0" in why
    assert np.allclose(einh.controller.q, q)


def test_a_path_leg_is_a_line_at_the_paths_speed_from_where_the_last_ended():
    sim = Simulation("tracking_etoh", 0.25, seed=1, enable_cameras=False)
    try:
        stage = make_stage(sim)
        waypoints = np.asarray(sim.scenario["path"]["waypoints"])
        stage.begin(0)
        run(sim, stage)
        assert np.linalg.norm(sim.tip_position(sim.controller.q) - waypoints[0]) < 1e-3
        stage.end(0)
        took = run(sim, stage)
        length = np.linalg.norm(waypoints[1] - waypoints[0])
        assert took == pytest.approx(length / float(sim.scenario["path"]["speed"]) + LINE_MARGIN_S, abs=0.02)
        # the line ends at its speed, and the controller brakes a few mm past its last point
        assert np.linalg.norm(sim.tip_position(sim.controller.q) - waypoints[1]) < 0.005
        assert np.allclose(stage.leg(len(waypoints) - 1)[0], waypoints[0])   # the legs cycle
        assert line_trajectory(sim.tip_solver, stage.orientation, waypoints[1], np.array([3.0, 0.0, 0.5]),
                               0.1, sim.controller.q) is None                # beyond reach
    finally:
        sim.close()


def test_the_pipeline_never_gives_the_same_fused_estimate_twice():
    from hybrid_vs.experiments.pipeline import PerceptionPipeline
    sim = Simulation("tracking_etoh", 0.25, seed=1, render_workers=0)
    try:
        pipe = PerceptionPipeline(sim)
        stamps = [est.stamp for _ in range(750) for est in pipe.feed(sim.step()) if est.source == "etoh"]
        assert len(stamps) > 10
        assert len(set(stamps)) == len(stamps) and stamps == sorted(stamps)
    finally:
        sim.close()
