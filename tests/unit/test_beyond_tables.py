"""bench/beyond_paper_tables.py: the continuous servo's README tables from synthetic sweeps."""
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import beyond_paper_tables as tables  # noqa: E402


def fig(median, lo, hi):
    return {"median": median, "ci95": [lo, hi]}


def write(folder: Path, rows):
    folder.mkdir(parents=True)
    (folder / "sweep.json").write_text(json.dumps({"rows": rows, "tasks": []}))


def test_the_tables_put_both_controllers_side_by_side(tmp_path, capsys):
    ball = [{"scenario": "ball", "mode": "hybrid", "controller": c, "builds": [21, 22],
             "success_rate": fig(s, s - 0.1, s + 0.1), "median_time_to_goal_s": fig(t, t - 1, t + 1),
             "median_error_mm": fig(0.5, 0.4, 0.6)} for c, s, t in (("segmented", 0.6, 7.4), ("hybrid", 0.7, 6.8))]
    write(tmp_path / "ball", ball)
    follow = [{"scenario": "follow", "mode": "hybrid", "controller": c, "speed_mps": 0.15, "builds": [21],
               "rms_mm": fig(r, r, r), "p95_mm": fig(2 * r, 2 * r, 2 * r), "lag_s": fig(0.05, 0.0, 0.1)}
              for c, r in (("segmented", 90.0), ("hybrid", 12.0))]
    write(tmp_path / "follow_15", follow)
    assert tables.main([str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "| success | 95 % | 60 % [50, 70] | 70 % [60, 80] |" in text
    assert "| time to goal (s) | 9.0 | 7.4 [6.4, 8.4] | 6.8 [5.8, 7.8] |" in text
    assert "| 15 cm/s | 90.0 [90.0, 90.0] | 12.0 [12.0, 12.0] | 180.0 [180.0, 180.0] | 24.0 [24.0, 24.0] " \
           "| 0.05 [0.00, 0.10] | 21 |" in text


def test_a_missing_sweep_is_a_dash_and_a_missing_folder_an_error(tmp_path, capsys):
    assert tables.main([str(tmp_path)]) == 0
    assert "| success | 95 % | - | - |" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        tables.main([str(tmp_path / "nowhere")])
