"""The error budget of the tracking experiments, from the sweeps of bench/paper_world.sh.

    python -m hybrid_vs.experiments.budget results/paper_world

reads DIR/tracking (every source on), DIR/budget/off_<source> (that source off) and
DIR/ideal_tracking (all off), and writes DIR/budget.json and DIR/budget.md: for tracking_etoh
and tracking_einh, the median error (mm) with every source on, with each source off in turn
(and how much that takes away), and in the ideal world. Rows are for the builds the sweeps
name; a sweep that is missing is left out, and said so.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

SCENARIOS = ("tracking_etoh", "tracking_einh")


def _medians(sweep_dir: Path, builds: Optional[set] = None) -> dict[str, Optional[float]]:
    """{scenario: median over its tasks' median_error_mm} of one sweep's sweep.json."""
    path = sweep_dir / "sweep.json"
    if not path.exists():
        return {}
    tasks = json.loads(path.read_text(encoding="utf-8"))["tasks"]
    out: dict[str, Optional[float]] = {}
    for scenario in SCENARIOS:
        values = [t["summary"].get("median_error_mm") for t in tasks if t["scenario"] == scenario
                  and (builds is None or t["summary"].get("build") in builds)]
        values = [v for v in values if v is not None]
        out[scenario] = float(np.median(values)) if values else None
    return out


def budget(root: Path, builds: Sequence[int] = (21,), on: str = "tracking", off_root: str = "budget",
           ideal: str = "ideal_tracking") -> dict:
    """The budget's rows (see the module docstring); ``on``, ``off_root`` and ``ideal`` name the
    sweeps' folders under ``root``."""
    keep = set(builds)
    rows = [{"row": "every source on", **_medians(root / on, keep)}]
    off_dirs = sorted((root / off_root).glob("off_*")) if (root / off_root).exists() else []
    for d in off_dirs:
        rows.append({"row": f"{d.name[4:]} off", **_medians(d, keep)})
    rows.append({"row": "ideal world (all off)", **_medians(root / ideal, keep)})
    on = rows[0]
    for r in rows[1:]:
        for s in SCENARIOS:
            r[f"{s}_change_mm"] = (None if r.get(s) is None or on.get(s) is None else r[s] - on[s])
    return {"builds": sorted(keep), "rows": rows}


def markdown(result: dict) -> str:
    def mm(v: Optional[float]) -> str:
        return "-" if v is None else f"{v:.1f}"

    def change(v: Optional[float]) -> str:
        return "" if v is None else f" ({v:+.1f})"

    builds = ", ".join(map(str, result["builds"]))
    lines = [f"| median error, builds {builds} | EtoH tracking (mm) | EinH tracking (mm) |",
             "|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['row']} | {mm(r.get('tracking_etoh'))}{change(r.get('tracking_etoh_change_mm'))} | "
                     f"{mm(r.get('tracking_einh'))}{change(r.get('tracking_einh_change_mm'))} |")
    return "\n".join(lines) + "\n"


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.experiments.budget", description=__doc__.splitlines()[0])
    parser.add_argument("root", help="the results folder of bench/paper_world.sh")
    parser.add_argument("--builds", nargs="+", type=int, default=[21])
    parser.add_argument("--on", default="tracking", help="the every-source-on sweep's folder under ROOT")
    parser.add_argument("--off-root", default="budget", help="the folder under ROOT of the off_<source> sweeps")
    parser.add_argument("--ideal", default="ideal_tracking", help="the ideal world's sweep's folder under ROOT")
    args = parser.parse_args(argv)
    root = Path(args.root)
    if not (root / args.on / "sweep.json").exists():
        parser.error(f"{root / args.on}/sweep.json: not found (run bench/paper_world.sh first)")
    result = budget(root, args.builds, args.on, args.off_root, args.ideal)
    (root / "budget.json").write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    (root / "budget.md").write_text(markdown(result), encoding="utf-8")
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
