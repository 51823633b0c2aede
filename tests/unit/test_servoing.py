"""The ball experiment's trial rules (TrialMonitor), the report, and a short in-process run."""
import csv
import json

import numpy as np
import pytest

from hybrid_vs.experiments import cli
from hybrid_vs.experiments.report import figures_table, plot_bars
from hybrid_vs.experiments.servoing import TrialMonitor, TrialRules
from hybrid_vs.planning.replanner import ScenarioGoal

GOAL = ScenarioGoal(kind="sphere_surface", radius_m=0.04, tolerance_m=0.005)
BALL = np.array([0.2, 0.0, 0.5])
AXIS = np.array([1.0, 0.0, 0.0])


def monitor(rules=TrialRules(timeout_s=5.0, settle_s=0.5, check_rate_hz=50.0)):
    return TrialMonitor(0, 0.0, GOAL, lambda y, t: AXIS, rules, segments0=10, switches0=1)


def test_a_trial_converges_after_the_settle_time_and_scores_the_truth():
    m = monitor()
    touching = BALL - 0.04 * AXIS
    t, done = 0.0, False
    while not done:
        t += 0.02
        # The servo's estimate is 2 mm off the truth; the tip sits on the estimate's surface.
        tip = touching + [0.002, 0, 0]
        done = m.update(t, 0.02, tip, tip, BALL, BALL + [0.002, 0, 0], "EinH", True, 14, 2)
    r = m.result()
    assert r.success and r.time_to_goal_s == pytest.approx(0.52, abs=0.03)
    assert r.iterations == 4 and r.switches == 1 and r.error_mm == pytest.approx(2.0, abs=1e-6)
    assert r.time_einh_s == pytest.approx(t) and r.time_etoh_s == 0.0


def test_converging_on_a_wrong_estimate_is_a_failure():
    m = monitor()
    t, done = 0.0, False
    while not done:
        t += 0.02
        tip = BALL - 0.04 * AXIS + [0.012, 0, 0]
        done = m.update(t, 0.02, tip, tip, BALL, BALL + [0.012, 0, 0], "EtoH", True, 10, 1)
    r = m.result()
    assert not r.success and r.time_to_goal_s is not None and r.error_mm == pytest.approx(12.0, abs=1e-6)


def test_no_convergence_while_the_ball_moves_or_past_the_timeout():
    m = monitor()
    t, done = 0.0, False
    while not done:
        t += 0.02
        tip = BALL - 0.04 * AXIS
        done = m.update(t, 0.02, tip, tip, BALL, BALL, "EinH", False, 10, 1)  # not arrived
    r = m.result()
    assert not r.success and r.time_to_goal_s is None and t == pytest.approx(5.0, abs=0.03)
    assert "no convergence" in r.note


def test_convergence_is_the_servos_view_and_the_score_is_the_true_tips():
    """The servo knows the tip by the nominal kinematics (tf): it converges when that tip is on
    the estimate, though the arm as built puts the real tip 7 mm off, and that is the score."""
    m = monitor()
    touching = BALL - 0.04 * AXIS
    t, done = 0.0, False
    while not done:
        t += 0.02
        done = m.update(t, 0.02, touching, touching + [0.007, 0.0, 0.0], BALL, BALL, "EinH", True, 10, 1)
    r = m.result()
    assert r.time_to_goal_s == pytest.approx(0.52, abs=0.005)
    assert not r.success and r.error_mm == pytest.approx(7.0, abs=1e-6)


def test_convergence_is_judged_at_the_check_rate_whatever_rate_feeds_the_monitor():
    """The in-process runner feeds every 4 ms step, the ROS runner 50 Hz: a jitter out of the
    tolerance for 8 ms between two checks resets neither, and one over a check resets both."""
    def run(feed_dt, jitter_at):
        m = monitor()
        t, done = 0.0, False
        while not done:
            t = round(t + feed_dt, 6)
            off = 0.012 if any(a <= t < a + 0.008 for a in jitter_at) else 0.0
            tip = BALL - 0.04 * AXIS + [off, 0, 0]
            done = m.update(t, feed_dt, tip, tip, BALL, BALL, "EinH", True, 10, 1)
        return m.result().time_to_goal_s
    between, over = [0.204, 0.404], [0.198, 0.398]   # the checks fall at multiples of 20 ms
    assert run(0.004, between) == pytest.approx(run(0.02, between), abs=0.005) == pytest.approx(0.52, abs=0.005)
    assert run(0.004, over) == pytest.approx(run(0.02, over), abs=0.005) == pytest.approx(0.92, abs=0.005)


