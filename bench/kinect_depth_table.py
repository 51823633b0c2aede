"""The Kinect depth correction's held-out table: per build, and over the builds (the median with
its 95 % bootstrap interval), from DIR/<scenario>/<method>/build<N>/ (summary.json, trials.csv),
as bench/kinect_depth.sh writes them. Prints JSON.

    python bench/kinect_depth_table.py results/kinect_depth
"""
from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

from hybrid_vs.experiments.sweep import bootstrap_median


def build_row(build_dir: Path) -> dict:
    summary = json.loads((build_dir / "summary.json").read_text())
    if summary["scenario"] == "ball":
        return {"success_rate": summary["success_rate"]}
    row = {"median_error_mm": summary["median_error_mm"]}
    if summary.get("median_error_mm_before") is not None:
        row["median_error_mm_before"] = summary["median_error_mm_before"]
    with (build_dir / "trials.csv").open() as f:   # the worst trial (for the corners: the worst hold)
        row["worst_trial_mm"] = max(float(r["error_mm"]) for r in csv.DictReader(f) if r["error_mm"])
    return row


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "results/kinect_depth")
    out: dict = {}
    for summary in sorted(root.glob("*/*/build*/summary.json")):
        build_dir = summary.parent
        out.setdefault(f"{build_dir.parent.parent.name}/{build_dir.parent.name}", {})[build_dir.name] = \
            build_row(build_dir)
    for name, builds in out.items():
        keys = next(iter(builds.values())).keys()
        out[name] = {"builds": builds, **{k: bootstrap_median([b[k] for b in builds.values()]) for k in keys}}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
