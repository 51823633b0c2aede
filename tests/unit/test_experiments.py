"""The in-process runner: result files, schema, tracking experiments (few trials)."""
import csv
import json

import pytest

from hybrid_vs.experiments import cli
from hybrid_vs.experiments.results import TrialResult, summarise, write_summary, write_trials

SUMMARY_KEYS = {"scenario", "mode", "runner", "trials", "seed", "success_rate", "median_time_to_goal_s",
                "median_iterations", "median_error_mm", "sim_time_s", "wall_time_s"}


def test_summary_schema_and_medians(tmp_path):
    trials = [TrialResult(0, True, 9.0, 11, 4.0), TrialResult(1, False, None, None, 30.0),
              TrialResult(2, True, 7.0, 9, 2.0)]
    summary = summarise("ball", "hybrid", "inprocess", 3, trials, 100.0, 50.0)
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["success_rate"] == pytest.approx(2 / 3)
    assert summary["median_time_to_goal_s"] == pytest.approx(8.0)
    assert summary["median_error_mm"] == pytest.approx(4.0)
    write_summary(tmp_path / "summary.json", summary)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary
    write_trials(tmp_path / "trials.csv", trials)
    rows = list(csv.DictReader((tmp_path / "trials.csv").open()))
    assert [r["success"] for r in rows] == ["1", "0", "1"]
    assert not list(tmp_path.glob(".*tmp*"))  # atomic writes leave no temporary file


def test_servoing_medians_count_a_failed_trial_at_the_timeout():
    """As the paper scores them: the failed trial's time is the 20 s timeout, its iterations the
    segments it sent; the successes' medians stand beside them."""
    trials = [TrialResult(0, True, 9.0, 11, 4.0), TrialResult(1, False, None, 40, 30.0),
              TrialResult(2, True, 7.0, 9, 2.0), TrialResult(3, False, 6.0, 8, 12.0)]  # converged, box pushed
    summary = summarise("straw", "hybrid", "inprocess", 3, trials, 100.0, 50.0, timeout_s=20.0)
    assert summary["median_time_to_goal_s"] == pytest.approx(14.5)       # median of 9, 20, 7, 20
    assert summary["median_iterations"] == pytest.approx(10.0)           # median of 11, 40, 9, 8
    assert summary["median_time_to_goal_s_successes"] == pytest.approx(8.0)
    assert summary["median_iterations_successes"] == pytest.approx(10.0)
    assert summary["trial_timeout_s"] == 20.0


@pytest.mark.parametrize("scenario, trials, limit_mm", [("tracking_einh", 2, 18.0), ("tracking_etoh", 1, 38.0),
                                                       ("tracking_etoh_corners", 2, 50.0)])
def test_tracking_experiment_beats_the_paper(tmp_path, scenario, trials, limit_mm):
    assert cli.main(["--scenario", scenario, "--trials", str(trials), "--seed", "1", "--out", str(tmp_path),
                     "--workers", "0"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert SUMMARY_KEYS <= summary.keys()
    assert summary["runner"] == "inprocess" and summary["trials"] == trials
    assert summary["median_error_mm"] is not None and summary["median_error_mm"] < limit_mm
    rows = list(csv.DictReader((tmp_path / "trials.csv").open()))
    assert len(rows) == trials and all(int(r["detections"]) > 0 for r in rows)


@pytest.mark.parametrize("argv", [
    ["--scenario", "bogus", "--out", "x"],
    ["--scenario", "tracking_etoh", "--trials", "0", "--out", "x"],
    ["--scenario", "tracking_etoh", "--mode", "bogus", "--out", "x"],
])
def test_cli_errors_are_argparse_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2
    assert "error" in capsys.readouterr().err


def test_bad_waypoints_file_is_an_argparse_error(tmp_path, capsys):
    bad = tmp_path / "w.yaml"
    bad.write_text("[[0, 0], [1, 2, 3]]\n")
    with pytest.raises(SystemExit):
        cli.main(["--scenario", "tracking_etoh", "--out", str(tmp_path), "--waypoints", str(bad)])
    assert "--waypoints" in capsys.readouterr().err


@pytest.mark.slow
def test_refine_measures_before_and_after_and_writes_the_refined_calibration(tmp_path, monkeypatch):
    from hybrid_vs.calibration.io import load_calibration
    from hybrid_vs.experiments import refine
    monkeypatch.setattr(refine, "LEARN_S", 20.0)     # of the 180 s: enough to make pairs
    assert cli.main(["--scenario", "tracking_etoh", "--refine", "--trials", "1", "--seed", "1", "--out",
                     str(tmp_path), "--workers", "0"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["median_error_mm"] is not None and summary["median_error_mm_before"] is not None
    kinects = summary["refinement"]["kinects"]
    assert summary["refinement"]["learn_s"] == 20.0 and summary["refinement"]["einh_s"] > 5.0
    assert sum(k["pairs"] for k in kinects.values()) > 50
    refined = load_calibration(tmp_path / "calibration_refined.yaml")
    assert "refined online" in refined.source
