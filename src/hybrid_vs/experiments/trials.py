"""A trial's sequence, written once for both runners (the in-process one in
:mod:`hybrid_vs.experiments.servoing`, the ROS one in scripts/experiment_runner): pause the
servo where the stage needs the arm, set the trial up, servo until the trial monitor says it is
over, pause again, finish it and take the stage's verdict. A backend does each step its way: in
the simulation's own loop, or through /replanner/enable and the bridge's sim/trial action.
"""
from __future__ import annotations

from typing import Callable, Optional, Protocol, Sequence

from hybrid_vs.experiments.results import TrialResult


class TrialBackend(Protocol):
    """What the sequence asks of a runner."""

    pauses_servo: bool   # the stage moves the arm itself (the servo is paused meanwhile)

    def set_servo(self, enabled: bool) -> None:
        """Pause (False) or resume (True) the servo; resumed, it plans from the measured state."""

    def begin(self, trial: int) -> tuple[bool, str]:
        """Set trial ``trial`` up: (done, why not)."""

    def servo(self, trial: int) -> Optional[TrialResult]:
        """Servo until the trial monitor says the trial is over; its result, None if the run was cut short."""

    def end(self, trial: int) -> tuple[bool, str]:
        """Finish trial ``trial``: (nothing went wrong, why) by the stage's verdict."""


def with_outcome(result: TrialResult, ok: bool, why: str) -> TrialResult:
    """``result`` failed by the stage's outcome (the box pushed, the cube off the palm) if not ok."""
    if not ok:
        result.success = False
        result.note = (result.note + "; " if result.note else "") + why
    return result


def run_trial(backend: TrialBackend, trial: int) -> Optional[TrialResult]:
    """One trial through ``backend``; None if the run was cut short while servoing."""
    if backend.pauses_servo:
        backend.set_servo(False)
    ready, why = backend.begin(trial)
    if not ready:   # the stage could not set it up: a failed trial, and on
        return TrialResult(trial, False, note=why)
    if backend.pauses_servo:
        backend.set_servo(True)
    result = backend.servo(trial)
    if result is None:
        return None
    if backend.pauses_servo:
        backend.set_servo(False)
    return with_outcome(result, *backend.end(trial))


def run_trial_sequence(backend: TrialBackend, trials: int, done: Sequence[TrialResult] = (),
                       progress: Optional[Callable[[list], None]] = None) -> list[TrialResult]:
    """Trials ``len(done)`` .. ``trials - 1`` through ``backend`` after the finished ``done``;
    ``progress`` is called with the results after each. Stops early if the run is cut short."""
    results = list(done)
    for k in range(len(results), trials):
        result = run_trial(backend, k)
        if result is None:
            break
        results.append(result)
        if progress is not None:
            progress(results)
    return results
