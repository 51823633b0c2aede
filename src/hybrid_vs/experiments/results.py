"""Result files of an experiment: DIR/trials.csv (a row per trial, written as each trial ends)
and DIR/summary.json, both replaced atomically (a temporary file renamed over the old one)."""
from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

TRIAL_FIELDS = ["trial", "success", "time_to_goal_s", "iterations", "error_mm", "time_etoh_s", "time_einh_s",
                "switches", "detections", "note"]


@dataclass
class TrialResult:
    """One trial: success, time to goal (sim s), iterations, the scored error (mm, against the
    simulator's truth), time spent in each mode, mode switches, and detections used."""

    trial: int
    success: bool
    time_to_goal_s: Optional[float] = None
    iterations: Optional[int] = None
    error_mm: Optional[float] = None
    time_etoh_s: float = 0.0
    time_einh_s: float = 0.0
    switches: int = 0
    detections: int = 0
    note: str = ""
    error_samples_mm: list = field(default_factory=list, repr=False)
    history: list = field(default_factory=list, repr=False)  # (t s, distance m, mode, tip, estimate)


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder, then rename."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with tmp.open("w", encoding="utf-8") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    tmp.replace(path)


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def write_trials(path: Path, trials: Sequence[TrialResult]) -> None:
    """DIR/trials.csv with every trial so far."""
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(TRIAL_FIELDS)
    for t in trials:
        writer.writerow([_cell(getattr(t, k)) for k in TRIAL_FIELDS])
    write_atomic(path, buf.getvalue())


def _median(values) -> Optional[float]:
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.median(vals)) if vals else None


def summarise(scenario: str, mode: str, runner: str, seed: int, trials: Sequence[TrialResult], sim_time_s: float,
              wall_time_s: float, extra: Optional[dict] = None) -> dict:
    """The summary.json dict (CONTRACT.md): success rate and medians over the trials.

    ``median_error_mm`` is over every error sample when trials carry samples (tracking), else
    over the trials' errors; time to goal and iterations are over successful trials."""
    samples = [s for t in trials for s in t.error_samples_mm]
    ok = [t for t in trials if t.success]
    out = {
        "scenario": scenario, "mode": mode, "runner": runner, "trials": len(trials), "seed": seed,
        "success_rate": (len(ok) / len(trials)) if trials else None,
        "median_time_to_goal_s": _median(t.time_to_goal_s for t in ok),
        "median_iterations": _median(t.iterations for t in ok),
        "median_error_mm": _median(samples) if samples else _median(t.error_mm for t in trials),
        "sim_time_s": sim_time_s, "wall_time_s": wall_time_s,
    }
    if extra:
        out.update(extra)
    return out


def write_summary(path: Path, summary: dict) -> None:
    write_atomic(path, json.dumps(summary, indent=2, sort_keys=False) + "\n")
