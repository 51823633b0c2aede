"""The README's tables of the continuous servo, from bench/beyond_paper.sh's sweeps.

    python bench/beyond_paper_tables.py results/beyond_paper

Prints, as markdown: the ball with both controllers, and the follow experiment per speed with
both controllers, each figure the median over the builds with its 95 % bootstrap interval
(hybrid_vs.experiments.sweep). A sweep that is missing is shown as "-".
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional

from hybrid_vs.experiments.sweep import median_cell

CONTROLLERS = ("segmented", "hybrid")


def sweep_rows(path: Path) -> list[dict]:
    """The rows of one sweep.json ([] if it is missing)."""
    if not (path / "sweep.json").exists():
        return []
    return json.loads((path / "sweep.json").read_text(encoding="utf-8"))["rows"]


def cell(row: Optional[dict], key: str, scale: float = 1.0, digits: int = 1, unit: str = "") -> str:
    """'median [lo, hi]' of one figure of a row (the unit after the median), '-' without it."""
    return median_cell(row.get(key) if row is not None else None, scale, digits, unit)


def ball_table(rows: list[dict]) -> str:
    by = {r.get("controller"): r for r in rows if r["scenario"] == "ball"}
    builds = sorted({b for r in by.values() for b in r["builds"]})
    out = [f"ball, hybrid mode, builds {', '.join(map(str, builds)) or '-'}", "",
           "| figure | paper | segmented | hybrid |", "|---|---|---|---|"]
    for label, key, scale, digits, unit, paper in (
            ("success", "success_rate", 100.0, 0, " %", "95 %"),
            ("time to goal (s)", "median_time_to_goal_s", 1.0, 1, "", "9.0"),
            ("error (mm)", "median_error_mm", 1.0, 1, "", "-")):
        out.append(f"| {label} | {paper} | " + " | ".join(cell(by.get(c), key, scale, digits, unit)
                                                          for c in CONTROLLERS) + " |")
    return "\n".join(out)


def follow_table(rows: list[dict]) -> str:
    by = {(r.get("controller"), r.get("speed_mps")): r for r in rows if r["scenario"] == "follow"}
    speeds = sorted({s for _, s in by if s is not None})
    builds = sorted({b for r in by.values() for b in r["builds"]})
    out = [f"follow, builds {', '.join(map(str, builds)) or '-'}", "",
           "| speed | RMS (mm), segmented | RMS (mm), hybrid | p95 (mm), segmented | p95 (mm), hybrid "
           "| lag (s), hybrid | builds |",
           "|---|---|---|---|---|---|---|"]
    for speed in speeds:
        seg, hyb = by.get(("segmented", speed)), by.get(("hybrid", speed))
        runs = sorted({b for r in (seg, hyb) if r for b in r["builds"]})
        out.append(f"| {speed * 100:.0f} cm/s | {cell(seg, 'rms_mm')} | {cell(hyb, 'rms_mm')} | "
                   f"{cell(seg, 'p95_mm')} | {cell(hyb, 'p95_mm')} | {cell(hyb, 'lag_s', digits=2)} | "
                   f"{', '.join(map(str, runs))} |")
    return "\n".join(out)


def main(argv: Optional[list] = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", help="bench/beyond_paper.sh's folder (results/beyond_paper)")
    args = parser.parse_args(argv)
    root = Path(args.root)
    if not root.is_dir():
        parser.error(f"{root}: no such folder")
    follow = [r for sub in sorted(root.glob("follow*")) for r in sweep_rows(sub)]
    print(ball_table(sweep_rows(root / "ball")))
    print()
    print(follow_table(follow))
    return 0


if __name__ == "__main__":
    sys.exit(main())
