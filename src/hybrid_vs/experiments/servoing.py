"""The paper's servoing experiments (Table I), in-process, through the servo loop.

A trial is one servoing action. The scenario's :class:`~hybrid_vs.sim.staging.Stage` sets it up
(carries the ball to the next waypoint, places the bulls-eye or the smiley box and moves the arm
to a start pose, or picks the cube and lets the demonstrator carry the hand on; see that module),
then the servo runs until it has converged, or for the trial's ``timeout_s``.
Converged means: the target rests, and the servo's own view (the selected estimate's goal point
against the tip as the servo knows it: the nominal kinematics at the measured joints, what tf
gives) has stayed within the goal's tolerance for ``settle_s``. Then the stage finishes the
trial (releases the cube) and the trial is scored against the simulator's truth, the true tip
(the arm as built, with its hidden kinematic deviations) against the true target:

- ball: success when the tip is within the tolerance (5 mm) of the ball's surface;
- bullseye: a converged trial succeeds, its error (the tip's distance to the centre) is the score;
- straw: success when the straw's tip ends within 1 cm of the mouth, touching it (within 2 mm of its
  surface, inside its outline), and the box was not pushed;
- hand: success when the servo converged 10 cm above the palm and the cube came to rest on it.

Per trial: time to goal (sim s from the start of the trial to convergence), iterations
(segments sent), the final error (mm, truth), the time in each mode and the mode switches.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import CommandRefused
from hybrid_vs.calibration.io import Calibration
from hybrid_vs.config import as_float, checked_fields, load_config
from hybrid_vs.experiments.faults import Fault
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.results import TrialResult
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.experiments.trials import run_trial_sequence
from hybrid_vs.master import EINH, ETOH
from hybrid_vs.planning.replanner import ScenarioGoal
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import Stage, make_stage

HISTORY_PERIOD_S = 0.04  # the plots' time step


@dataclass(frozen=True)
class TrialRules:
    """How long a trial may last (s), how long the servo must stay converged (s) and how often
    (Hz, sim) convergence is judged. Both runners judge at the same instants, whatever rate they
    feed the monitor at, so that a runner stepping faster does not see more of the servo's jitter."""

    timeout_s: float
    settle_s: float
    check_rate_hz: float

    @classmethod
    def of(cls, scenario: dict, defaults: Optional[dict] = None) -> "TrialRules":
        """The scenario's ``trial`` over config/scenarios.yaml's ``defaults.trial``; ConfigError
        naming a bad value."""
        if defaults is None:
            defaults = load_config("scenarios")["defaults"]["trial"]
        spec = {**defaults, **scenario.get("trial", {})}
        return cls(**checked_fields(spec, {
            "timeout_s": lambda v, n: as_float(v, n, 0.1, 3600.0),
            "settle_s": lambda v, n: as_float(v, n, 0.0, 60.0),
            "check_rate_hz": lambda v, n: as_float(v, n, 1.0, 1000.0)}, "scenarios.trial"))


def run_trials(sim: Simulation, mode: str, trials: int,
               progress: Optional[Callable[[list], None]] = None, fault: Optional[Fault] = None,
               done: Sequence[TrialResult] = (), calibration: Optional[Calibration] = None,
               controller: Optional[str] = None) -> list[TrialResult]:
    """Run ``trials`` trials of the simulation's scenario (ball, bullseye, straw or hand) in ``mode``
    with ``controller`` ('segmented' or 'hybrid'; None: config/velocity_servo.yaml's),
    with ``fault`` injected if given (hybrid_vs.experiments.faults). ``done``: the finished trials
    of an interrupted run, which this one resumes after (the results include them).
    ``calibration``: the sensors' extrinsics (default config/calibration.yaml)."""
    if fault is not None:
        fault.prepare(sim)
    loop = ServoLoop(sim, mode, fault=fault,
                     pipeline=PerceptionPipeline(sim, calibration) if calibration is not None else None,
                     controller=controller)
    backend = InProcessTrials(loop, make_stage(sim), TrialRules.of(sim.scenario))
    backend.stage.start_at(len(done))
    return run_trial_sequence(backend, trials, done, progress)


class InProcessTrials:
    """The trial sequence's backend (hybrid_vs.experiments.trials) in the simulation's own loop:
    the stage steps with the servo loop, as the bridge steps it."""

    def __init__(self, loop: ServoLoop, stage: Stage, rules: TrialRules) -> None:
        self.loop, self.stage, self.rules = loop, stage, rules
        self.pauses_servo = stage.pauses_servo

    def set_servo(self, enabled: bool) -> None:
        if enabled:
            self.loop.resume()
        else:
            self.loop.pause()

    def _stage(self, kind: str, trial: int) -> tuple[bool, str]:
        try:
            (self.stage.begin if kind == "begin" else self.stage.end)(trial)
            self.stage.run_until_idle(self.loop.step)   # the servo paused or not, as the stage wants
        except CommandRefused as err:
            # as the bridge does: a set-up or finish the arm refuses is abandoned, and the trial has failed
            self.stage.abort()
            return False, f"the {kind} of the trial failed: {err}"
        return self.stage.set_up() if kind == "begin" else self.stage.outcome()

    def begin(self, trial: int) -> tuple[bool, str]:
        return self._stage("begin", trial)

    def end(self, trial: int) -> tuple[bool, str]:
        return self._stage("end", trial)

    def servo(self, trial: int) -> TrialResult:
        loop = self.loop
        monitor = TrialMonitor(trial, loop.sim.time, loop.config.goal, loop.scheduler.planner.axis_for, self.rules,
                               loop.scheduler.status.segments_sent, loop.master.switches,
                               success_on_convergence=self.stage.success_on_convergence)
        return _servo_until_done(loop, self.stage, monitor)


