"""The in-process experiment runner's command line. Writes DIR/summary.json and DIR/trials.csv
(after every trial, atomically)."""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration.io import Calibration, load_calibration, save_calibration, shipped_calibration_file
from hybrid_vs.config import ConfigError, load_config, load_yaml
from hybrid_vs.experiments import refine
from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build, tcp_for_build
from hybrid_vs.experiments.faults import FAULTS, make_fault
from hybrid_vs.experiments.follow import run_follow, run_records, summarise_follow
from hybrid_vs.experiments.report import figures_table, plot_bars, plot_distances, plot_paths
from hybrid_vs.experiments.results import resume_trials, summarise, write_summary, write_trials
from hybrid_vs.experiments.servo import replanner_config
from hybrid_vs.experiments.servoing import TrialRules, run_trials
from hybrid_vs.experiments.tracking import is_tracking, run_tracking
from hybrid_vs.factory_kinematics import kinematics_label
from hybrid_vs.planning.handover import CONTROLLERS, load_continuous_config
from hybrid_vs.sim.errors import SOURCES, WORLDS, active_errors, with_world
from hybrid_vs.sim.rendering import RENDERERS
from hybrid_vs.sim.simulation import Simulation, factory_kinematics
from hybrid_vs.sim.staging import STAGES

MODES = ("hybrid", "kinect_only")


def _waypoints(path: str) -> list:
    data = load_yaml(path)  # YAML is a superset of JSON
    try:
        arr = np.asarray(data, dtype=float) if isinstance(data, list) else None
    except (TypeError, ValueError):
        arr = None
    if arr is None or arr.ndim != 2 or arr.shape[1] != 3 or not np.all(np.isfinite(arr)) or len(arr) == 0:
        raise ConfigError(f"--waypoints {path}: expected a list of [x, y, z] in world (m), got {data!r}")
    return arr.tolist()


