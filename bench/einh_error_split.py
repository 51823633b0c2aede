"""Where the EinH error of ``tracking_einh`` comes from, per view: along and across the view axis,
and split into the sensor's own measurement (the estimate's optical point placed with the
sensor's true pose) and the pose the pipeline places it with (calibrated mount, nominal
kinematics). Scoring, not tuning: it reads the simulator's truth. Prints one JSON object a view
and a summary (mm).

Usage: python bench/einh_error_split.py --build 3 [--world paper|ideal] [--seed 1] [--calibration FILE]
       [--off SOURCE...] [--factory-kinematics]
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from hybrid_vs.calibration.io import load_calibration
from hybrid_vs.config import load_config
from hybrid_vs.experiments import tracking
from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build
from hybrid_vs.sim.errors import with_world
from hybrid_vs.sim.simulation import Simulation, factory_kinematics

MM = 1000.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--build", type=int, required=True)
    parser.add_argument("--world", choices=("paper", "ideal"), default="paper")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--calibration", default=None, help="this calibration of the build (default: its cached one)")
    parser.add_argument("--off", nargs="+", default=[], metavar="SOURCE",
                        help="error sources switched off, in the calibration (cached apart) and the run")
    parser.add_argument("--factory-kinematics", action="store_true",
                        help="the planner's model takes the simulated arm's factory calibration (calibrated on it)")
    args = parser.parse_args()
    sim_cfg = build_sim_config(args.build, with_world(load_config("sim"), args.world, tuple(args.off)))
    kinematics = factory_kinematics(sim_cfg) if args.factory_kinematics else None
    if args.calibration:
        calibration = load_calibration(args.calibration)
    else:
        calibration, _ = calibration_for_build(args.build, sim_cfg, kinematics=kinematics)
    sim = Simulation("tracking_einh", 0.25, seed=args.seed, sim_cfg=sim_cfg, render_workers=0, kinematics=kinematics)
    held: dict = {"samples": [], "on": False}

    def on_estimate(est) -> None:
        true = backend.log.truth.at(est.stamp)
        if held["on"] and true is not None:
            held["samples"].append((est.position_world - true, est.position_optical))

    backend = tracking.InProcessTracking(sim, calibration, on_estimate)   # the experiment's own motion and pipeline
    tool0 = sim.model_solver("tool0")
    world_T_target = sim.fixed_target_pose
    mount = calibration.frame("stereo_optical_frame").parent_T_child
    medians = []
    for k, (distance, azimuth, elevation) in enumerate(sim.scenario["viewpoints"]):
        ready, why = backend.begin(k)
        if not ready:
            print(json.dumps({"view": k, "note": why}))
            continue
        held.update(samples=[], on=True)
        backend.measure(k)
        held["on"] = False
        if not held["samples"]:
            print(json.dumps({"view": k, "note": "no estimate"}))
            continue
        view = tracking.viewpoint_pose(world_T_target, distance, azimuth, elevation)
        errors = np.array([e for e, _ in held["samples"]])
        axis = view[:3, 2]
        along = errors @ axis
        across = np.linalg.norm(errors - np.outer(along, axis), axis=1)
        optical = np.mean([p for _, p in held["samples"]], axis=0)
        placed = tool0.fk(sim.controller.q) @ mount          # what the pipeline uses (arm still)
        true_pose = sim.world.stereo_pose()
        at_placed = placed[:3, :3] @ optical + placed[:3, 3]
        at_true = true_pose[:3, :3] @ optical + true_pose[:3, 3]
        measured = true_pose[:3, :3].T @ (at_true - world_T_target[:3, 3])
        medians.append(float(np.median(np.linalg.norm(errors, axis=1))) * MM)
        print(json.dumps({"view": k, "distance_m": distance, "estimates": len(errors),
                          "median_mm": round(medians[-1], 2),
                          "along_mean_mm": round(float(along.mean()) * MM, 2),
                          "across_median_mm": round(float(np.median(across)) * MM, 2),
                          "sensor_error_optical_mm": [round(float(v) * MM, 2) for v in measured],
                          "pose_error_mm": [round(float(v) * MM, 2) for v in at_placed - at_true]}), flush=True)
    sim.close()
    print(json.dumps({"build": args.build, "world": args.world, "seed": args.seed,
                      "median_of_views_mm": round(float(np.median(medians)), 2) if medians else None}))


if __name__ == "__main__":
    main()
