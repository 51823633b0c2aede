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


def read_trials(path: Path) -> list[TrialResult]:
    """The trials of a DIR/trials.csv written by :func:`write_trials` (ValueError if malformed)."""
    with Path(path).open(encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    trials = []
    for i, row in enumerate(rows):
        if set(TRIAL_FIELDS) - set(row):
            raise ValueError(f"{path}: row {i + 1} lacks {sorted(set(TRIAL_FIELDS) - set(row))}")

        def num(key, kind=float, row=row):
            return kind(float(row[key])) if row[key] != "" else None
        trials.append(TrialResult(int(row["trial"]), row["success"] == "1", num("time_to_goal_s"),
                                  num("iterations", int), num("error_mm"), num("time_etoh_s") or 0.0,
                                  num("time_einh_s") or 0.0, num("switches", int) or 0,
                                  num("detections", int) or 0, row["note"]))
        if trials[-1].trial != i:
            raise ValueError(f"{path}: row {i + 1} is trial {trials[-1].trial}, expected {i}")
    return trials


def resume_trials(out: Path, run: dict) -> list[TrialResult]:
    """The finished trials of an interrupted run in ``out`` to resume ([] if none).

    ``run`` (scenario, mode, seed, ...) is written to DIR/run.json; an existing run.json must
    hold the same (the number of trials may grow), or ValueError says what differs."""
    manifest, trials_csv = Path(out) / "run.json", Path(out) / "trials.csv"
    existed = manifest.exists()
    if existed:
        before = json.loads(manifest.read_text())
        differ = {k: (before.get(k), v) for k, v in run.items() if k != "trials" and before.get(k) != v}
        if differ:
            raise ValueError(f"{out} holds another run (was, now): {differ}")
    write_atomic(manifest, json.dumps(run, indent=2) + "\n")
    return read_trials(trials_csv) if existed and trials_csv.exists() else []


def _median(values) -> Optional[float]:
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.median(vals)) if vals else None


def summarise(scenario: str, mode: str, runner: str, seed: int, trials: Sequence[TrialResult], sim_time_s: float,
              wall_time_s: float, extra: Optional[dict] = None, timeout_s: Optional[float] = None) -> dict:
    """The summary.json dict (CONTRACT.md): success rate and medians over the trials.

    ``median_error_mm`` is over every error sample when trials carry samples (tracking), else
    over the trials' errors. With the trials' ``timeout_s`` (the servoing experiments), time to
    goal and iterations are medians over all trials, as the paper scores them: a failed trial
    counts at the timeout (and with the segments it had sent by its end); the medians over the
    successful trials alone stand beside them as ``median_time_to_goal_s_successes`` and
    ``median_iterations_successes``. Without it (tracking), both are over the successful trials."""
    samples = [s for t in trials for s in t.error_samples_mm]
    ok = [t for t in trials if t.success]
    times_ok = _median(t.time_to_goal_s for t in ok)
    iterations_ok = _median(t.iterations for t in ok)
    out = {
        "scenario": scenario, "mode": mode, "runner": runner, "trials": len(trials), "seed": seed,
        "success_rate": (len(ok) / len(trials)) if trials else None,
        "median_time_to_goal_s": times_ok,
        "median_iterations": iterations_ok,
        "median_error_mm": _median(samples) if samples else _median(t.error_mm for t in trials),
        "sim_time_s": sim_time_s, "wall_time_s": wall_time_s,
    }
    if timeout_s is not None:
        out["median_time_to_goal_s"] = _median(t.time_to_goal_s if t.success else timeout_s for t in trials)
        out["median_iterations"] = _median(t.iterations for t in trials)
        out["median_time_to_goal_s_successes"] = times_ok
        out["median_iterations_successes"] = iterations_ok
        out["trial_timeout_s"] = float(timeout_s)
    if extra:
        out.update(extra)
    return out


def write_summary(path: Path, summary: dict) -> None:
    write_atomic(path, json.dumps(summary, indent=2, sort_keys=False) + "\n")