class TrialMonitor:
    """Watches one servoing action and scores it (see the module docstring). ROS-free: the
    in-process runner feeds it every simulator step, the ROS runner node at its rate."""

    def __init__(self, trial: int, start_s: float, goal: ScenarioGoal, axis_for: Callable, rules: TrialRules,
                 segments0: int, switches0: int, success_on_convergence: bool = False) -> None:
        """``success_on_convergence``: a converged trial succeeds whatever its error (the
        bulls-eye, whose score is the error itself); else it must end within the tolerance."""
        self.trial, self.start_s, self.goal, self.axis_for, self.rules = trial, start_s, goal, axis_for, rules
        self.success_on_convergence = success_on_convergence
        self.segments0, self.switches0 = segments0, switches0
        self.time_in = {ETOH: 0.0, EINH: 0.0}
        self.within_since: Optional[float] = None
        self.converged_at: Optional[float] = None
        self.next_check_s = start_s
        self.last: Optional[tuple] = None   # (t, tip, target truth, segments, switches)
        self.history: list = []             # (t, truth distance m, mode, tip, estimate), for the plots

    def update(self, t: float, dt: float, tip: np.ndarray, true_tip: np.ndarray, truth: np.ndarray,
               estimate: Optional[np.ndarray], mode: str, arrived: bool, segments: int, switches: int) -> bool:
        """Feed the state at time t (s); True when the trial is over (converged or timed out).
        ``tip``: the tip as the servo knows it (m, world: nominal kinematics at the measured
        joints), judged against ``estimate``; ``true_tip`` and ``truth``: the simulator's truth,
        scored."""
        self.time_in[mode] = self.time_in.get(mode, 0.0) + dt
        self.last = (t, np.asarray(true_tip, dtype=float), np.asarray(truth, dtype=float), segments, switches)
        if not self.history or t - self.history[-1][0] >= HISTORY_PERIOD_S:
            self.history.append((t, self.goal.error_m(true_tip, truth), mode, self.last[1],
                                 None if estimate is None else np.asarray(estimate, dtype=float)))
        if t < self.next_check_s - 1e-9:
            return t - self.start_s >= self.rules.timeout_s
        self.next_check_s = max(self.next_check_s + 1.0 / self.rules.check_rate_hz, t - 1e-9)
        estimated = None
        if estimate is not None:
            estimated = float(np.linalg.norm(self.goal.touch_point(estimate, self.axis_for(tip, estimate)) - tip))
        if arrived and estimated is not None and estimated < self.goal.tolerance_m:
            self.within_since = t if self.within_since is None else self.within_since
            if t - self.within_since >= self.rules.settle_s:
                self.converged_at = t
                return True
        else:
            self.within_since = None
        return t - self.start_s >= self.rules.timeout_s

    def result(self) -> TrialResult:
        """The trial's row: success, time to goal, iterations, final error (truth), modes."""
        _, tip, truth, segments, switches = self.last
        error_m = self.goal.error_m(tip, truth)
        converged = self.converged_at is not None
        success = converged and (self.success_on_convergence or error_m < self.goal.tolerance_m)
        return TrialResult(self.trial, success,
                           time_to_goal_s=self.converged_at - self.start_s if converged else None,
                           iterations=segments - self.segments0, error_mm=1000.0 * error_m,
                           time_etoh_s=self.time_in[ETOH], time_einh_s=self.time_in[EINH],
                           switches=switches - self.switches0,
                           note="" if converged else f"no convergence within {self.rules.timeout_s:.0f} s",
                           history=self.history)


def _servo_until_done(loop: ServoLoop, stage: Stage, monitor: "TrialMonitor") -> TrialResult:
    """Step the servo loop, feeding ``monitor``, until the trial is over; its result."""
    sim = loop.sim
    while True:
        stage.step()
        loop.step()
        d = loop.decision
        estimate = None if d is None or d.target is None or d.target_lost else d.target.position_world
        q = loop.inputs.q   # the joint state the servo last measured, as tf poses the tip from it
        tip = sim.tip_position(q if q is not None else sim.controller.q)
        if monitor.update(sim.time, sim.dt, tip, sim.true_tip_position(), stage.truth(), estimate, loop.mode,
                          stage.arrived(), loop.scheduler.status.segments_sent, loop.master.switches):
            return monitor.result()