def build_parser() -> argparse.ArgumentParser:
    scenarios = sorted(load_config("scenarios")["scenarios"])
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.experiments", description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", required=True, choices=scenarios)
    parser.add_argument("--mode", default="hybrid", choices=MODES)
    parser.add_argument("--trials", type=int, default=8, help="number of trials (default: %(default)s)")
    parser.add_argument("--seed", type=int, default=0, help="simulator seed (default: %(default)s)")
    parser.add_argument("--out", required=True, help="results folder")
    parser.add_argument("--waypoints", help="YAML/JSON list of target positions [x, y, z] (world, m)")
    parser.add_argument("--workers", type=int, default=None,
                        help="render worker processes (default: config/sim.yaml; 0 inline)")
    parser.add_argument("--tcp-speed-limit", type=float, default=default_tcp_speed_limit(),
                        help="m/s (default: config/workcell.yaml, %(default)s)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished trials in --out (same scenario, mode, seed) and run the rest")
    parser.add_argument("--build", type=int, default=None,
                        help="the cell as built (mount_error.seed): calibrate it (cached) and run on that "
                             "calibration (default: the shipped build and config/calibration.yaml)")
    parser.add_argument("--calibration", default=None, metavar="FILE",
                        help="run on this calibration file instead (e.g. the build's with every error source on, "
                             "for the error budget's rows)")
    parser.add_argument("--renderer", default=None, choices=RENDERERS,
                        help="the simulated cameras' renderer (default: config/sim.yaml's)")
    parser.add_argument("--world", default=None, choices=WORLDS,
                        help="paper: the real cell's error sources (config/sim.yaml errors); ideal: none of them "
                             "(default: config/sim.yaml's world)")
    parser.add_argument("--off", nargs="+", default=[], metavar="SOURCE", choices=sorted(SOURCES),
                        help="switch these error sources off (the error budget's rows)")
    parser.add_argument("--controller", default=None, choices=CONTROLLERS,
                        help="segmented: the paper's method throughout; hybrid: the velocity servo for the "
                             "final approach (default: config/velocity_servo.yaml's)")
    parser.add_argument("--speed", type=float, default=None, metavar="M_PER_S",
                        help="follow: this speed only (default: the scenario's speeds_mps)")
    parser.add_argument("--path", default=None, metavar="NAME",
                        help="follow: this path only (circle or figure_eight; default: both)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="follow: each path's scored length, warm-up included (default: the scenario's "
                             "duration_s; experiment.launch's follow_duration)")
    parser.add_argument("--refine", action="store_true",
                        help="tracking_etoh(_corners): measure the tracking, then servo on the moving ball for 3 "
                             "simulated minutes while the Kinects' poses are refined online from the stereo "
                             "(config/refinement.yaml), then measure it again with the refined calibration "
                             "(summary: median_error_mm after, median_error_mm_before; calibration_refined.yaml)")
    parser.add_argument("--fault", default="none", choices=["none", *FAULTS],
                        help="inject a fault (config/faults.yaml; default: %(default)s)")
    parser.add_argument("--factory-kinematics", action="store_true",
                        help="the planner's model of the arm takes the simulated arm's factory calibration (what "
                             "ur_calibration extracts from a UR, as kinematics_file:= takes it through ROS) in place "
                             "of the nominal kinematics; the build is calibrated on it too (cached apart)")
    parser.add_argument("--stereo-tcp", action="store_true",
                        help="the planner's tool tip as the wrist stereo measures it on the build (the marker held "
                             "on the tip, hybrid_vs.calibration.tcp; cached per build and tool) in place of the "
                             "URDF's design tip; needs --build")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.trials < 1:
        parser.error("--trials must be at least 1")
    if not 0.0 < args.tcp_speed_limit <= 1.0:
        parser.error("--tcp-speed-limit must be in (0, 1] m/s")
    try:
        waypoints = _waypoints(args.waypoints) if args.waypoints else None
    except ConfigError as err:
        parser.error(str(err))
    if not (is_tracking(args.scenario) or args.scenario in STAGES or args.scenario == "follow"):
        parser.error(f"--scenario {args.scenario}: only {', '.join(STAGES)}, follow and the tracking scenarios "
                     "(tracking_etoh, tracking_einh) run in-process so far")
    if (args.speed is not None or args.path is not None or args.duration is not None) and args.scenario != "follow":
        parser.error("--speed, --path and --duration belong to --scenario follow")
    if args.duration is not None and not 0.0 < args.duration <= 3600.0:
        parser.error(f"--duration {args.duration}: must be in (0, 3600] s")
    if args.resume and args.scenario not in STAGES:
        parser.error(f"--resume: only the servoing experiments ({', '.join(STAGES)}) resume")
    if args.fault != "none" and args.scenario not in STAGES:
        parser.error(f"--fault {args.fault}: faults apply to the servoing scenarios ({', '.join(STAGES)})")
    fault = make_fault(args.fault, args.seed) if args.fault != "none" else None
    if fault is not None and fault.scenarios and args.scenario not in fault.scenarios:
        parser.error(f"--fault {args.fault} applies to {', '.join(fault.scenarios)}, not {args.scenario}")
    if args.refine and args.scenario not in ("tracking_etoh", "tracking_etoh_corners"):
        parser.error("--refine belongs to --scenario tracking_etoh or tracking_etoh_corners")
    if args.build is not None and args.build < 0:
        parser.error("--build must be a non-negative integer")
    if args.factory_kinematics and args.refine:
        parser.error("--factory-kinematics does not go with --refine yet")
    if args.factory_kinematics and args.build is None and args.calibration is None:
        parser.error("--factory-kinematics needs --build (calibrated on it) or a --calibration made on it")
    if args.stereo_tcp and (args.build is None or args.calibration is not None):
        parser.error("--stereo-tcp needs --build (the tip is measured on the build's own calibration)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    controller = load_continuous_config(args.controller).controller
    run = {"runner": "inprocess", "scenario": args.scenario, "mode": args.mode, "seed": args.seed,
           "trials": args.trials, "waypoints": waypoints, "fault": args.fault, "controller": controller}
    if args.build is not None:
        run["build"] = args.build
    if args.scenario == "follow":
        run.update(speed_mps=args.speed, path=args.path)
        if args.duration is not None:
            run["duration_s"] = args.duration
    if args.factory_kinematics:
        run["kinematics"] = "factory"
    if args.stereo_tcp:
        run["tcp"] = "stereo"
    if args.world is not None or args.off:
        run["world"] = args.world or str(load_config("sim").get("world", "paper"))
        run["errors_off"] = sorted(args.off)
    if not args.resume:
        for stale in ("run.json", "trials.csv", "summary.json"):
            (out / stale).unlink(missing_ok=True)
    try:
        done = resume_trials(out, run)
    except ValueError as err:
        parser.error(f"--resume: {err}")
    if len(done) >= args.trials:
        parser.error(f"--resume: {out} already holds {len(done)} trials of the {args.trials} asked")
    wall0 = time.perf_counter()
    sim_cfg = with_world(load_config("sim"), args.world, tuple(args.off))
    if args.renderer is not None:
        sim_cfg["renderer"] = args.renderer
    calibration, calibration_file = None, None
    if args.build is not None:
        sim_cfg = build_sim_config(args.build, sim_cfg)
    kinematics = factory_kinematics(sim_cfg) if args.factory_kinematics else None
    if args.build is not None and args.calibration is None:
        calibration, calibration_file = calibration_for_build(args.build, sim_cfg, kinematics=kinematics)
    if args.calibration is not None:
        try:
            calibration, calibration_file = load_calibration(args.calibration), Path(args.calibration)
        except ConfigError as err:
            parser.error(f"--calibration: {err}")
    tcp = None
    if args.stereo_tcp:
        tool = str(load_config("scenarios")["scenarios"][args.scenario]["tool"])
        tcp = tcp_for_build(args.build, tool, sim_cfg, kinematics=kinematics)[0].tool0_p_tip_m
    sim = Simulation(args.scenario, args.tcp_speed_limit, seed=args.seed, sim_cfg=sim_cfg, waypoints=waypoints,
                     render_workers=args.workers, extra_props=fault.props if fault is not None else (),
                     kinematics=kinematics, tcp=tcp)
    try:
        with tqdm(total=args.trials, initial=len(done), desc=f"{args.scenario} trials", unit="trial") as bar:
            def progress(so_far):
                write_trials(out / "trials.csv", so_far)  # every finished trial is kept
                bar.update(1)
            if args.scenario == "follow":
                try:
                    def keep_runs(so_far):   # every finished run is kept
                        write_summary(out / "runs.json", {"runs": run_records(so_far)})
                        bar.update(1)
                    runs = run_follow(sim, args.mode, controller, calibration,
                                      None if args.speed is None else [args.speed],
                                      None if args.path is None else [args.path], progress=keep_runs,
                                      duration_s=args.duration)
                except ValueError as err:
                    parser.error(str(err))
                results = []
            elif args.scenario in STAGES:
                results = run_trials(sim, args.mode, args.trials, progress=progress, fault=fault, done=done,
                                     calibration=calibration, controller=controller)
            elif args.refine:
                sim, results, refined = _refined_tracking(sim, args, sim_cfg, calibration, out, progress)
            else:
                results = run_tracking(sim, args.trials, progress=progress, calibration=calibration)
        extra = {} if fault is None else {"fault": fault.name, "fault_events": fault.events}
        if args.refine:
            extra.update(refined)
        extra["build"] = int(sim_cfg["mount_error"]["seed"])
        extra["controller"] = controller
        extra["kinematics"] = kinematics_label(kinematics is not None)
        extra["tcp"] = "stereo" if tcp is not None else "design"
        extra["world"] = str(sim_cfg.get("world", "paper"))
        extra["errors_on"] = sorted(active_errors(sim_cfg))
        extra["refused_commands"] = sim.refusals   # commands the arm refused (dropped, as the driver does)
        if calibration_file is not None:
            extra["calibration_file"] = str(calibration_file)
        if args.scenario == "follow":
            extra.update(sim_s=sim.time, wall_s=time.perf_counter() - wall0)
            summary = summarise_follow(runs, controller, args.mode, args.seed, extra)
            write_summary(out / "summary.json", summary)
            print(json.dumps(summary, indent=2))
            return 0
        timeout_s = TrialRules.of(sim.scenario).timeout_s if args.scenario in STAGES else None
        summary = summarise(args.scenario, args.mode, "inprocess", args.seed, results, sim.time,
                            time.perf_counter() - wall0, extra=extra, timeout_s=timeout_s)
        write_summary(out / "summary.json", summary)
        write_plots(out, summary, results, sim)
    finally:
        sim.close()
    print(json.dumps(summary, indent=2))
    print(figures_table(summary))
    return 0


def _refined_tracking(sim: Simulation, args: argparse.Namespace, sim_cfg: dict, calibration: Optional[Calibration],
                      out: Path, progress) -> tuple[Simulation, list, dict]:
    """--refine: the tracking on ``sim`` with ``calibration``, the refinement's learning run,
    and the tracking again on a fresh simulation (same seed) with the refined calibration.
    Returns (that simulation, its results, the summary's refinement entries)."""
    base = calibration or load_calibration(shipped_calibration_file(sim_cfg.get("world")))
    before = run_tracking(sim, args.trials, calibration=base)
    sim.close()
    refined, refiner, einh_s = refine.learn_refinement(sim_cfg, args.seed, base, workers=args.workers)
    save_calibration(refined, out / "calibration_refined.yaml",
                     header="# The calibration refined online (python -m hybrid_vs.experiments --refine)\n")
    sim = Simulation(args.scenario, args.tcp_speed_limit, seed=args.seed, sim_cfg=sim_cfg,
                     render_workers=args.workers)
    results = run_tracking(sim, args.trials, progress=progress, calibration=refined)
    samples = [e for t in before for e in t.error_samples_mm]
    return sim, results, {
        "median_error_mm_before": float(np.median(samples)) if samples else None,
        "refinement": {"learn_s": refine.LEARN_S, "einh_s": einh_s,
                       "kinects": {n: asdict(st) for n, st in refiner.state.items()}}}


def write_plots(out: Path, summary: dict, results: list, sim: Simulation) -> None:
    """The run's PNGs: distance to the goal per trial, the 3D paths, ours against the paper."""
    histories = [r.history for r in results if r.history]
    if histories:
        tolerance = replanner_config(sim.target).goal.tolerance_m
        plot_distances(histories, out / "distance.png", tolerance)
        goals = sim.scenario.get("locations", sim.demonstrator.waypoints)
        plot_paths(np.asarray(goals, dtype=float), histories, out / "paths.png")
    plot_bars([summary], out / "paper.png")
