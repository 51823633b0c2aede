"""The error budget and the README's tables, from sweeps' results (synthetic sweep.json files)."""
import json
import sys
from pathlib import Path

import pytest

from hybrid_vs.experiments import budget

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import paper_world_tables  # noqa: E402


def write_sweep(folder: Path, errors: dict, builds=(21, 22), rows=()):
    folder.mkdir(parents=True)
    tasks = [{"scenario": s, "mode": "hybrid", "summary": {"build": b, "median_error_mm": e + b - 21}}
             for s, e in errors.items() for b in builds]
    (folder / "sweep.json").write_text(json.dumps({"rows": list(rows), "tasks": tasks}))


def test_the_budget_has_every_source_off_in_turn_beside_all_on_and_the_ideal_world(tmp_path):
    write_sweep(tmp_path / "tracking", {"tracking_etoh": 15.0, "tracking_einh": 6.0})
    write_sweep(tmp_path / "budget" / "off_kinect_wiggling", {"tracking_etoh": 12.0, "tracking_einh": 6.0})
    write_sweep(tmp_path / "budget" / "off_stereo_specular", {"tracking_etoh": 15.0, "tracking_einh": 4.5})
    write_sweep(tmp_path / "ideal_tracking", {"tracking_etoh": 10.0, "tracking_einh": 3.0})
    result = budget.budget(tmp_path, builds=[21])
    rows = {r["row"]: r for r in result["rows"]}
    assert list(rows)[0] == "every source on" and list(rows)[-1] == "ideal world (all off)"
    assert rows["kinect_wiggling off"]["tracking_etoh_change_mm"] == pytest.approx(-3.0)
    assert rows["stereo_specular off"]["tracking_einh_change_mm"] == pytest.approx(-1.5)
    assert rows["ideal world (all off)"]["tracking_etoh"] == pytest.approx(10.0)
    assert "| kinect_wiggling off | 12.0 (-3.0) | 6.0 (+0.0) |" in budget.markdown(result)
    # build 22 alone: its own medians
    assert budget.budget(tmp_path, builds=[22])["rows"][0]["tracking_etoh"] == pytest.approx(16.0)
    assert budget.main([str(tmp_path)]) == 0 and (tmp_path / "budget.md").exists()


def test_the_budget_refuses_a_folder_without_the_sweeps(tmp_path, capsys):
    with pytest.raises(SystemExit):
        budget.main([str(tmp_path)])
    assert "bench/paper_world.sh" in capsys.readouterr().err


def test_table_one_puts_the_paper_beside_both_worlds(tmp_path):
    row = {"scenario": "ball", "mode": "hybrid", "runs": 5,
           "success_rate": {"median": 0.9, "ci95": [0.8, 1.0]},
           "median_time_to_goal_s": {"median": 6.0, "ci95": [5.5, 7.0]},
           "median_error_mm": {"median": 1.5, "ci95": [1.0, 2.0]}}
    write_sweep(tmp_path / "ball", {}, rows=[row])
    text = paper_world_tables.table_one(tmp_path)
    assert "| ball, hybrid | success | 95 % | 90 % [80, 100] | - |" in text
    assert "| | time to goal (s) | 9.0 | 6.0 [5.5, 7.0] | - |" in text
