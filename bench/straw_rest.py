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

The three add up to ``short_mm`` where the face is square to the tool axis. The same two points
in the sensor's frame, where the arm's kinematics cancel (x, y across the image, z along the axis;
mm, the estimate minus the truth):

- ``tip_optical_mm``: the tip as the servo knows it, through the calibrated hand-eye, against the
  true tip in the sensor's true frame;
- ``mouth_optical_mm``: the mouth's last estimate, through the same, against the true surface
  (both frames at the joints the trial ends at; the last estimate comes within 0.1 s of the rest).

Reads the truth: for development builds only.
"""
from __future__ import annotations

import sys
from typing import Optional

import numpy as np
from dev_trials import dev_build_args, emit, run_dev_rests

from hybrid_vs.sim import props
from hybrid_vs.transforms import invert


def rests(build: int, controller: str, trials: int) -> list[dict]:
    """Per trial: its outcome and where its tip ended, split as the module says."""

    def row_for(sim, loop, backend, trial: int, seen: Optional[np.ndarray]) -> dict:
        world_T_box = sim.world.prop_pose(sim.target)
        normal = world_T_box[:3, 0]                      # the face's outward normal (box x)
        surface = backend.stage.truth() + 0.5 * props.SMILEY_MOUTH_THICK_M * normal   # onto its face
        row = {"trial": trial, "short_mm": round(1e3 * backend.stage.mouth_contact()[0], 2)}
        if loop.inputs.q is None:
            return row
        believed = sim.tip_solver.fk(loop.inputs.q)[:3, 3]
        row["tip_in_front_mm"] = round(1e3 * float((sim.true_tip_position() - believed) @ normal), 2)
        optical = loop.pipeline.tool0.fk(loop.inputs.q) @ loop.pipeline.tool0_T_stereo   # as the servo has it
        true_optical = sim.world.stereo_pose()

        def in_optical(world_T_optical, p):
            return invert(world_T_optical)[:3, :3] @ p + invert(world_T_optical)[:3, 3]

        def error_mm(p_believed, p_true):
            return [round(1e3 * float(v), 2)
                    for v in in_optical(optical, p_believed) - in_optical(true_optical, p_true)]
        row["tip_optical_mm"] = error_mm(believed, sim.true_tip_position())
        if seen is not None:
            row["seen_in_front_mm"] = round(1e3 * float((seen - surface) @ normal), 2)
            row["rest_in_front_mm"] = round(1e3 * float((believed - seen) @ normal), 2)
            row["mouth_optical_mm"] = error_mm(seen, surface)
        return row

    return run_dev_rests(build, "straw", controller, trials, row_for)


def main(argv: list[str] | None = None) -> int:
    args = dev_build_args(__doc__.splitlines()[0], 24, argv,
                          lambda parser: parser.add_argument("--controller", choices=("hybrid", "segmented"),
                                                             default="hybrid"))
    rows = rests(args.build, args.controller, args.trials)
    out: dict = {"build": args.build, "controller": args.controller, "trials": rows}
    for key in ("short_mm", "seen_in_front_mm", "rest_in_front_mm", "tip_in_front_mm"):
        values = [r[key] for r in rows if key in r]
        out[f"median_{key}"] = round(float(np.median(values)), 2) if values else None
    emit(out, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
