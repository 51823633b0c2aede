"""Sweeps on Ray: the rows' medians and bootstrap intervals, and a result that does not depend on
the number of workers."""
import json

import numpy as np
import pytest

from hybrid_vs.experiments import sweep


def test_bootstrap_median_and_interval():
    row = sweep.bootstrap_median([1.0, 2.0, 3.0, 4.0, 100.0])
    assert row["median"] == 3.0
    lo, hi = row["ci95"]
    assert 1.0 <= lo <= 3.0 <= hi <= 100.0
    assert sweep.bootstrap_median([5.0]) == {"median": 5.0, "ci95": [5.0, 5.0]}
    assert sweep.bootstrap_median([None, float("nan")]) is None
    assert sweep.bootstrap_median([1.0, 2.0, 9.0]) == sweep.bootstrap_median([1.0, 2.0, 9.0])  # fixed generator


@pytest.mark.slow
def test_a_sweep_does_not_depend_on_the_number_of_workers(tmp_path):
    rows = {}
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        assert sweep.main(["--scenarios", "tracking_einh", "--seeds", "1", "2", "--trials", "1", "--out", str(out),
                           "--workers", str(workers)]) == 0
        data = json.loads((out / "sweep.json").read_text())
        rows[workers] = data["rows"]
        assert (out / "sweep.png").stat().st_size > 0
        assert [t["seed"] for t in data["tasks"]] == [1, 2]
        for task in data["tasks"]:
            assert json.loads((tmp_path / task["out"] / "summary.json").read_text())["trials"] == 1
    assert rows[1] == rows[2]
    (row,) = rows[1]
    assert row["scenario"] == "tracking_einh" and row["runs"] == 2 and row["seeds"] == [1, 2]
    assert np.isfinite(row["median_error_mm"]["median"])


def test_a_resumed_sweep_keeps_only_the_tasks_that_asked_for_the_same_experiment(tmp_path):
    from hybrid_vs.experiments.sweep import finished_task
    folder = tmp_path / "ball_hybrid_b21_s1"
    folder.mkdir()
    run = {"runner": "inprocess", "scenario": "ball", "mode": "hybrid", "seed": 1, "trials": 22, "build": 21}
    (folder / "run.json").write_text(json.dumps(run))
    assert finished_task(folder, "ball", "hybrid", 1, 22, 21) is None          # no summary: unfinished
    (folder / "summary.json").write_text(json.dumps({"success_rate": 0.5, "world": "paper"}))
    assert finished_task(folder, "ball", "hybrid", 1, 22, 21) == {"success_rate": 0.5, "world": "paper"}
    assert finished_task(folder, "ball", "hybrid", 1, 12, 21) is None
    assert finished_task(folder, "ball", "kinect_only", 1, 22, 21) is None
    assert finished_task(folder, "ball", "hybrid", 1, 22, 22) is None
    assert finished_task(folder, "ball", "hybrid", 1, 22, 21, world="ideal") is None
    (folder / "run.json").write_text(json.dumps({**run, "world": "paper", "errors_off": ["lighting"]}))
    assert finished_task(folder, "ball", "hybrid", 1, 22, 21) is None
    assert finished_task(folder, "ball", "hybrid", 1, 22, 21, off=["lighting"]) is not None


def test_rows_part_by_controller_and_speed_and_follow_rows_carry_its_figures(tmp_path):
    def task(controller, speed, rms, build):
        return {"scenario": "follow", "mode": "hybrid", "seed": 1, "controller": controller, "speed_mps": speed,
                "summary": {"build": build, "seed": 1, "rms_mm": rms, "p95_mm": 2 * rms, "lag_s": 0.1}}
    tasks = [task(c, v, rms, b) for c, rms0 in (("segmented", 100.0), ("hybrid", 10.0))
             for v in (0.05, 0.15) for b, rms in ((21, rms0 * v * 10), (22, rms0 * v * 10 + 1))]
    rows = sweep.aggregate(tasks)
    assert [(r["controller"], r["speed_mps"]) for r in rows] == [
        ("segmented", 0.05), ("segmented", 0.15), ("hybrid", 0.05), ("hybrid", 0.15)]
    assert rows[3]["runs"] == 2 and rows[3]["builds"] == [21, 22]
    assert rows[3]["rms_mm"]["median"] == 15.5 and "success_rate" not in rows[3]
    ball = {"scenario": "ball", "mode": "hybrid", "seed": 1, "summary": {"build": 21, "seed": 1, "success_rate": 0.5}}
    (plain,) = sweep.aggregate([ball])
    assert "controller" not in plain and plain["success_rate"]["median"] == 0.5
    sweep.plot(rows + [plain], tmp_path / "sweep.png")       # both kinds of row in one figure
    assert (tmp_path / "sweep.png").stat().st_size > 0
    named = sweep.task_dir(tmp_path, "follow", "hybrid", 21, 1, "hybrid", 0.15).name
    assert named == "follow_hybrid_hybrid_v150_b21_s1"
    assert sweep.task_dir(tmp_path, "ball", "hybrid", 21, 1).name == "ball_hybrid_b21_s1"


def test_a_resumed_sweep_tells_controllers_and_speeds_apart(tmp_path):
    from hybrid_vs.experiments.sweep import finished_task
    folder = tmp_path / "t"
    folder.mkdir()
    run = {"scenario": "follow", "mode": "hybrid", "seed": 1, "trials": 1, "build": 21, "controller": "hybrid",
           "speed_mps": 0.15}
    (folder / "run.json").write_text(json.dumps(run))
    (folder / "summary.json").write_text(json.dumps({"rms_mm": 9.0}))
    assert finished_task(folder, "follow", "hybrid", 1, 1, 21, controller="hybrid", speed_mps=0.15) is not None
    assert finished_task(folder, "follow", "hybrid", 1, 1, 21, controller="segmented", speed_mps=0.15) is None
    assert finished_task(folder, "follow", "hybrid", 1, 1, 21, controller="hybrid", speed_mps=0.05) is None


def test_speeds_belong_to_follow(capsys):
    with pytest.raises(SystemExit):
        sweep.main(["--scenarios", "ball", "--speeds", "0.1", "--out", "/tmp/never"])
    assert "--speeds" in capsys.readouterr().err


def test_a_median_cell_reads_median_and_interval_scaled_and_a_missing_figure_is_a_dash():
    figure = {"median": 0.955, "ci95": [0.909, 1.0]}
    assert sweep.median_cell(figure, 100, unit=" %") == "95.5 % [90.9, 100.0]"
    assert sweep.median_cell({"median": 5.55, "ci95": [5.1, 7.06]}, digits=2) == "5.55 [5.10, 7.06]"
    assert sweep.median_cell(None) == "-" and sweep.median_cell({}) == "-"
