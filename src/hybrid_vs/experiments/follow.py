"""The follow experiment (beyond the paper), in-process: servoing to a target that never stops.

Before each run the demonstrator carries the ball to the path's start (over ``lead_in_s``)
and holds it there until the servo has caught it (the Master in EinH, for ``CAUGHT_S``; at most
``CATCH_TIMEOUT_S``). Then it carries the ball without pause round the path (a circle or a
figure eight, config/scenarios.yaml ``follow``) at the run's speed for ``duration_s``
(:class:`~hybrid_vs.sim.demonstrator.PathDemonstrator`); the servo follows it with the chosen
controller. The score is the true tip's distance from the goal point (the scenario's
goal, 3 cm off the ball's surface on the tool axis a*) at the ball's true position, sampled at
``SAMPLE_HZ`` after the first ``warmup_s`` of each run:

- ``rms_mm`` and ``p95_mm``: its RMS and 95th percentile;
- ``lag_s``: the delay that best explains it, the shift of the goal's path (0 to ``MAX_LAG_S``)
  that brings it nearest the tip's path.

The summary pools the runs of one speed (``speeds``: each speed's figures) and, when one speed
ran, carries its figures at the top level.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from hybrid_vs.calibration.io import Calibration
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.master import EINH
from hybrid_vs.sim.demonstrator import PathDemonstrator
from hybrid_vs.sim.simulation import Simulation

SAMPLE_HZ = 50.0     # score samples per second (sim)
CAUGHT_S = 1.0       # the servo has caught the ball at rest once in EinH this long (s)
CATCH_TIMEOUT_S = 20.0
MAX_LAG_S = 1.0      # the largest delay lag_s looks for (s)
LAG_STEP_S = 0.01


@dataclass
class FollowRun:
    """One path at one speed: the scores (mm, s), the share of the scored time in EinH and on
    the velocity servo, the controller switches and the commands the arm refused."""

    path: str
    speed_mps: float
    rms_mm: float
    p95_mm: float
    lag_s: float
    samples: int
    einh_fraction: float
    velocity_fraction: float
    switches: int
    refused: int
    caught: bool = True            # the servo had caught the ball at rest before it moved
    errors_mm: Optional[list] = None
    max_tip_speed_mps: float = 0.0  # the true tip's fastest between two samples (m/s)


def lag_of(times: np.ndarray, tip: np.ndarray, goal: np.ndarray) -> float:
    """The delay (s, 0..MAX_LAG_S) that minimises the RMS distance between tip(t) and goal(t - lag)."""
    best, best_rms = 0.0, math.inf
    for lag in np.arange(0.0, MAX_LAG_S + 1e-9, LAG_STEP_S):
        shifted = times - lag
        keep = shifted >= times[0]
        if keep.sum() < 10:
            break
        g = np.stack([np.interp(shifted[keep], times, goal[:, k]) for k in range(3)], axis=1)
        rms = float(np.sqrt(np.mean(np.sum((tip[keep] - g) ** 2, axis=1))))
        if rms < best_rms:
            best, best_rms = float(lag), rms
    return best


def carry_and_catch(loop: ServoLoop, spec: dict, speed: float, lead_in_s: float) -> tuple[PathDemonstrator, bool]:
    """Give the simulation a demonstrator for the path ``spec`` at ``speed`` (m/s), carry the
    ball onto its start over ``lead_in_s`` and hold it there until the servo has caught it (the
    Master in EinH for ``CAUGHT_S``; at most ``CATCH_TIMEOUT_S``), then start it round the path.
    Returns (the demonstrator, whether the servo caught the ball)."""
    sim = loop.sim
    demo = PathDemonstrator(str(spec["kind"]), np.asarray(spec["centre"], dtype=float), float(spec["width_m"]),
                            float(spec["height_m"]), speed, lead_from_s=sim.time,
                            from_position=sim.demonstrator.position(sim.time), lead_in_s=lead_in_s)
    sim.demonstrator = demo
    in_einh_since, give_up = None, demo.at_start_s + CATCH_TIMEOUT_S
    while sim.time < give_up:
        loop.step()
        if loop.mode != EINH or sim.time < demo.at_start_s:
            in_einh_since = None
        elif in_einh_since is None:
            in_einh_since = sim.time
        elif sim.time - in_einh_since >= CAUGHT_S:
            break
    demo.start(sim.time)
    return demo, in_einh_since is not None and sim.time - in_einh_since >= CAUGHT_S


def _run_one(loop: ServoLoop, path: str, spec: dict, speed: float, duration_s: float, warmup_s: float,
             lead_in_s: float) -> FollowRun:
    sim = loop.sim
    demo, caught = carry_and_catch(loop, spec, speed, lead_in_s)
    assert demo.start_s is not None
    score_from, end = demo.start_s + warmup_s, demo.start_s + duration_s
    switches0, refused0 = loop.handover.switches, len(loop.refused)
    times, tips, goals = [], [], []
    einh = velocity = 0
    next_sample = score_from
    while sim.time < end - 1e-9:
        loop.step()
        if sim.time + 1e-9 < next_sample:
            continue
        next_sample += 1.0 / SAMPLE_HZ
        tip = sim.true_tip_position()
        ball = sim.world.prop_pose(sim.target)[:3, 3]
        axis_now = sim.tip_solver.fk(sim.controller.q)[:3, 2]
        axis = loop.scheduler.planner.axis_for(tip, ball, axis_now)
        times.append(sim.time)
        tips.append(tip)
        goals.append(loop.config.goal.touch_point(ball, axis))
        einh += int(loop.mode == EINH)
        velocity += int(loop.handover.phase != "segmented")
    t, tip_a, goal_a = np.asarray(times), np.asarray(tips), np.asarray(goals)
    err = 1000.0 * np.linalg.norm(tip_a - goal_a, axis=1)
    n = len(err)
    speeds = np.linalg.norm(np.diff(tip_a, axis=0), axis=1) / np.diff(t) if n > 1 else np.zeros(1)
    return FollowRun(path, speed, float(np.sqrt(np.mean(err ** 2))), float(np.percentile(err, 95)),
                     lag_of(t, tip_a, goal_a), n, einh / n, velocity / n,
                     loop.handover.switches - switches0, len(loop.refused) - refused0, caught,
                     err.round(2).tolist(), float(np.max(speeds)))


def run_one_path(loop: ServoLoop, path: str, speed_mps: float, duration_s: float) -> FollowRun:
    """One of the scenario's paths at ``speed_mps`` for ``duration_s`` (s, after the catch), on
    ``loop`` as it is; the scenario's warm-up and lead-in."""
    scen = loop.sim.scenario
    return _run_one(loop, path, scen["paths"][path], speed_mps, duration_s, min(float(scen["warmup_s"]), duration_s),
                    float(scen["lead_in_s"]))


