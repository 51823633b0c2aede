"""Where the straw comes to rest against the mouth, and why (a development check, not a test).

    python bench/straw_rest.py --build B [--controller hybrid|segmented] [--trials N] [--json FILE]

The straw scenario, in-process, seed 1, on a build's calibration. For each trial, where the tip
ends, split along the tool axis (mm; positive: the tip short of, or the estimate in front of,
the mouth's surface):

- ``short_mm``: the true tip short of the true surface (the scoring's; touching is within 2 mm);
- ``seen_in_front_mm``: the wrist stereo's last estimate of the mouth in front of its true surface
  (perception: the stereo, its hand-eye, the arm's pose when it was taken);
- ``rest_in_front_mm``: the tip, as the servo knows it (the nominal kinematics on the measured
  joints), in front of that estimate (control: where the servo chose to stop);
- ``tip_in_front_mm``: the true tip in front of where the servo knows it (the arm's kinematics).

The three add up to ``short_mm`` where the face is square to the tool axis. Reads the truth: for
development builds only.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Optional

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.experiments.servoing import InProcessTrials, TrialRules
from hybrid_vs.experiments.trials import run_trial_sequence
from hybrid_vs.sim import props
from hybrid_vs.sim.errors import with_world
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.sim.staging import make_stage


def rests(build: int, controller: str, trials: int) -> list[dict]:
    """Per trial: its outcome and where its tip ended, split as the module says."""
    sim_cfg = build_sim_config(build, with_world(load_config("sim"), None, ()))
    calibration, _ = calibration_for_build(build, sim_cfg)
    sim = Simulation("straw", 0.25, seed=1, sim_cfg=sim_cfg, render_workers=0)
    out: list[dict] = []
    try:
        loop = ServoLoop(sim, "hybrid", pipeline=PerceptionPipeline(sim, calibration), controller=controller)
        seen: dict[str, Optional[np.ndarray]] = {"einh": None}
        on_estimate = loop._on_estimate

        def recorded(est) -> None:
            if est.source == "einh":
                seen["einh"] = np.asarray(est.position_world, dtype=float).copy()
            on_estimate(est)

        loop._on_estimate = recorded
        stage = make_stage(sim)
        backend = InProcessTrials(loop, stage, TrialRules.of(sim.scenario))
        servo = backend.servo

        def ended(trial: int):
            seen["einh"] = None
            result = servo(trial)
            world_T_box = sim.world.prop_pose(sim.target)
            normal = world_T_box[:3, 0]                      # the face's outward normal (box x)
            centre = np.asarray(props.SMILEY_MOUTH_IN_BOX, dtype=float)
            surface = world_T_box[:3, :3] @ (centre + [props.SMILEY_MOUTH_THICK_M / 2, 0.0, 0.0]) + world_T_box[:3, 3]
            tip = sim.true_tip_position()
            believed = sim.tip_solver.fk(loop.inputs.q)[:3, 3] if loop.inputs.q is not None else tip
            row = {"trial": trial, "short_mm": round(1e3 * stage.mouth_contact()[0], 2),
                   "tip_in_front_mm": round(1e3 * float((tip - believed) @ normal), 2)}
            if seen["einh"] is not None:
                row["seen_in_front_mm"] = round(1e3 * float((seen["einh"] - surface) @ normal), 2)
                row["rest_in_front_mm"] = round(1e3 * float((believed - seen["einh"]) @ normal), 2)
            out.append(row)
            return result

        backend.servo = ended
        backend.stage.start_at(0)
        results = run_trial_sequence(backend, trials, (), None)
    finally:
        sim.close()
    for row, result in zip(out, results):
        row.update(success=bool(result.success), note=result.note)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=int, required=True)
    parser.add_argument("--controller", choices=("hybrid", "segmented"), default="hybrid")
    parser.add_argument("--trials", type=int, default=24)
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if not 1 <= args.build <= 20:
        parser.error("only the development builds 1-20: this check reads the truth")
    rows = rests(args.build, args.controller, args.trials)
    out: dict = {"build": args.build, "controller": args.controller, "trials": rows}
    for key in ("short_mm", "seen_in_front_mm", "rest_in_front_mm", "tip_in_front_mm"):
        values = [r[key] for r in rows if key in r]
        out[f"median_{key}"] = round(float(np.median(values)), 2) if values else None
    print(json.dumps(out, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
