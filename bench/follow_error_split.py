"""Where the follow experiment's error comes from (a development check, not a test).

    python bench/follow_error_split.py --build B [--path circle] [--speed 0.15] [--seconds 25]
        [--gain-per-s G] [--json FILE]

One path of the follow scenario (hybrid controller, in-process, seed 1), on a build's
calibration. Sampled at 50 Hz after the scenario's 5 s warm-up: the true tip, the true ball, the
target the servo predicted for that instant and the goal point it commanded. The score's error
(the tip against the goal point of the true ball) splits into the prediction's part (the
commanded goal against the true one) and the servo's (the tip against the commanded goal); each
is split along the ball's motion, along the tool axis and the rest. The predicted target's error
is also shown smoothed over windows of 0.1-1 s: what a window leaves is a bias, not noise.
``--gain-per-s`` sets the velocity servo's gain along the tool axis for this run (the follow's
goal does not touch the ball). ``--truth-prediction`` hands the servo the true ball and its
velocity in place of each source's predictor (what the servo alone leaves), ``--model`` the
predictor's motion model. Reads the truth: for development builds only.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.experiments import follow
from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build
from hybrid_vs.experiments.pipeline import PerceptionPipeline
from hybrid_vs.experiments.servo import ServoLoop
from hybrid_vs.perception.prediction import MODELS, TargetFilter, prediction_params
from hybrid_vs.sim.errors import with_world
from hybrid_vs.sim.simulation import Simulation

SAMPLE_S = 0.02


class TruthPredictor:
    """In place of a source's predictor: the true ball now, and its velocity over the last step."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self._last: tuple[float, np.ndarray] | None = None
        self._velocity = np.zeros(3)

    def _ball(self) -> np.ndarray:
        return self.sim.world.prop_pose(self.sim.target)[:3, 3].copy()

    def update(self, stamp_s: float, position_world: np.ndarray) -> str:
        return "fused"

    def predict(self, t_s: float) -> np.ndarray:
        return self._ball()

    def moving_velocity(self, t_s: float | None = None) -> np.ndarray | None:
        now, ball = self.sim.time, self._ball()
        if self._last is not None and now > self._last[0]:
            self._velocity = (ball - self._last[1]) / (now - self._last[0])
        self._last = (now, ball)
        return self._velocity.copy() if float(np.linalg.norm(self._velocity)) > 0.0 else None

    @property
    def last_estimate(self) -> np.ndarray:
        return self._ball()


def record(build: int, path: str, speed: float, seconds: float, gain: float | None,
           truth_prediction: bool = False, model: str | None = None) -> dict:
    """The samples of one run: arrays (m, world) t, tip, ball, goal_true, goal_cmd, predicted, axis."""
    sim_cfg = build_sim_config(build, with_world(load_config("sim"), None, ()))
    calibration, _ = calibration_for_build(build, sim_cfg)
    sim = Simulation("follow", 0.25, seed=1, sim_cfg=sim_cfg, render_workers=0)
    try:
        loop = ServoLoop(sim, "hybrid", pipeline=PerceptionPipeline(sim, calibration), controller="hybrid")
        if gain is not None:
            servo = loop.continuous.velocity_servo
            servo.params = dataclasses.replace(servo.params, gain_per_s=gain)
        if truth_prediction:
            loop.continuous.predictors = {source: TruthPredictor(sim) for source in loop.continuous.predictors}
        elif model is not None:
            loop.continuous.predictors = {
                source: TargetFilter(dataclasses.replace(predictor.params, model=model))
                for source, predictor in loop.continuous.predictors.items()}
        demo, _caught = follow.carry_and_catch(loop, sim.scenario["paths"][path], speed,
                                               float(sim.scenario["lead_in_s"]))
        assert demo.start_s is not None
        rows: dict[str, list] = {k: [] for k in ("t", "tip", "ball", "goal_true", "goal_cmd", "predicted", "axis")}
        next_sample, end = demo.start_s + float(sim.scenario["warmup_s"]), demo.start_s + seconds
        while sim.time < end:
            loop.step()
            if sim.time + 1e-9 < next_sample:
                continue
            next_sample += SAMPLE_S
            command, selection = loop.continuous.command, loop.continuous._selection
            predicted = loop.continuous.predictors[selection[0]].predict(sim.time) if selection else None
            if command is None or command.goal_world is None or predicted is None:
                continue                      # the velocity servo does not have the arm
            tip = sim.true_tip_position()
            ball = sim.world.prop_pose(sim.target)[:3, 3]
            axis = loop.scheduler.planner.axis_for(tip, ball, sim.tip_solver.fk(sim.controller.q)[:3, 2])
            for key, value in (("t", sim.time), ("tip", tip), ("ball", ball), ("axis", axis),
                               ("goal_true", loop.config.goal.touch_point(ball, axis)),
                               ("goal_cmd", np.asarray(command.goal_world)), ("predicted", predicted)):
                rows[key].append(value)
        return {k: np.asarray(v, dtype=float) for k, v in rows.items()}
    finally:
        sim.close()


