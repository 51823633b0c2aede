"""The two runners side by side on held-out builds, from bench/held_out_runners.sh's results.

    python bench/held_out_tables.py results/held_out_runners [--json FILE]
    python bench/held_out_tables.py --pairs ROS_DIR:INPROCESS_DIR ... [--json FILE] [--labels A B]

Each run is a folder with trials.csv and summary.json. A trial of one runner and the trial of the
same index in the other start alike (same build, seed and set-up), so the runners' gap is
measured on the pairs: the difference of their success rates over all the pairs of a scenario,
with a 95 % bootstrap interval that resamples the pairs (fixed generator). Per build: each
runner's success, and the median time to goal over all its trials (a failure counts at the
timeout), and over the builds the median of each side's success and time to goal with the
sweep's 95 % bootstrap interval. Prints markdown tables.
"""
from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from hybrid_vs.experiments.sweep import bootstrap_median, median_cell

RESAMPLES = 2000
SCENARIOS = ("ball", "bullseye", "straw", "hand")


def read_run(folder: Path) -> Optional[dict]:
    """{"success": [0/1 per trial], "summary": summary.json} of one run, None if unfinished."""
    if not (folder / "summary.json").exists() or not (folder / "trials.csv").exists():
        return None
    with open(folder / "trials.csv", newline="", encoding="utf-8") as f:
        rows = sorted(csv.DictReader(f), key=lambda r: int(r["trial"]))
    return {"success": [int(r["success"]) for r in rows],
            "summary": json.loads((folder / "summary.json").read_text(encoding="utf-8"))}


def paired_gap(pairs: Sequence[tuple[int, int]], seed: int = 0) -> Optional[dict]:
    """ROS minus in-process success (points) over (ros, in-process) trial pairs, with the 2.5 and
    97.5 percentiles of the same difference over resampled pairs."""
    if not pairs:
        return None
    d = np.array([r - i for r, i in pairs], dtype=float)
    rng = np.random.default_rng(seed)
    means = d[rng.integers(0, d.size, (RESAMPLES, d.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    disagree = int(np.count_nonzero(d))
    return {"points": 100.0 * float(d.mean()), "ci95": [100.0 * float(lo), 100.0 * float(hi)],
            "pairs": int(d.size), "disagreeing_pairs": disagree}


def runs_of_root(root: Path) -> dict:
    """{scenario: [(build, ros run, in-process run)]} from held_out_runners.sh's layout."""
    out: dict = {}
    for scenario in SCENARIOS:
        for folder in sorted((root / "inprocess" / scenario).glob(f"{scenario}_hybrid_b*_s1")):
            build = int(folder.name.split("_b")[-1].split("_")[0])
            inproc = read_run(folder)
            ros = read_run(root / "ros" / f"{scenario}_b{build}")
            if inproc is not None and ros is not None:
                out.setdefault(scenario, []).append((build, ros, inproc))
    return out


def runs_of_pairs(specs: Sequence[str]) -> dict:
    out: dict = {}
    for spec in specs:
        ros_dir, _, inproc_dir = spec.partition(":")
        ros, inproc = read_run(Path(ros_dir)), read_run(Path(inproc_dir))
        if ros is None or inproc is None:
            sys.exit(f"held_out_tables: {spec}: a run is missing or unfinished")
        summary = inproc["summary"]
        label = f"{summary.get('build')}, seed {summary.get('seed')}"
        out.setdefault(summary["scenario"], []).append((label, ros, inproc))
    return out


def table(runs: dict, labels: Sequence[str] = ("ROS", "in-process")) -> tuple[str, dict]:
    a, b = labels
    lines = [f"| scenario, hybrid | build | success, {a} | success, {b} | gap (points) "
             f"| time to goal, {a} / {b} (s) |", "|---|---|---|---|---|---|"]
    figures: dict = {}
    for scenario, items in runs.items():
        pairs: list = []
        for build, ros, inproc in items:
            n = min(len(ros["success"]), len(inproc["success"]))
            pairs += list(zip(ros["success"][:n], inproc["success"][:n]))
            r, i = np.mean(ros["success"]), np.mean(inproc["success"])
            tr = ros["summary"].get("median_time_to_goal_s")
            ti = inproc["summary"].get("median_time_to_goal_s")
            times = f"{tr:.1f} / {ti:.1f}" if tr is not None and ti is not None else "-"
            gap_pts = 100 * (r - i)
            lines.append(f"| {scenario} | {build} | {100 * r:.1f} % | {100 * i:.1f} % | {gap_pts:+.1f} | {times} |")
        gap = paired_gap(pairs)
        ros_rate = 100.0 * float(np.mean([p[0] for p in pairs]))
        inproc_rate = 100.0 * float(np.mean([p[1] for p in pairs]))
        over_builds = [{key: bootstrap_median([run[side]["summary"].get(key) for run in items])
                        for key in ("success_rate", "median_time_to_goal_s")} for side in (1, 2)]
        figures[scenario] = {"ros_success_pct": ros_rate, "inprocess_success_pct": inproc_rate, "gap": gap,
                             "builds": [str(b) for b, _, _ in items],
                             "over_builds": {a: over_builds[0], b: over_builds[1]}}
        lines.append(f"| **{scenario}, all** | {len(items)} runs, {gap['pairs']} trials | {ros_rate:.1f} % | "
                     f"{inproc_rate:.1f} % | **{gap['points']:+.1f} [{gap['ci95'][0]:+.1f}, {gap['ci95'][1]:+.1f}]** | "
                     f"{gap['disagreeing_pairs']} trials end differently |")
        lines.append(f"| {scenario}, median over the builds [95 % CI] | {len(items)} runs | "
                     f"{median_cell(over_builds[0]['success_rate'], 100, unit=' %')} | "
                     f"{median_cell(over_builds[1]['success_rate'], 100, unit=' %')} | | "
                     f"{median_cell(over_builds[0]['median_time_to_goal_s'])} / "
                     f"{median_cell(over_builds[1]['median_time_to_goal_s'])} |")
    return "\n".join(lines), figures


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", nargs="?", default=None, help="bench/held_out_runners.sh's results folder")
    parser.add_argument("--pairs", nargs="+", default=[], metavar="ROS_DIR:INPROCESS_DIR")
    parser.add_argument("--json", default=None, help="also write the figures here")
    parser.add_argument("--labels", nargs=2, default=("ROS", "in-process"), metavar=("FIRST", "SECOND"),
                        help="the two runs' names in the table (default: ROS in-process)")
    args = parser.parse_args(argv)
    if (args.root is None) == (not args.pairs):
        parser.error("give either the results folder or --pairs")
    runs = runs_of_root(Path(args.root)) if args.root else runs_of_pairs(args.pairs)
    if not runs:
        print("held_out_tables: no finished pair of runs", file=sys.stderr)
        return 1
    text, figures = table(runs, args.labels)
    print(text)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
