"""The README's tables of the paper's world, from bench/paper_world.sh's sweeps.

    python bench/paper_world_tables.py results/paper_world [--json FILE]

Prints, as markdown: Table I (the paper's figure, ours in the paper's world on the held-out
builds, ours in the ideal world), each of ours as the median over the builds with its 95 %
bootstrap interval (hybrid_vs.experiments.sweep), and the tracking experiments beside the
paper's error figures. A sweep that is missing is shown as "-".
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional

from hybrid_vs.config import load_config
from hybrid_vs.experiments.sweep import median_cell

FIGURES = ("success_rate", "median_time_to_goal_s", "median_error_mm")


def rows_of(path: Path) -> dict:
    """{(scenario, mode): row} of one sweep.json (empty if it is missing)."""
    if not (path / "sweep.json").exists():
        return {}
    data = json.loads((path / "sweep.json").read_text(encoding="utf-8"))
    return {(r["scenario"], r["mode"]): r for r in data["rows"]}


def builds_of(path: Path) -> list:
    if not (path / "sweep.json").exists():
        return []
    data = json.loads((path / "sweep.json").read_text(encoding="utf-8"))
    return sorted({t["summary"].get("build") for t in data["tasks"]})


def cell(row: Optional[dict], key: str, scale: float = 1.0, unit: str = "", digits: int = 1) -> str:
    """'median [lo, hi]' of one figure of a row, '-' without it."""
    return median_cell(row.get(key) if row is not None else None, scale, digits, unit)


def paper_figure(paper: dict, scenario: str, mode: str, key: str) -> str:
    entry = paper.get(scenario, {}).get(mode, {})
    value = entry.get(key)
    if value is None:
        return "-"
    return f"{value * 100:.0f} %" if key == "success_rate" else f"{value}"


def table_one(root: Path) -> str:
    paper = load_config("paper")
    held = {**rows_of(root / "ball"), **rows_of(root / "bullseye"), **rows_of(root / "straw"),
            **rows_of(root / "hand"), **rows_of(root / "bullseye_kinect_only")}
    ideal = {**rows_of(root / "ideal_ball"), **rows_of(root / "ideal_table1")}
    lines = ["| scenario, mode | figure | paper | ours, paper's world (held-out builds) | ours, ideal world |",
             "|---|---|---|---|---|"]
    for scenario, mode in (("ball", "hybrid"), ("ball", "kinect_only"), ("bullseye", "hybrid"),
                           ("bullseye", "kinect_only"), ("straw", "hybrid"), ("hand", "hybrid"),
                           ("hand", "kinect_only")):
        h, i = held.get((scenario, mode)), ideal.get((scenario, mode))
        if h is None and i is None:
            continue
        lines.append(f"| {scenario}, {mode} | success | {paper_figure(paper, scenario, mode, 'success_rate')} | "
                     f"{cell(h, 'success_rate', 100, ' %', 0)} | {cell(i, 'success_rate', 100, ' %', 0)} |")
        lines.append(f"| | time to goal (s) | {paper_figure(paper, scenario, mode, 'median_time_to_goal_s')} | "
                     f"{cell(h, 'median_time_to_goal_s')} | {cell(i, 'median_time_to_goal_s')} |")
        lines.append(f"| | error (mm) | {paper_figure(paper, scenario, mode, 'median_error_mm')} | "
                     f"{cell(h, 'median_error_mm')} | {cell(i, 'median_error_mm')} |")
    return "\n".join(lines) + "\n"


def tracking(root: Path) -> str:
    held, ideal = rows_of(root / "tracking"), rows_of(root / "ideal_tracking")
    lines = ["| figure | paper | ours, paper's world | ours, ideal world |", "|---|---|---|---|"]
    for scenario, label, paper in (("tracking_etoh", "EtoH tracking, median (mm)", "38"),
                                   ("tracking_einh", "EinH tracking, median (mm)", "18 (~10 static)")):
        lines.append(f"| {label} | {paper} | {cell(held.get((scenario, 'hybrid')), 'median_error_mm')} | "
                     f"{cell(ideal.get((scenario, 'hybrid')), 'median_error_mm')} |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[list] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root")
    parser.add_argument("--json", help="also write the tables' rows here")
    parser.add_argument("--ros", default=None, help="folder of the ROS runs over builds (default: ROOT/ros_builds)")
    args = parser.parse_args(argv)
    root = Path(args.root)
    print(f"held-out builds: {builds_of(root / 'ball')}; ideal world: {builds_of(root / 'ideal_table1')}\n")
    print(table_one(root))
    print(tracking(root))
    print(ros_over_builds(root, Path(args.ros) if args.ros else root / "ros_builds"))
    if args.json:
        out = {name: {f"{k[0]}/{k[1]}": v for k, v in rows_of(root / name).items()}
               for name in ("ball", "bullseye", "bullseye_kinect_only", "straw", "hand", "tracking", "ideal_ball",
                             "ideal_table1", "ideal_tracking")}
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
    return 0



def ros_over_builds(root: Path, ros_dir: Path) -> str:
    """Table I's hybrid rows through ROS on every build run there (ros_dir/<scenario>_hybrid_b<N>_s1),
    beside the in-process sweep on the same builds: medians over the builds with their 95 %
    bootstrap intervals, and each build's gap in points."""
    from hybrid_vs.experiments.sweep import bootstrap_median
    lines = ["| scenario, hybrid | builds | success, ROS | success, in-process | gap per build (points) |",
             "|---|---|---|---|---|"]
    for scenario in ("ball", "bullseye", "straw", "hand"):
        ros, inproc = {}, {}
        for path in sorted(ros_dir.glob(f"{scenario}_hybrid_b*_s1/summary.json")):
            build = int(path.parent.name.split("_b")[-1].split("_")[0])
            mine = root / scenario / f"{scenario}_hybrid_b{build}_s1" / "summary.json"
            if mine.exists():
                ros[build] = json.loads(path.read_text(encoding="utf-8"))["success_rate"]
                inproc[build] = json.loads(mine.read_text(encoding="utf-8"))["success_rate"]
        if not ros:
            continue

        def fig(values):
            b = bootstrap_median([100.0 * v for v in values])
            return f"{b['median']:.0f} % [{b['ci95'][0]:.0f}, {b['ci95'][1]:.0f}]"
        builds = sorted(ros)
        gaps = ", ".join(f"{100.0 * (ros[b] - inproc[b]):+.0f}" for b in builds)
        lines.append(f"| {scenario} | {', '.join(map(str, builds))} | {fig([ros[b] for b in builds])} | "
                     f"{fig([inproc[b] for b in builds])} | {gaps} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
