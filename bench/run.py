#!/usr/bin/env python3
"""hybrid_vs benchmarks: prints one JSON object of figures (and writes it with --json FILE).

    python bench/run.py --json bench/results.json [--quick]

Figures (medians over repeats; machines are noisy, so compare ratios within one run):
- ik_solve_rate, ik_solve_ms_median: IK on random reachable poses (random seeds); the same with
  _calibrated: on an arm with a factory calibration (joint origins off by a real UR's
  deviations, 0.4 mm and 3 mrad), solved from the closed form refined on its chain.
- sim_rtf: simulated / wall seconds of the full simulator (four Kinects at 5 Hz, the stereo
  sensor at 10 Hz, rendered by the configured workers), without ROS.
- render_ms_median: per camera kind, wall time a worker spends on one frame.
- kinect_tracker_ms_median (one sd frame), stereo_tracker_ms_median (one 720x480 frame): the
  trackers' cores on a rendered frame (bench/bench_perception.py).
- planner_segment_ms_median (and p90): one replanning segment, eq. 1 + eq. 2 + time
  parametrisation, through the ball scenario's 22 waypoints (bench/bench_planner.py); and
  trajectory_check_ms_median (check_trajectory, which the bridge and the safety node run on
  every command, on those segments; trajectory_check_ms_per_2s_median scaled to 2 s of motion).
- render_kinect_ms_median, render_stereo_ms_median (OpenGL) beside render_kinect_ms_tinyrenderer,
  render_stereo_ms_tinyrenderer: render plus sensor model of one frame, as a render worker does,
  on the same recorded frames (bench/bench_render.py), with Embree's ray casting for comparison.
- graph_rtf: the whole workcell.launch on the ball, simulated / wall s with real_time_factor 0,
  over a 60-simulated-second soak (bench/soak.py), with the frames each tracker dropped.
"""
from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from hybrid_vs.description import workcell_urdf
from hybrid_vs.factory_kinematics import LINK_JOINTS, apply_factory_kinematics
from hybrid_vs.kinematics import IKSolver, ik_benchmark
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.urdf_chain import UrdfModel

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_perception  # noqa: E402  (bench/ is not a package)
import bench_planner  # noqa: E402
import bench_render  # noqa: E402


def bench_ik(n: int, seed: int) -> dict:
    solver = IKSolver(UrdfModel.from_string(workcell_urdf("touch")), "world", "tip")
    out = ik_benchmark(solver, n, np.random.default_rng(seed))
    out["ik_poses"] = out.pop("n")
    calibrated = IKSolver(UrdfModel.from_string(calibrated_urdf(seed)), "world", "tip", calibrated=True)
    cal = ik_benchmark(calibrated, max(1, n // 10), np.random.default_rng(seed))
    out["ik_solve_rate_calibrated"] = cal["ik_solve_rate"]
    out["ik_solve_ms_median_calibrated"] = cal["ik_solve_ms_median"]
    return out


def calibrated_urdf(seed: int, size_m: float = 4e-4, size_rad: float = 3e-3) -> str:
    """The touch tool's workcell URDF with its six arm joint origins off the nominal by uniform
    deviations of a real UR's factory calibration size (../shared/DRIVERS.md)."""
    rng = np.random.default_rng(seed)
    urdf = workcell_urdf("touch")
    joints = {j.get("name"): j for j in ET.fromstring(urdf).iter("joint")}
    origins = {}
    for name in LINK_JOINTS.values():
        origin = joints[name].find("origin")
        xyz = [float(v) + rng.uniform(-size_m, size_m) for v in origin.get("xyz").split()]
        rpy = [float(v) + rng.uniform(-size_rad, size_rad) for v in origin.get("rpy").split()]
        origins[name] = (*xyz, *rpy)
    return apply_factory_kinematics(urdf, origins)


def bench_sim(scenario: str, sim_seconds: float, workers: int | None) -> dict:
    started = time.perf_counter()
    sim = Simulation(scenario, tcp_speed_limit=0.25, render_workers=workers)
    startup_s = time.perf_counter() - started
    render = {"kinect": [], "stereo": []}
    frames = 0
    try:
        t0 = time.perf_counter()
        while sim.time < sim_seconds:
            out = sim.step()
            for frame in out.frames:
                frames += 1
                render["stereo" if frame.camera == "stereo" else "kinect"].append(frame.render_s)
        wall = time.perf_counter() - t0
    finally:
        sim.close()
    return {
        "sim_rtf": sim.time / wall,
        "sim_seconds": sim.time,
        "sim_wall_seconds": wall,
        "sim_startup_seconds": startup_s,
        "sim_frames": frames,
        "render_ms_median": {k: 1000.0 * float(np.median(v)) if v else None for k, v in render.items()},
        "render_workers": sim.sim_cfg["render_workers"] if workers is None else workers,
        "sim_scenario": scenario,
    }


def bench_graph(sim_minutes: float) -> dict:
    """graph_rtf and the dropped frames from bench/soak.py (it starts its own roscore)."""
    with tempfile.TemporaryDirectory(prefix="hybrid_vs_graph_") as tmp:
        out = Path(tmp) / "soak.json"
        subprocess.run([sys.executable, str(Path(__file__).resolve().parent / "soak.py"), "--sim-minutes",
                        str(sim_minutes), "--sample-s", "10", "--json", str(out)], check=True,
                       stdout=subprocess.DEVNULL, timeout=3600)
        soak = json.loads(out.read_text(encoding="utf-8"))
    dropped = [d["dropped_fraction"] for d in soak["dropped"].values() if d["dropped_fraction"] is not None]
    return {"graph_rtf": soak["graph_rtf"], "graph_sim_minutes": soak["sim_minutes"],
            "graph_dropped_fraction_max": max(dropped) if dropped else None, "graph_dropped": soak["dropped"],
            "graph_topics_hz": {t: v["hz_median_second_half"] for t, v in soak["topics"].items()}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="also write the figures to this file")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    parser.add_argument("--scenario", default="idle", help="scenario for sim_rtf (default: %(default)s)")
    parser.add_argument("--workers", type=int, default=None, help="render workers (default: config/sim.yaml)")
    parser.add_argument("--no-graph", action="store_true", help="leave out graph_rtf (the ROS soak)")
    args = parser.parse_args(argv)

    figures: dict = {"machine": platform.node(), "python": platform.python_version()}
    figures.update(bench_ik(1000 if args.quick else 10000, seed=0))
    figures.update(bench_sim(args.scenario, 3.0 if args.quick else 20.0, args.workers))
    reps = 20 if args.quick else 100
    figures["kinect_tracker_ms_median"] = bench_perception.kinect_tracker_ms_median(reps)
    figures["stereo_tracker_ms_median"] = bench_perception.stereo_tracker_ms_median(reps)
    figures.update(bench_planner.planner_figures(1 if args.quick else 3))
    figures.update(bench_render.render_figures(2.0 if args.quick else 6.0))
    if not args.no_graph:
        figures.update(bench_graph(0.5 if args.quick else 1.0))
    bench_render.emit(figures, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
