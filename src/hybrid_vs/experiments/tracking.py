"""The paper's "Tracking Accuracy" experiments, for both runners.

- tracking_etoh: the red ball fixed to the tool tip moves along the scenario's path at about
  10 cm/s; every fused EtoH estimate is scored against the ball's true position at the
  estimate's stamp. A trial is one leg of the path.
- tracking_einh: the bulls-eye is static; the arm places the stereo sensor in front of it from
  the scenario's viewpoints (within 45 deg and 0.20-0.40 m); every EinH estimate during the hold
  is scored against the bulls-eye's true centre. A trial is one viewpoint.
- tracking_etoh_corners: the demonstrator holds the ball still near each corner of the table,
  low and high; every fused EtoH estimate during a hold (after ``settle`` s) is scored against
  the ball's true position. A trial is one hold. The paper gives no figure for it; its
  registration error reaches 5 cm there, which is the threshold.

A trial succeeds when its median error is within the paper's figure for that sensor (38 mm
EtoH, 18 mm EinH); summary.json's median_error_mm is over every estimate of every trial.

The sequence is written once (:func:`run_tracking_sequence`) for both runners: the simulator's
stage (:class:`hybrid_vs.sim.staging.TrackingStage`) makes the motion, set up by BEGIN and
measured during END; each estimate is scored against the truth at its stamp
(:class:`ErrorLog`), and a trial takes those stamped inside its measured leg. In-process
(:func:`run_tracking`) the stage steps with the simulation and the perception pipeline; through
ROS (scripts/tracking_runner) the bridge serves it on the sim/trial action and the estimates
come from /etoh/target or /einh/target.
"""
from __future__ import annotations

import bisect
from typing import Callable, Optional, Protocol, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import CommandRefused
from hybrid_vs.calibration.io import Calibration, load_calibration, shipped_calibration_file
from hybrid_vs.config import load_config
from hybrid_vs.experiments.pipeline import PerceptionPipeline, TimeSeries
from hybrid_vs.experiments.results import TrialResult
from hybrid_vs.experiments.trials import with_outcome
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import TRACKING_STAGES, make_stage, viewpoint_pose  # noqa: F401 (viewpoint_pose: API)

PAPER_MEDIAN_MM = {name: float(load_config("paper")[name]["hybrid"]["median_error_mm"])
                   for name in ("tracking_etoh", "tracking_einh", "tracking_etoh_corners")}
LATE_S = 0.5   # sim s waited after a leg for the estimates stamped in it (latency and processing)
TRUTH_KEEP_S = 30.0   # sim s of the target's truth kept to score estimates at their stamps


def source_of(scenario: str) -> str:
    """The estimate a tracking scenario scores: "einh" (the stereo tracker) or "etoh" (fusion)."""
    return "einh" if scenario == "tracking_einh" else "etoh"


class ErrorLog:
    """The target's truth and the estimates (m, world) with their stamps (s); :meth:`between`
    scores a leg's estimates against the truth at their stamps, so an estimate may come before
    the truth of its instant does."""

    def __init__(self, keep_s: float = TRUTH_KEEP_S) -> None:
        self.truth = TimeSeries(keep_s=keep_s)
        self.stamps: list[float] = []
        self.positions: list[np.ndarray] = []

    def add_truth(self, stamp_s: float, position_world: np.ndarray) -> None:
        self.truth.add(stamp_s, position_world)

    def add_estimate(self, stamp_s: float, position_world: np.ndarray) -> None:
        i = bisect.bisect_right(self.stamps, stamp_s)
        self.stamps.insert(i, stamp_s)
        self.positions.insert(i, np.asarray(position_world, dtype=float).copy())
        keep_s = self.truth.keep_s
        if self.stamps[0] < stamp_s - 2.0 * keep_s:   # older than any truth kept
            first = bisect.bisect_left(self.stamps, stamp_s - keep_s)
            del self.stamps[:first], self.positions[:first]

    def between(self, start_s: float, end_s: float) -> list[float]:
        """The errors (mm) of the estimates stamped in [start_s, end_s], in stamp order (those
        with no truth at their stamp left out)."""
        lo, hi = bisect.bisect_left(self.stamps, start_s - 1e-9), bisect.bisect_right(self.stamps, end_s + 1e-9)
        errors = []
        for stamp, position in zip(self.stamps[lo:hi], self.positions[lo:hi]):
            true = self.truth.at(stamp)
            if true is not None:
                errors.append(1000.0 * float(np.linalg.norm(position - true)))
        return errors


