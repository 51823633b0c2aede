"""Where the tip comes to rest against the ball, and why (a development check, not a test).

    python bench/ball_rest.py --build B [--controller hybrid|segmented] [--trials N] [--json FILE]

The ball scenario, in-process, seed 1, on a build's calibration. For each trial, where the tip
ends, split along the tool axis (mm; positive: the tip short of, or the estimate in front of,
the ball's surface):

- ``short_mm``: the true tip's distance outside the true surface (the scoring's: a trial ending
  more than 5 mm off it fails; negative inside);
- ``seen_in_front_mm``: the wrist stereo's last estimate of the ball in front of the true ball
  (perception: the stereo, its hand-eye, the arm's pose when it was taken);
- ``rest_in_front_mm``: the tip, as the servo knows it (the nominal kinematics on the measured
  joints), outside the surface of that estimate (control: where the servo chose to stop);
- ``tip_in_front_mm``: the true tip behind where the servo knows it, along the axis (the arm's
  kinematics).

The three add up to ``short_mm`` where the tip meets the ball head on. Beside them: the largest
push (mm) and whether the velocity servo ended inside its deadband.

Reads the truth: for development builds only.
"""
from __future__ import annotations

import sys
from typing import Optional

import numpy as np
from dev_trials import dev_build_args, emit, run_dev_rests


def rests(build: int, controller: str, trials: int) -> list[dict]:
    """Per trial: its outcome and where its tip ended, split as the module says."""

    def row_for(sim, loop, backend, trial: int, seen: Optional[np.ndarray]) -> dict:
        radius_m = loop.config.goal.radius_m
        ball = backend.stage.truth()
        true_tip = sim.true_tip_position()
        row = {"trial": trial, "short_mm": round(1e3 * (float(np.linalg.norm(true_tip - ball)) - radius_m), 2),
               "push_mm": round(1e3 * sim.push_m, 2),
               "in_deadband": bool(loop.continuous.velocity_servo.in_deadband)}
        if loop.inputs.q is None:
            return row
        pose = sim.tip_solver.fk(loop.inputs.q)
        believed, axis = pose[:3, 3], pose[:3, 2]
        row["tip_in_front_mm"] = round(1e3 * float((believed - true_tip) @ axis), 2)
        if seen is not None:
            row["seen_in_front_mm"] = round(1e3 * float((ball - seen) @ axis), 2)
            row["rest_in_front_mm"] = round(1e3 * (float(np.linalg.norm(seen - believed)) - radius_m), 2)
        return row

    return run_dev_rests(build, "ball", controller, trials, row_for)


def main(argv: list[str] | None = None) -> int:
    args = dev_build_args(__doc__.splitlines()[0], 22, argv,
                          lambda parser: parser.add_argument("--controller", choices=("hybrid", "segmented"),
                                                             default="hybrid"))
    rows = rests(args.build, args.controller, args.trials)
    out: dict = {"build": args.build, "controller": args.controller,
                 "successes": sum(r["success"] for r in rows), "trials": rows}
    for key in ("short_mm", "seen_in_front_mm", "rest_in_front_mm", "tip_in_front_mm"):
        values = [r[key] for r in rows if key in r]
        out[f"median_{key}"] = round(float(np.median(values)), 2) if values else None
        out[f"spread_{key}"] = round(float(np.std(values)), 2) if values else None
    times = [r["time_to_goal_s"] for r in rows if r["time_to_goal_s"] is not None]
    out["median_time_to_goal_s_converged"] = round(float(np.median(times)), 2) if times else None
    emit(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