def split(error: np.ndarray, motion: np.ndarray, axis: np.ndarray) -> dict:
    """RMS (mm) of ``error`` (N, 3) and of its parts along ``motion`` and ``axis`` (unit rows), with their means."""
    along_motion = np.sum(error * motion, axis=1)
    along_axis = np.sum(error * axis, axis=1)
    rest = error - along_motion[:, None] * motion
    rest -= np.sum(rest * axis, axis=1)[:, None] * axis
    rms = lambda x: round(1e3 * float(np.sqrt(np.mean(x ** 2))), 2)   # noqa: E731
    return {"rms_mm": rms(np.linalg.norm(error, axis=1)), "along_motion_rms_mm": rms(along_motion),
            "along_motion_mean_mm": round(1e3 * float(np.mean(along_motion)), 2),
            "along_axis_rms_mm": rms(along_axis), "along_axis_mean_mm": round(1e3 * float(np.mean(along_axis)), 2),
            "rest_rms_mm": rms(np.linalg.norm(rest, axis=1))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=int, required=True)
    parser.add_argument("--path", default="circle")
    parser.add_argument("--speed", type=float, default=0.15)
    parser.add_argument("--seconds", type=float, default=25.0, help="after the catch, warm-up included")
    parser.add_argument("--gain-per-s", type=float, default=None)
    parser.add_argument("--truth-prediction", action="store_true",
                        help="the servo gets the true ball and its velocity (what the servo alone leaves)")
    parser.add_argument("--model", choices=MODELS, default=None, help="the predictor's motion model for this run")
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)
    if 21 <= args.build <= 25:
        parser.error("builds 21-25 are held out: this check reads the truth")
    r = record(args.build, args.path, args.speed, args.seconds, args.gain_per_s, args.truth_prediction, args.model)
    if len(r["t"]) < 10:
        print("the velocity servo never had the arm", file=sys.stderr)
        return 1
    velocity = np.gradient(r["ball"], r["t"], axis=0)
    motion = velocity / np.maximum(np.linalg.norm(velocity, axis=1, keepdims=True), 1e-9)
    out = {"build": args.build, "path": args.path, "speed_mps": args.speed, "samples": int(len(r["t"])),
           "gain_per_s": args.gain_per_s, "truth_prediction": args.truth_prediction,
           "model": None if args.truth_prediction else args.model or prediction_params().model,
           "total": split(r["tip"] - r["goal_true"], motion, r["axis"]),
           "prediction": split(r["goal_cmd"] - r["goal_true"], motion, r["axis"]),
           "servo": split(r["tip"] - r["goal_cmd"], motion, r["axis"]),
           "target_estimate": split(r["predicted"] - r["ball"], motion, r["axis"])}
    error = r["predicted"] - r["ball"]
    for window_s in (0.1, 0.5, 1.0):
        n = max(1, int(round(window_s / SAMPLE_S)))
        kernel = np.ones(n) / n
        smooth = np.stack([np.convolve(error[:, i], kernel, mode="valid") for i in range(3)], axis=1)
        out[f"target_estimate_smoothed_{window_s}s_rms_mm_xyz"] = [round(1e3 * float(v), 2)
                                                                    for v in np.sqrt(np.mean(smooth ** 2, axis=0))]
    text = json.dumps(out, indent=2)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