class TrackingBackend(Protocol):
    """What the tracking sequence asks of a runner."""

    def begin(self, trial: int) -> tuple[bool, str]:
        """The stage's set-up of ``trial``: (ready, why not)."""

    def measure(self, trial: int) -> Optional[tuple[list, bool, str]]:
        """The stage's measured leg of ``trial``: (the errors in mm of the estimates stamped
        in it, the leg was made, why not); None if the run was cut short."""


def run_tracking_sequence(backend: TrackingBackend, scenario: str, trials: int, done: Sequence[TrialResult] = (),
                          progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Trials ``len(done)`` .. ``trials - 1`` of a tracking scenario through ``backend``, after
    the finished ``done``; ``progress`` is called with the results after each. Stops early if
    the run is cut short."""
    threshold = PAPER_MEDIAN_MM[scenario]
    results = list(done)
    for k in range(len(results), trials):
        ready, why = backend.begin(k)
        if not ready:
            result = TrialResult(k, False, note=why)
        else:
            measured = backend.measure(k)
            if measured is None:
                break
            samples, ok, why = measured
            result = with_outcome(tracking_trial(k, samples, threshold), ok, why)
        results.append(result)
        if progress is not None:
            progress(results)
    return results


class InProcessTracking:
    """The tracking sequence's in-process backend: the stage steps before each simulator step,
    and the pipeline's estimates of the scenario's source are logged as they come (and handed
    to ``on_estimate``, if given, for a closer look)."""

    def __init__(self, sim: Simulation, calibration: Calibration,
                 on_estimate: Optional[Callable[[object], None]] = None) -> None:
        self.sim = sim
        self.on_estimate = on_estimate
        self.pipe = PerceptionPipeline(sim, calibration)
        self.stage = make_stage(sim)
        self.source = source_of(sim.scenario_name)
        self.log = ErrorLog()

    def _step(self) -> None:
        out = self.sim.step()
        if out.truth is not None:
            self.log.add_truth(out.truth.stamp, out.truth.world_T_target[:3, 3])
        for est in self.pipe.feed(out):
            if est.source == self.source:
                self.log.add_estimate(est.stamp, est.position_world)
                if self.on_estimate is not None:
                    self.on_estimate(est)

    def _stage_until_idle(self, kind: str) -> Optional[str]:
        """Step until the stage is done; why it failed (the arm refused a move), None if it did not."""
        try:
            self.stage.run_until_idle(self._step)
        except CommandRefused as err:
            self.stage.abort()
            return f"the {kind} of the trial failed: {err}"
        return None

    def begin(self, trial: int) -> tuple[bool, str]:
        self.stage.begin(trial)
        failed = self._stage_until_idle("begin")
        return (False, failed) if failed else self.stage.set_up()

    def measure(self, trial: int) -> tuple[list, bool, str]:
        start = self.sim.time
        self.stage.end(trial)
        failed = self._stage_until_idle("end")
        end = self.sim.time
        until = end + LATE_S
        while self.sim.time < until - 1e-9:
            self._step()
        ok, why = (False, failed) if failed else self.stage.outcome()
        return self.log.between(start, end), ok, why


def run_tracking(sim: Simulation, trials: int, progress=None,
                 calibration: Optional[Calibration] = None) -> list[TrialResult]:
    """Run ``trials`` tracking trials of sim's scenario in-process; returns their results.
    ``progress`` (if given) is called with the results so far after each trial.
    ``calibration``: the sensors' extrinsics (default config/calibration.yaml)."""
    if calibration is None:
        calibration = load_calibration(shipped_calibration_file(sim.sim_cfg.get("world")))
    return run_tracking_sequence(InProcessTracking(sim, calibration), sim.scenario_name, trials, progress=progress)


def tracking_trial(k: int, samples: Sequence[float], threshold_mm: float) -> TrialResult:
    """Trial k's result from its errors (mm): a success where their median is within
    ``threshold_mm``."""
    if not samples:
        return TrialResult(k, False, detections=0, note="no estimate")
    median = float(np.median(samples))
    return TrialResult(k, median <= threshold_mm, error_mm=median, detections=len(samples),
                       error_samples_mm=list(samples))


def is_tracking(scenario: str) -> bool:
    return scenario in TRACKING_STAGES
