"""Sweeps over scenarios, modes, builds and seeds, each run as one task on Ray:

    python -m hybrid_vs.experiments.sweep --scenarios ball bullseye --modes hybrid kinect_only \\
        --builds 31 32 --seeds 1 2 --trials 22 --out DIR [--controllers segmented hybrid] \\
        [--speeds 0.05 0.15] [--address RAY] [--workers N]

Every (scenario, mode, controller, build, seed), and for ``follow`` every speed, is one in-process
experiment (``python -m hybrid_vs.experiments``, cameras rendered inline) in its own folder
DIR/<scenario>_<mode>[_<controller>][_v<speed, mm/s>]_b<build>_s<seed> (the controller is named
when ``--controllers`` is given);
the builds are calibrated first, one task each (cached, hybrid_vs.experiments.builds). Ray runs
them on a local cluster of ``--workers`` CPUs (default: all) or on the cluster at ``--address``.
DIR/sweep.json holds, per (scenario, mode, controller, speed), the median over its runs of each figure with a 95 %
bootstrap confidence interval of that median, and DIR/sweep.png draws them. Each task is
deterministic for its seed and the bootstrap's generator is fixed, so a sweep's result does not
depend on the number of workers.
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from tqdm import tqdm

from hybrid_vs.config import load_config
from hybrid_vs.experiments.results import write_atomic
from hybrid_vs.planning.handover import CONTROLLERS

FIGURES = ("success_rate", "median_time_to_goal_s", "median_error_mm")
FOLLOW_FIGURES = ("rms_mm", "p95_mm", "lag_s")
BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0


def bootstrap_median(values: Sequence[float], resamples: int = BOOTSTRAP_RESAMPLES,
                     seed: int = BOOTSTRAP_SEED) -> Optional[dict]:
    """{"median", "ci95": [lo, hi]}: the median of ``values`` and the 2.5/97.5 percentiles of the
    medians of ``resamples`` resamples with replacement (None when there is no value)."""
    vals = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if vals.size == 0:
        return None
    rng = np.random.default_rng(seed)
    medians = np.median(vals[rng.integers(0, vals.size, (resamples, vals.size))], axis=1)
    lo, hi = np.percentile(medians, [2.5, 97.5])
    return {"median": float(np.median(vals)), "ci95": [float(lo), float(hi)]}


def median_cell(figure: Optional[dict], scale: float = 1.0, digits: int = 1, unit: str = "") -> str:
    """'median [lo, hi]' of a :func:`bootstrap_median` figure, scaled (the unit after the
    median); '-' without one."""
    if not figure:
        return "-"
    lo, hi = figure["ci95"]
    return f"{figure['median'] * scale:.{digits}f}{unit} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"


def aggregate(tasks: Sequence[dict]) -> list[dict]:
    """The rows of sweep.json: per (scenario, mode, controller, speed), in the order first met,
    over its runs (a row names its controller and speed where the tasks did)."""
    groups: dict[tuple, list[dict]] = {}
    for task in tasks:
        key = (task["scenario"], task["mode"], task.get("controller"), task.get("speed_mps"))
        groups.setdefault(key, []).append(task["summary"])
    rows = []
    for (scenario, mode, controller, speed), summaries in groups.items():
        row = {"scenario": scenario, "mode": mode}
        if controller is not None:
            row["controller"] = controller
        if speed is not None:
            row["speed_mps"] = speed
        row.update(runs=len(summaries), builds=sorted({s["build"] for s in summaries}),
                   seeds=sorted({s["seed"] for s in summaries}))
        for key in FOLLOW_FIGURES if scenario == "follow" else FIGURES:
            row[key] = bootstrap_median([s.get(key) for s in summaries])
        rows.append(row)
    return rows


# trials of each scenario at full length (the paper's Table I)
FULL_LENGTH = {"ball": 22, "bullseye": 24, "straw": 24, "hand": 12}


def task_dir(out: Path, scenario: str, mode: str, build: int, seed: int, controller: Optional[str] = None,
             speed_mps: Optional[float] = None) -> Path:
    name = f"{scenario}_{mode}"
    if controller is not None:
        name += f"_{controller}"
    if speed_mps is not None:
        name += f"_v{round(speed_mps * 1e3)}"
    return out / f"{name}_b{build}_s{seed}"


def finished_task(folder: Path, scenario: str, mode: str, seed: int, trials: int, build: Optional[int],
                  world: Optional[str] = None, off: Sequence[str] = (), controller: Optional[str] = None,
                  speed_mps: Optional[float] = None, factory_kinematics: bool = False,
                  stereo_tcp: bool = False) -> Optional[dict]:
    """The summary.json of a task an earlier sweep finished in ``folder``, if its run.json asked
    for this experiment (scenario, mode, seed, trials, build, world and sources off, controller,
    follow's speed, the arm's model and the tool's tip, as hybrid_vs.experiments.cli records
    them); else None."""
    try:
        run = json.loads((folder / "run.json").read_text(encoding="utf-8"))
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    wanted = {"scenario": scenario, "mode": mode, "seed": seed, "trials": trials, "build": build}
    if controller is not None:
        wanted["controller"] = controller
    if speed_mps is not None:
        wanted["speed_mps"] = speed_mps
    if world is not None or off:
        wanted.update(world=world or summary.get("world"), errors_off=sorted(off))
    if any(run.get(k) != v for k, v in wanted.items()) or ("world" not in wanted and "world" in run):
        return None
    if run.get("kinematics") != ("factory" if factory_kinematics else None):
        return None
    if run.get("tcp") != ("stereo" if stereo_tcp else None):
        return None
    return summary


def _experiment(argv: list[str]) -> dict:
    """One experiment (in a Ray worker): its summary.json."""
    from hybrid_vs.experiments import cli
    if cli.main(argv) != 0:
        raise RuntimeError(f"experiment failed: {' '.join(argv)}")
    out = Path(argv[argv.index("--out") + 1])
    return json.loads((out / "summary.json").read_text(encoding="utf-8"))


def _calibrate(build: int, world: Optional[str] = None, off: Sequence[str] = (), factory: bool = False) -> str:
    from hybrid_vs.config import load_config
    from hybrid_vs.experiments.builds import build_sim_config, calibration_for_build
    from hybrid_vs.sim.errors import with_world
    from hybrid_vs.sim.simulation import factory_kinematics
    cfg = with_world(load_config("sim"), world, tuple(off))
    kinematics = factory_kinematics(build_sim_config(build, cfg)) if factory else None
    return str(calibration_for_build(build, cfg, kinematics=kinematics)[1])


def plot(rows: Sequence[dict], path: Path) -> None:
    """One panel per figure that a row carries: each row's median with its 95 % interval."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    keys = [k for k in FIGURES + FOLLOW_FIGURES if any(k in r for r in rows)]
    fig, axes = plt.subplots(1, len(keys), figsize=(4.5 * len(keys), 3.6), squeeze=False)
    labels = ["\n".join([r["scenario"], r["mode"]] + [str(r[k]) for k in ("controller", "speed_mps") if k in r])
              for r in rows]
    for ax, key in zip(axes[0], keys):
        figs = [r.get(key) for r in rows]
        med = [f["median"] if f else np.nan for f in figs]
        lo = [f["median"] - f["ci95"][0] if f else 0.0 for f in figs]
        hi = [f["ci95"][1] - f["median"] if f else 0.0 for f in figs]
        ax.bar(range(len(rows)), med, yerr=[lo, hi], capsize=4, color="#4477aa")
        ax.set_xticks(range(len(rows)), labels, fontsize=8)
        ax.set_title(key.replace("_", " "))
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.experiments.sweep", description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", required=True)
    parser.add_argument("--modes", nargs="+", default=["hybrid"], choices=["hybrid", "kinect_only"])
    parser.add_argument("--builds", nargs="+", type=int, default=None,
                        help="mount_error seeds (default: the shipped build, config/calibration.yaml)")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--trials", type=int, default=None,
                        help="trials per task (default: each scenario's full length, as the paper's Table I)")
    parser.add_argument("--world", default=None, choices=("paper", "ideal"),
                        help="the simulated world (default: config/sim.yaml's)")
    parser.add_argument("--off", nargs="+", default=[], metavar="SOURCE", help="error sources switched off")
    parser.add_argument("--calibration", default=None, metavar="FILE",
                        help="every task on this calibration file (default: each build's own, calibrated first)")
    parser.add_argument("--controllers", nargs="+", default=None, choices=CONTROLLERS,
                        help="each task with each of these (default: config/velocity_servo.yaml's, unnamed)")
    parser.add_argument("--speeds", nargs="+", type=float, default=None, metavar="M_PER_S",
                        help="follow: one task per speed (default: one task with the scenario's speeds_mps)")
    parser.add_argument("--factory-kinematics", action="store_true",
                        help="every task on the simulated arm's factory calibration (the experiments' "
                             "--factory-kinematics; each build calibrated on it, cached apart)")
    parser.add_argument("--stereo-tcp", action="store_true",
                        help="every task with the tool's tip as the wrist stereo measures it on its build (the "
                             "experiments' --stereo-tcp); needs --builds")
    parser.add_argument("--resume", action="store_true",
                        help="keep the tasks that an interrupted sweep finished in --out (their run.json "
                             "asks for the same experiment) and run the rest")
    parser.add_argument("--out", required=True)
    parser.add_argument("--address", default=None, help="an existing Ray cluster (default: a local one)")
    parser.add_argument("--workers", type=int, default=None, help="CPUs of the local cluster (default: all)")
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    known = load_config("scenarios")["scenarios"]
    for scenario in args.scenarios:
        if scenario not in known:
            parser.error(f"--scenarios: {scenario!r} is not one of {', '.join(sorted(known))}")
    if args.speeds is not None and ("follow" not in args.scenarios or min(args.speeds) <= 0.0):
        parser.error("--speeds: positive speeds (m/s) for --scenarios follow")
    if (args.trials is not None and args.trials < 1) or (args.workers is not None and args.workers < 1):
        parser.error("--trials and --workers must be at least 1")
    if args.stereo_tcp and (args.builds is None or args.calibration is not None):
        parser.error("--stereo-tcp needs --builds (each tip measured on its build's own calibration)")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")          # nothing leaves the machine
    os.environ.setdefault("RAY_ACCEL_ENV_VAR_OVERRIDE_ON_ZERO", "0")
    import ray
    local = {} if args.address else {"num_cpus": args.workers, "_node_ip_address": "127.0.0.1"}  # loopback only
    ray.init(address=args.address, include_dashboard=False, log_to_driver=False, configure_logging=False, **local)
    try:
        experiment = ray.remote(num_cpus=1)(_experiment)
        calibrate = ray.remote(num_cpus=1)(_calibrate)
        builds = args.builds
        if builds is not None and args.calibration is None:   # each build calibrated once, before its experiments
            ray.get([calibrate.remote(b, args.world, args.off, args.factory_kinematics) for b in builds])
        combos = []
        for scenario, mode, controller, build, seed in itertools.product(
                args.scenarios, args.modes, args.controllers or [None], builds or [None], args.seeds):
            speeds = args.speeds if scenario == "follow" and args.speeds else [None]
            combos += [(scenario, mode, controller, speed, build, seed) for speed in speeds]
        refs, meta = [], {}
        for scenario, mode, controller, speed, build, seed in combos:
            folder = task_dir(out, scenario, mode, -1 if build is None else build, seed, controller, speed)
            trials = args.trials if args.trials is not None else FULL_LENGTH.get(scenario, 8)
            task_argv = ["--scenario", scenario, "--mode", mode, "--trials", str(trials), "--seed", str(seed),
                         "--out", str(folder), "--workers", "0"]
            if controller is not None:
                task_argv += ["--controller", controller]
            if speed is not None:
                task_argv += ["--speed", str(speed)]
            if args.world is not None:
                task_argv += ["--world", args.world]
            if args.off:
                task_argv += ["--off", *args.off]
            if args.calibration is not None:
                task_argv += ["--calibration", str(Path(args.calibration).resolve())]
            if build is not None:
                task_argv += ["--build", str(build)]
            if args.factory_kinematics:
                task_argv += ["--factory-kinematics"]
            if args.stereo_tcp:
                task_argv += ["--stereo-tcp"]
            done = (finished_task(folder, scenario, mode, seed, trials, build, args.world, args.off, controller, speed,
                                  args.factory_kinematics, args.stereo_tcp) if args.resume else None)
            ref = ray.put(done) if done is not None else experiment.remote(task_argv)
            refs.append(ref)
            meta[ref] = {"scenario": scenario, "mode": mode, "seed": seed, "out": str(folder)}
            if controller is not None:
                meta[ref]["controller"] = controller
            if speed is not None:
                meta[ref]["speed_mps"] = speed
        results = {}
        pending = list(refs)
        with tqdm(total=len(refs), desc="sweep tasks", unit="task") as bar:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                results[done[0]] = ray.get(done[0])
                bar.update(1)
    finally:
        ray.shutdown()
    tasks = [{**meta[r], "summary": results[r]} for r in refs]   # in the combos' order
    rows = aggregate(tasks)
    write_atomic(out / "sweep.json", json.dumps({"rows": rows, "tasks": tasks}, indent=2) + "\n")
    plot(rows, out / "sweep.png")
    print(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
