"""bench/held_out_tables.py: the two runners' paired gap from synthetic runs."""
import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import held_out_tables as tables  # noqa: E402


def run(folder: Path, scenario: str, build: int, successes) -> Path:
    folder.mkdir(parents=True)
    rows = ["trial,success,time_to_goal_s,iterations,error_mm,time_etoh_s,time_einh_s,switches,detections,note"]
    rows += [f"{k},{s},5.0,6,1.0,2.0,3.0,1,0," for k, s in enumerate(successes)]
    (folder / "trials.csv").write_text("\n".join(rows) + "\n")
    summary = {"scenario": scenario, "build": build, "seed": 1, "median_time_to_goal_s": 5.0,
               "success_rate": sum(successes) / len(successes)}
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


def test_the_gap_is_taken_over_the_trial_pairs(tmp_path, capsys):
    root = tmp_path / "results"
    ros = [1, 0, 1, 1, 0, 1, 1, 1, 0, 1]
    inproc = [1, 1, 1, 1, 0, 1, 1, 1, 1, 1]
    run(root / "inprocess" / "ball" / "ball_hybrid_b21_s1", "ball", 21, inproc)
    run(root / "ros" / "ball_b21", "ball", 21, ros)
    run(root / "inprocess" / "ball" / "ball_hybrid_b22_s1", "ball", 22, [1] * 10)
    # a build whose ROS run did not finish is left out
    (root / "ros" / "ball_b22").mkdir(parents=True)
    out = tmp_path / "gaps.json"
    assert tables.main([str(root), "--json", str(out)]) == 0
    figures = json.loads(out.read_text())["ball"]
    assert figures["builds"] == ["21"]
    gap = figures["gap"]
    assert gap["points"] == pytest.approx(-20.0) and gap["pairs"] == 10 and gap["disagreeing_pairs"] == 2
    assert gap["ci95"][0] <= -20.0 <= gap["ci95"][1] and gap["ci95"][1] <= 0.0
    assert figures["ros_success_pct"] == pytest.approx(70.0) and figures["inprocess_success_pct"] == pytest.approx(90.0)
    assert "| **ball, all** | 1 runs, 10 trials | 70.0 % | 90.0 %" in capsys.readouterr().out


def test_identical_runners_have_no_gap_and_pairs_must_exist(tmp_path):
    same = [1, 0, 1, 1]
    assert tables.paired_gap(list(zip(same, same))) == {"points": 0.0, "ci95": [0.0, 0.0], "pairs": 4,
                                                         "disagreeing_pairs": 0}
    assert tables.paired_gap([]) is None
    with pytest.raises(SystemExit):
        tables.main(["--pairs", f"{tmp_path / 'missing'}:{tmp_path / 'also_missing'}"])


def test_the_median_over_the_builds_takes_each_side_apart(tmp_path, capsys):
    specs = []
    for build, first, second in ((56, [1, 1, 1, 1], [1, 0, 1, 1]), (57, [1, 1, 0, 1], [0, 0, 1, 1]),
                                 (58, [1, 1, 1, 1], [1, 1, 1, 1])):
        a = run(tmp_path / f"a{build}", "ball", build, first)
        b = run(tmp_path / f"b{build}", "ball", build, second)
        specs.append(f"{a}:{b}")
    out = tmp_path / "pairs.json"
    assert tables.main(["--labels", "factory", "nominal", "--json", str(out), "--pairs", *specs]) == 0
    over = json.loads(out.read_text())["ball"]["over_builds"]
    assert over["factory"]["success_rate"]["median"] == pytest.approx(1.0)
    assert over["nominal"]["success_rate"]["median"] == pytest.approx(0.75)
    assert over["nominal"]["success_rate"]["ci95"][0] == pytest.approx(0.5)
    assert over["factory"]["median_time_to_goal_s"]["median"] == pytest.approx(5.0)
    assert "| ball, median over the builds [95 % CI] | 3 runs | 100.0 % [75.0, 100.0] | 75.0 % [50.0, 100.0]" \
        in capsys.readouterr().out
