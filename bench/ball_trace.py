"""One ball trial's final approach, cycle by cycle (a development check, not a test).

    python bench/ball_trace.py --build B --trial K [--every N] [--trials N] [--json FILE]

The ball scenario, in-process, seed 1, the velocity servo, on a build's calibration: trials 0..K
run as the sweep runs them, and trial K is traced at every N-th joint-state cycle (default 5:
25 Hz): the time (s, from the trial's start), the Master's mode, which controller has the arm,
the gaps (mm; negative: inside) of the tip as it truly is to the true ball and of the tip as the
servo knows it to the ball as last seen, how far (mm) each is from the truth, the angle (deg)
between the tip's way to the seen ball's centre and the tool axis a* (0: head on), the push so
far (mm); while the velocity servo has the arm, the distance to its goal point (mm), whether it
is in the deadband and what the limits left of the twist; while the segments have it in EinH,
the goal point's distance (mm) and the arm's condition number, which the handover weighs, and
the joints (rad). For every trial run (``--trials``: up to K+1), when the demonstrator held the
ball still at its waypoint (s from the trial's start, where the carry from the last one starts;
the push counts from then), when the push first passed 0.5 mm after that, which controller had
the arm then, whether the servo was in its deadband and how far from its goal (mm), the push
when the servo converged (mm) and the trial's outcome.

Reads the truth: for development builds only.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from dev_trials import dev_build_args, emit, run_dev_trials

from hybrid_vs.master import EINH
from hybrid_vs.planning.continuous import VELOCITY

ONSET_M = 0.0005   # a push this large has begun


def trace(build: int, trial: int, every: int, trials: int) -> dict:
    """The traced rows of trial ``trial``, and each trial's push onset and outcome."""
    rows: list[dict] = []
    pushes: list[dict] = []
    state = {"trial": -1, "start": 0.0, "cycle": 0}

    def hook(sim, loop, backend) -> None:
        continuous = loop.continuous
        cycle = continuous.cycle
        radius_m = loop.config.goal.radius_m

        def traced(now_s, inputs, qd_measured):
            step = cycle(now_s, inputs, qd_measured)
            state["cycle"] += 1
            # the push counts from the stage's reset, when the ball is held still at its waypoint
            # (what the carry met is the demonstrator's doing)
            held = backend.stage.held_still
            if held and "held_s" not in pushes[-1]:
                pushes[-1]["held_s"] = round(now_s - state["start"], 3)
            if held and sim.push_m > ONSET_M and "onset_s" not in pushes[-1]:
                last = continuous.command
                pushes[-1].update(onset_s=round(now_s - state["start"], 3), onset_phase=continuous.phase,
                                  onset_mode=loop.mode,
                                  onset_in_deadband=bool(continuous.velocity_servo.in_deadband),
                                  onset_distance_mm=None if last is None else round(1e3 * last.distance_m, 2))
            if state["trial"] != trial or state["cycle"] % every or inputs.q is None:
                return step
            pose = sim.tip_solver.fk(inputs.q)
            believed = pose[:3, 3]
            true_tip, ball = sim.true_tip_position(), backend.stage.truth()
            row = {"t_s": round(now_s - state["start"], 3), "mode": loop.mode, "phase": continuous.phase,
                   "true_gap_mm": round(1e3 * (float(np.linalg.norm(true_tip - ball)) - radius_m), 2),
                   "push_mm": round(1e3 * sim.push_m, 2),
                   "tip_error_mm": round(1e3 * float(np.linalg.norm(believed - true_tip)), 2)}
            command = step.command
            if continuous.phase == VELOCITY and command is not None:
                row.update(distance_mm=round(1e3 * command.distance_m, 2), halt=command.halt,
                           in_deadband=bool(continuous.velocity_servo.in_deadband),
                           scale=round(float(command.scale), 3))
            elif continuous.phase != VELOCITY and loop.mode == EINH:
                # what the handover to the velocity servo weighs (config/velocity_servo.yaml
                # handover.enter_m, max_condition)
                goal_m = continuous.goal_distance(now_s, inputs.q)
                row.update(goal_distance_mm=None if math.isnan(goal_m) else round(1e3 * goal_m, 2),
                           condition=round(continuous.arm_condition(inputs.q), 1),
                           q_rad=[round(float(x), 4) for x in inputs.q])
            source = continuous._selection[0] if continuous._selection is not None else None
            seen = continuous.predictors[source].last_estimate if source is not None else None
            if seen is not None:
                seen = np.asarray(seen, dtype=float)
                to_centre = seen - believed
                axis = continuous.velocity_servo.axis_for(believed, seen, pose[:3, 2])
                row["seen_gap_mm"] = round(1e3 * (float(np.linalg.norm(to_centre)) - radius_m), 2)
                row["seen_error_mm"] = round(1e3 * float(np.linalg.norm(seen - ball)), 2)
                cos = float(to_centre @ axis) / max(float(np.linalg.norm(to_centre)), 1e-9)
                row["off_axis_deg"] = round(math.degrees(math.acos(max(-1.0, min(1.0, cos)))), 1)
            rows.append(row)
            return step

        continuous.cycle = traced
        servo = backend.servo

        def started(k: int):
            state["trial"], state["start"] = k, sim.time
            pushes.append({"trial": k})
            result = servo(k)
            pushes[-1]["push_mm"] = round(1e3 * sim.push_m, 2)
            return result

        backend.servo = started

    results = run_dev_trials(build, "ball", "hybrid", max(trials, trial + 1), hook)
    for entry, result in zip(pushes, results):
        entry.update(success=bool(result.success), note=result.note)   # the stage's outcome with it
    last = results[trial]
    return {"build": build, "trial": trial, "success": bool(last.success), "time_to_goal_s": last.time_to_goal_s,
            "note": last.note, "rows": rows, "pushes": pushes}


def main(argv: list[str] | None = None) -> int:
    args = dev_build_args(__doc__.splitlines()[0], 0, argv,
                          lambda parser: (parser.add_argument("--trial", type=int, required=True),
                                          parser.add_argument("--every", type=int, default=5)))
    emit(trace(args.build, args.trial, args.every, args.trials), args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
