"""What the development checks that read the truth share (bench/ball_contact_speed.py,
bench/straw_rest.py, bench/ball_rest.py): their command line, limited to the development
builds, a scenario's trials in-process on a build's calibration with hooks into the servo loop,
and their JSON.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.experiments.servoing import InProcessTrials, TrialRules
from hybrid_vs.experiments.trials import run_trial_sequence
from hybrid_vs.sim.errors import with_world
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import make_stage


def dev_build_args(description: str, trials: int, argv: Optional[list[str]] = None,
                   add: Optional[Callable[[argparse.ArgumentParser], None]] = None) -> argparse.Namespace:
    """--build (a development build only: the check reads the truth), --trials, --json, and what
    ``add`` adds."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--build", type=int, required=True)
    parser.add_argument("--trials", type=int, default=trials)
    parser.add_argument("--json", default=None)
    if add is not None:
        add(parser)
    args = parser.parse_args(argv)
    if not 1 <= args.build <= 20:
        parser.error("only the development builds 1-20: this check reads the truth")
    return args


def run_dev_trials(build: int, scenario: str, controller: str, trials: int,
                   hook: Callable[[Simulation, ServoLoop, InProcessTrials], None]) -> list:
    """The results of ``trials`` of ``scenario`` (hybrid mode, seed 1, in-process) on build
    ``build``'s calibration, with ``controller``; ``hook`` wraps what it records into the loop and
    the backend before the first trial."""
    sim_cfg = build_sim_config(build, with_world(load_config("sim"), None, ()))
    calibration, _ = calibration_for_build(build, sim_cfg)
    sim = Simulation(scenario, 0.25, seed=1, sim_cfg=sim_cfg, render_workers=0)
    try:
        loop = ServoLoop(sim, "hybrid", pipeline=PerceptionPipeline(sim, calibration), controller=controller)
        backend = InProcessTrials(loop, make_stage(sim), TrialRules.of(sim.scenario))
        hook(sim, loop, backend)
        backend.stage.start_at(0)
        return run_trial_sequence(backend, trials, (), None)
    finally:
        sim.close()


def run_dev_rests(build: int, scenario: str, controller: str, trials: int,
                  row_for: Callable[[Simulation, ServoLoop, InProcessTrials, int, Optional[np.ndarray]], dict]
                  ) -> list[dict]:
    """Per trial of :func:`run_dev_trials`: ``row_for(sim, loop, backend, trial, seen)`` as the
    trial ends, ``seen`` the wrist stereo's last estimate in it (m, world; None: none), with the
    trial's ``success``, ``time_to_goal_s`` and ``note`` added."""
    rows: list[dict] = []

    def hook(sim, loop, backend) -> None:
        seen: dict[str, Optional[np.ndarray]] = {"einh": None}
        on_estimate = loop._on_estimate

        def recorded(est) -> None:
            if est.source == "einh":
                seen["einh"] = np.asarray(est.position_world, dtype=float).copy()
            on_estimate(est)

        loop._on_estimate = recorded
        servo = backend.servo

        def ended(trial: int):
            seen["einh"] = None
            result = servo(trial)
            rows.append(row_for(sim, loop, backend, trial, seen["einh"]))
            return result

        backend.servo = ended

    results = run_dev_trials(build, scenario, controller, trials, hook)
    for row, result in zip(rows, results):
        row.update(success=bool(result.success), time_to_goal_s=result.time_to_goal_s, note=result.note)
    return rows


def emit(out: dict, path: Optional[str]) -> None:
    """Print ``out`` as JSON, and write it to ``path`` too if given."""
    text = json.dumps(out, indent=2)
    print(text)
    if path:
        Path(path).write_text(text + "\n")
