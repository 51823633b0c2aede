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

Both runners go through the same runs (:func:`hybrid_vs.sim.staging.follow_plan`), catch the ball by the same rule
(:class:`Catch`) and score alike (:func:`score_run`): this loop in-process, scripts/follow_runner
through ROS (the bridge's :class:`hybrid_vs.sim.staging.FollowStage` carries the ball).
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
from hybrid_vs.planning.eq1 import GoalParams
from hybrid_vs.planning.replanner import ScenarioGoal, goal_axis
from hybrid_vs.sim.demonstrator import PathDemonstrator
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import follow_plan, path_demonstrator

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
    refused: Optional[int]         # None: not counted (through ROS)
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


class Catch:
    """Whether the servo has caught the ball held at the path's start: the Master in EinH for
    ``CAUGHT_S`` once the ball is there (from ``at_start_s``), given up ``CATCH_TIMEOUT_S`` after."""

    def __init__(self, at_start_s: float) -> None:
        self.at_start_s = float(at_start_s)
        self.give_up_s = self.at_start_s + CATCH_TIMEOUT_S
        self._in_einh_since: Optional[float] = None
        self.caught = False

    def update(self, now_s: float, mode: str) -> bool:
        """The Master's ``mode`` at ``now_s`` (s); whether the wait is over (caught or given up)."""
        if mode != EINH or now_s < self.at_start_s:
            self._in_einh_since = None
        elif self._in_einh_since is None:
            self._in_einh_since = now_s
        elif now_s - self._in_einh_since >= CAUGHT_S:
            self.caught = True
        return self.caught or now_s >= self.give_up_s


def goal_point(goal: ScenarioGoal, eq1: GoalParams, tip: np.ndarray, ball: np.ndarray,
               axis_now: np.ndarray) -> np.ndarray:
    """The scored goal point (m, world): the scenario's goal at the ball (m, world) on eq. 1's
    tool axis from the tip (m, world; ``axis_now``, the tool's axis, where the ball is under it)."""
    return goal.touch_point(ball, goal_axis(goal, eq1, tip, ball, axis_now))


def score_run(path: str, speed_mps: float, times: np.ndarray, tips: np.ndarray, goals: np.ndarray,
              einh: np.ndarray, velocity: np.ndarray, switches: int, refused: Optional[int], caught: bool) -> FollowRun:
    """The run's figures from its samples: times (s), the true tip and the goal point of the true
    ball (N, 3; m, world), and per sample whether the Master was in EinH and the velocity servo
    had the arm."""
    t, tip_a, goal_a = np.asarray(times, dtype=float), np.asarray(tips, dtype=float), np.asarray(goals, dtype=float)
    err = 1000.0 * np.linalg.norm(tip_a - goal_a, axis=1)
    n = len(err)
    speeds = np.linalg.norm(np.diff(tip_a, axis=0), axis=1) / np.diff(t) if n > 1 else np.zeros(1)
    return FollowRun(path, speed_mps, float(np.sqrt(np.mean(err ** 2))), float(np.percentile(err, 95)),
                     lag_of(t, tip_a, goal_a), n, float(np.mean(einh)), float(np.mean(velocity)),
                     switches, refused, caught, err.round(2).tolist(), float(np.max(speeds)))


def carry_and_catch(loop: ServoLoop, spec: dict, speed: float, lead_in_s: float) -> tuple[PathDemonstrator, bool]:
    """Give the simulation a demonstrator for the path ``spec`` at ``speed`` (m/s), carry the
    ball onto its start over ``lead_in_s`` and hold it there until the servo has caught it (the
    Master in EinH for ``CAUGHT_S``; at most ``CATCH_TIMEOUT_S``), then start it round the path.
    Returns (the demonstrator, whether the servo caught the ball)."""
    sim = loop.sim
    demo = path_demonstrator(sim, spec, speed, lead_in_s)
    catch = Catch(demo.at_start_s)
    while True:
        loop.step()
        if catch.update(sim.time, loop.mode):
            break
    demo.start(sim.time)
    return demo, catch.caught


def _run_one(loop: ServoLoop, path: str, spec: dict, speed: float, duration_s: float, warmup_s: float,
             lead_in_s: float) -> FollowRun:
    sim = loop.sim
    demo, caught = carry_and_catch(loop, spec, speed, lead_in_s)
    assert demo.start_s is not None
    score_from, end = demo.start_s + warmup_s, demo.start_s + duration_s
    switches0, refused0 = loop.handover.switches, len(loop.refused)
    times, tips, goals, einh_flags, velocity_flags = [], [], [], [], []
    next_sample = score_from
    while sim.time < end - 1e-9:
        loop.step()
        if sim.time + 1e-9 < next_sample:
            continue
        next_sample += 1.0 / SAMPLE_HZ
        tip = sim.true_tip_position()
        ball = sim.world.prop_pose(sim.target)[:3, 3]
        axis_now = sim.tip_solver.fk(sim.controller.q)[:3, 2]
        times.append(sim.time)
        tips.append(tip)
        goals.append(goal_point(loop.config.goal, loop.config.eq1, tip, ball, axis_now))
        einh_flags.append(loop.mode == EINH)
        velocity_flags.append(loop.handover.phase != "segmented")
    return score_run(path, speed, np.asarray(times), np.asarray(tips), np.asarray(goals), np.asarray(einh_flags),
                     np.asarray(velocity_flags), loop.handover.switches - switches0, len(loop.refused) - refused0,
                     caught)


def run_one_path(loop: ServoLoop, path: str, speed_mps: float, duration_s: float) -> FollowRun:
    """One of the scenario's paths at ``speed_mps`` for ``duration_s`` (s, after the catch), on
    ``loop`` as it is; the scenario's warm-up and lead-in."""
    scen = loop.sim.scenario
    return _run_one(loop, path, scen["paths"][path], speed_mps, duration_s, min(float(scen["warmup_s"]), duration_s),
                    float(scen["lead_in_s"]))


def run_follow(sim: Simulation, mode: str = "hybrid", controller: Optional[str] = None,
               calibration: Optional[Calibration] = None, speeds: Optional[Sequence[float]] = None,
               paths: Optional[Sequence[str]] = None,
               progress: Optional[Callable[[list], None]] = None,
               duration_s: Optional[float] = None) -> list[FollowRun]:
    """Each of ``paths`` (default: the scenario's) at each of ``speeds`` (m/s; default the
    scenario's ``speeds_mps``), one after the other, each scored for ``duration_s`` (s, warm-up
    included; default the scenario's); their results."""
    scen = sim.scenario
    plan = follow_plan(scen, sim.limits.tcp_speed_limit, speeds, paths)
    loop = ServoLoop(sim, mode, pipeline=PerceptionPipeline(sim, calibration) if calibration is not None else None,
                     controller=controller)
    runs: list[FollowRun] = []
    duration = float(scen["duration_s"]) if duration_s is None else float(duration_s)
    for name, speed in plan:
        runs.append(_run_one(loop, name, scen["paths"][name], speed, duration,
                             min(float(scen["warmup_s"]), duration), float(scen["lead_in_s"])))
        if progress:
            progress(runs)
    return runs


def run_records(runs: Sequence[FollowRun]) -> list[dict]:
    """The runs as runs.json and summary.json carry them: every field but the samples' errors."""
    return [{k: v for k, v in asdict(r).items() if k != "errors_mm"} for r in runs]


def summarise_follow(runs: Sequence[FollowRun], controller: str, mode: str, seed: int, extra: dict,
                     runner: str = "inprocess") -> dict:
    """summary.json of a follow run (``runner``: inprocess or ros): each run, each speed pooled
    over its paths, and the figures at the top level when one speed ran."""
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
    summary = {"scenario": "follow", "runner": runner, "controller": controller, "mode": mode, "seed": seed,
               "speeds": speeds,
               "runs": run_records(runs), **extra}
    if len(speeds) == 1:
        summary.update({k: speeds[0][k] for k in ("speed_mps", "rms_mm", "p95_mm", "lag_s")})
    return summary