def run_follow(sim: Simulation, mode: str = "hybrid", controller: Optional[str] = None,
               calibration: Optional[Calibration] = None, speeds: Optional[Sequence[float]] = None,
               paths: Optional[Sequence[str]] = None,
               progress: Optional[Callable[[list], None]] = None) -> list[FollowRun]:
    """Each of ``paths`` (default: the scenario's) at each of ``speeds`` (m/s; default the
    scenario's ``speeds_mps``), one after the other; their results."""
    scen = sim.scenario
    speeds = [float(s) for s in (scen["speeds_mps"] if speeds is None else speeds)]
    paths = list(scen["paths"] if paths is None else paths)
    for name in paths:
        if name not in scen["paths"]:
            raise ValueError(f"path {name!r} is not one of {', '.join(scen['paths'])}")
    for speed in speeds:
        if not 0.0 < speed <= sim.limits.tcp_speed_limit:
            raise ValueError(f"speed {speed} m/s: must be in (0, tcp_speed_limit {sim.limits.tcp_speed_limit}]")
    loop = ServoLoop(sim, mode, pipeline=PerceptionPipeline(sim, calibration) if calibration is not None else None,
                     controller=controller)
    runs: list[FollowRun] = []
    for speed in speeds:
        for name in paths:
            runs.append(_run_one(loop, name, scen["paths"][name], speed, float(scen["duration_s"]),
                                 float(scen["warmup_s"]), float(scen["lead_in_s"])))
            if progress:
                progress(runs)
    return runs


def summarise_follow(runs: Sequence[FollowRun], controller: str, mode: str, seed: int, extra: dict) -> dict:
    """summary.json of a follow run: each run, each speed pooled over its paths, and the
    figures at the top level when one speed ran."""
    by_speed: dict[float, list[FollowRun]] = {}
    for run in runs:
        by_speed.setdefault(run.speed_mps, []).append(run)
    speeds = []
    for speed, group in sorted(by_speed.items()):
        err = np.concatenate([np.asarray(r.errors_mm) for r in group])
        speeds.append({"speed_mps": speed, "rms_mm": float(np.sqrt(np.mean(err ** 2))),
                       "p95_mm": float(np.percentile(err, 95)),
                       "lag_s": float(np.median([r.lag_s for r in group])), "paths": [r.path for r in group],
                       "max_tip_speed_mps": float(max(r.max_tip_speed_mps for r in group))})
    summary = {"scenario": "follow", "runner": "inprocess", "controller": controller, "mode": mode, "seed": seed,
               "speeds": speeds,
               "runs": [{k: v for k, v in asdict(r).items() if k != "errors_mm"} for r in runs], **extra}
    if len(speeds) == 1:
        summary.update({k: speeds[0][k] for k in ("speed_mps", "rms_mm", "p95_mm", "lag_s")})
    return summary
