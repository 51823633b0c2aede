"""How fast the tip meets the ball in the ball scenario's trials (a development check, not a test).

    python bench/ball_contact_speed.py --build B [--trials N] [--json FILE]

The ball scenario with the hybrid controller, in-process, seed 1, on a build's calibration. For
each trial (its servoing starts as the demonstrator comes to rest at the waypoint): its outcome,
the tip's speed toward the ball's centre when it first comes within 0.5 mm of the surface (mm/s;
the truth), how long the velocity servo's predictor still saw the ball move (s), and the largest
push. A push over the scenario's 5 mm
follows a contact at speed: the arm lags its command, so what the servo asks near the ball is
not what the tip does there. Reads the truth: for development builds only.
"""
from __future__ import annotations

import sys

import numpy as np
from dev_trials import dev_build_args, emit, run_dev_trials

from hybrid_vs.config import load_config

CONTACT_M = 0.0005      # within this of the surface: contact


def trace(build: int, trials: int) -> tuple[list, list, list]:
    """(the trials' results, each trial's servoing (start s, end s), per step (t, tip m, ball m,
    the predictor sees motion, push m))."""
    samples: list = []
    spans: list = []

    def hook(sim, loop, backend) -> None:
        step = loop.step

        def recorded():
            out = step()
            selection = loop.continuous._selection
            moving = selection is not None and loop.continuous.predictors[selection[0]].moving_velocity() is not None
            samples.append((sim.time, sim.true_tip_position(), sim.world.prop_pose(sim.target)[:3, 3].copy(),
                            moving, sim.push_m))
            return out

        loop.step = recorded
        servo = backend.servo

        def timed(trial: int):
            start = sim.time
            result = servo(trial)
            spans.append((start, sim.time))
            return result

        backend.servo = timed

    results = run_dev_trials(build, "ball", "hybrid", trials, hook)
    return results, spans, samples


def contact(samples: list, start_s: float, end_s: float, radius_m: float) -> dict:
    """Over one trial's servoing, from where the demonstrator brings the ball to rest at its
    waypoint (the scenario resets its push count there; the servo follows the carry before):
    how long the predictor still saw the ball move (s), the first contact's closing speed (mm/s)
    and when it came (s after the rest), and the largest push (mm)."""
    rows = [s for s in samples if start_s <= s[0] <= end_s]
    t = np.array([s[0] for s in rows])
    tip = np.array([s[1] for s in rows])
    ball = np.array([s[2] for s in rows])
    moving = np.array([s[3] for s in rows])
    push = np.array([s[4] for s in rows])
    resets = np.nonzero(push[1:] < push[:-1] - 1e-9)[0]
    r = int(resets[-1]) + 1 if resets.size else 0
    out: dict = {"push_mm": round(1e3 * float(push[r:].max()), 1)}
    still = np.nonzero(~moving[r:])[0]
    out["predictor_lag_s"] = round(float(t[r + int(still[0])] - t[r]), 2) if still.size else None
    gap = np.linalg.norm(tip - ball, axis=1) - radius_m
    new_contact = np.nonzero((gap[r + 1:] < CONTACT_M) & (gap[r:-1] >= CONTACT_M))[0]
    if new_contact.size:
        i = r + 1 + int(new_contact[0])
        normal = (ball[i] - tip[i]) / np.linalg.norm(ball[i] - tip[i])
        out["contact_s"] = round(float(t[i] - t[r]), 2)
        out["closing_mm_s"] = round(1e3 * float((tip[i] - tip[i - 1]) @ normal) / float(t[i] - t[i - 1]), 1)
    return out


def main(argv: list[str] | None = None) -> int:
    args = dev_build_args(__doc__.splitlines()[0], 12, argv)
    results, spans, samples = trace(args.build, args.trials)
    radius = float(load_config("replanner")["goals"]["ball"]["radius_m"])
    out: dict = {"build": args.build, "trials": []}
    for result, (start, end) in zip(results, spans):
        out["trials"].append({"trial": result.trial, "success": bool(result.success), "note": result.note,
                              "error_mm": round(result.error_mm, 2), **contact(samples, start, end, radius)})
    speeds = [r["closing_mm_s"] for r in out["trials"] if "closing_mm_s" in r]
    out["median_closing_mm_s"] = round(float(np.median(speeds)), 1) if speeds else None
    emit(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