def test_the_table_puts_ours_beside_the_papers(tmp_path):
    summary = {"scenario": "ball", "mode": "kinect_only", "runner": "inprocess", "trials": 3, "seed": 1,
               "success_rate": 0.5, "median_time_to_goal_s": 7.25, "median_iterations": 9,
               "median_error_mm": 4.0, "sim_time_s": 30.0, "wall_time_s": 40.0}
    text = figures_table(summary)
    assert "50 %" in text and "68 %" in text and "10.2 s" in text and "7.2 s" in text
    plot_bars([summary], tmp_path / "bars.png")
    assert (tmp_path / "bars.png").stat().st_size > 1000


@pytest.mark.slow
def test_a_short_ball_run_in_process_writes_results_and_plots(tmp_path):
    waypoints = tmp_path / "waypoints.yaml"
    waypoints.write_text("- [0.15, 0.25, 0.55]\n- [0.15, 0.05, 0.65]\n")
    out = tmp_path / "out"
    assert cli.main(["--scenario", "ball", "--mode", "hybrid", "--trials", "2", "--seed", "3", "--out", str(out),
                     "--waypoints", str(waypoints), "--workers", "0"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runner"] == "inprocess" and summary["trials"] == 2
    assert summary["success_rate"] == 1.0 and summary["median_time_to_goal_s"] < 9.0
    rows = list(csv.DictReader((out / "trials.csv").open()))
    assert len(rows) == 2 and all(float(r["time_einh_s"]) > 0.0 for r in rows)
    for png in ("distance.png", "paths.png", "paper.png"):
        assert (out / png).stat().st_size > 1000


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["bullseye", "straw"])
def test_one_static_target_trial_converges(tmp_path, scenario):
    out = tmp_path / scenario
    assert cli.main(["--scenario", scenario, "--mode", "hybrid", "--trials", "1", "--seed", "3", "--out", str(out),
                     "--workers", "0"]) == 0
    row = next(csv.DictReader((out / "trials.csv").open()))
    assert row["time_to_goal_s"] != "", f"{scenario}: no convergence ({row['note']})"
    assert float(row["time_einh_s"]) > 0.0
    # The bulls-eye's score is its error (the paper: 15 mm); the straw must end at the mouth (1 cm).
    assert float(row["error_mm"]) < (15.0 if scenario == "bullseye" else 10.0)


@pytest.mark.slow
def test_one_hand_delivery_puts_the_cube_on_the_palm(tmp_path):
    out = tmp_path / "hand"
    assert cli.main(["--scenario", "hand", "--mode", "hybrid", "--trials", "1", "--seed", "3", "--out", str(out),
                     "--workers", "0"]) == 0
    row = next(csv.DictReader((out / "trials.csv").open()))
    assert row["success"] == "1", row["note"]
    assert float(row["error_mm"]) < 40.0


@pytest.mark.slow
def test_an_interrupted_run_resumes_with_its_finished_trials(tmp_path):
    waypoints = tmp_path / "waypoints.yaml"
    waypoints.write_text("- [0.15, 0.25, 0.55]\n- [0.15, 0.05, 0.65]\n")
    out = tmp_path / "out"
    args = ["--scenario", "ball", "--mode", "hybrid", "--seed", "3", "--out", str(out), "--waypoints", str(waypoints),
            "--workers", "0"]
    assert cli.main(args + ["--trials", "1"]) == 0   # as if stopped after its first trial
    first = (out / "trials.csv").read_text().splitlines()
    assert cli.main(args + ["--trials", "2", "--resume"]) == 0
    rows = (out / "trials.csv").read_text().splitlines()
    assert rows[:2] == first and len(rows) == 3 and rows[2].startswith("1,1,"), rows
    assert json.loads((out / "summary.json").read_text())["trials"] == 2
    with pytest.raises(SystemExit):  # another seed is another run
        cli.main([*args[:5], "4", *args[6:], "--trials", "3", "--resume"])


def test_a_set_up_the_arm_refuses_is_a_failed_trial_and_the_run_goes_on(monkeypatch):
    """As the bridge does for the ROS runner: the refused set-up is abandoned, the trial fails
    with the reason, and the next trial runs."""
    from hybrid_vs.arm.trajectory import CommandRefused
    from hybrid_vs.experiments.servoing import run_trials
    from hybrid_vs.sim import staging
    from hybrid_vs.sim.simulation import Simulation
    begin = staging.StaticStage.begin

    def refuse_the_first(self, trial):
        if trial == 0:
            def start():
                raise CommandRefused("the tip would leave the bounds")
            self._queue.append(start)
            return
        begin(self, trial)
    monkeypatch.setattr(staging.StaticStage, "begin", refuse_the_first)
    sim = Simulation("bullseye", 0.25, seed=3, render_workers=0)
    try:
        results = run_trials(sim, "hybrid", 2)
    finally:
        sim.close()
    assert [r.success for r in results][0] is False and "the begin of the trial failed" in results[0].note
    assert results[1].time_to_goal_s is not None, results[1]
