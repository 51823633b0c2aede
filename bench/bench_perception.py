"""Timings of the trackers' cores (not a test): prints one JSON object of medians in ms.

    PYTHONPATH=src .venv/bin/python bench/bench_perception.py [--repeats N]

One realistic frame of each sensor is rendered once by the simulator's own camera pipeline
(hybrid_vs.sim.rendering.CameraRenderer: TinyRenderer, colour noise, the Kinect depth model or
the stereo disparity model), in the 'idle' scene (the demonstrator holding the red ball at
(0.15, 0, 0.60) m, the arm at home): the Kinect frame is kinect1's 512x424 sd frame, the stereo
frame the wrist sensor's 720x480 frame with the ball 0.30 m in front of it. Only
``KinectTracker.process`` / ``StereoTracker.process`` on those frames is timed.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Callable

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.kinematics import load_ur_model
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.trackers import Detection, KinectTracker, StereoTracker, TrackerParams
from hybrid_vs.sim.camera_models import PinholeIntrinsics, StereoDisparityModel
from hybrid_vs.sim.rendering import CameraRenderer, Frame, WorldSpec
from hybrid_vs.sim.simulation import HOLD_OFFSET, camera_specs
from hybrid_vs.sim.world import SimWorld
from hybrid_vs.transforms import transform_points

TARGET = "ball"
BALL_WORLD_M = (0.15, 0.0, 0.60)      # the 'idle' scenario's ball position (m, world)
STEREO_BALL_OPTICAL_M = (0.0, 0.0, 0.30)  # the ball in the stereo's optical frame (m)
KINECT = KINECT_NAMES[0]
SEED = 7
WARMUP = 3


@dataclass
class BenchFrames:
    """The two rendered frames and what the trackers need with them."""

    kinect: Frame
    kinect_intr: PinholeIntrinsics
    kinect_pose: np.ndarray
    stereo: Frame
    stereo_intr: PinholeIntrinsics
    stereo_pose: np.ndarray
    stereo_model: StereoDisparityModel


@lru_cache(maxsize=1)
def bench_frames() -> BenchFrames:
    """Render the Kinect and the stereo frame once (about 0.5 s)."""
    sim_cfg = load_config("sim")
    scen = load_config("scenarios")
    specs = camera_specs(sim_cfg)
    world = SimWorld("touch", list(load_ur_model().joint_names), [TARGET], sim_cfg["mount_error"], SEED,
                     float(sim_cfg["physics_dt"]), -float(load_config("workcell")["table"]["height"]),
                     sim_cfg["person"])
    try:
        world.set_arm(scen["defaults"]["home_q"])
        ball = np.asarray(BALL_WORLD_M)
        world.place(TARGET, ball)
        world.pose_person(ball + np.asarray(HOLD_OFFSET[TARGET]))
        renderer = CameraRenderer(WorldSpec({}), specs, SEED, world=world)
        by_name = {s.name: s for s in specs}
        k_pose = world.kinect_pose(KINECT)
        kinect = renderer.render(KINECT, k_pose, None, 0.0)
        s_pose = world.stereo_pose()
        world.place(TARGET, transform_points(s_pose, np.asarray([STEREO_BALL_OPTICAL_M]))[0])
        stereo = renderer.render("stereo", s_pose, None, 0.0)
        return BenchFrames(kinect, by_name[KINECT].intrinsics, k_pose, stereo, by_name["stereo"].intrinsics,
                           s_pose, renderer.models["stereo"])
    finally:
        world.close()


def _median_ms(fn: Callable[[], object], n: int) -> float:
    for _ in range(WARMUP):
        fn()
    times = []
    for _ in range(max(1, int(n))):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1000.0 * float(np.median(times))


def _params(sensor_cfg: dict) -> TrackerParams:
    return TrackerParams.from_dict(sensor_cfg.get(TARGET, {}))


def kinect_tracker_ms_median(n: int = 50) -> float:
    """Median wall time (ms) of KinectTracker.process on one 512x424 frame of the ball."""
    f = bench_frames()
    tracker = KinectTracker(load_profiles()[TARGET], _params(load_config("targets").get("trackers", {})))
    result = tracker.process(f.kinect.bgr, f.kinect.depth_mm, f.kinect_intr, f.kinect_pose)
    if not isinstance(result, Detection):
        raise RuntimeError(f"bench frame: the Kinect tracker found no ball ({result.reason}: {result.detail})")
    return _median_ms(lambda: tracker.process(f.kinect.bgr, f.kinect.depth_mm, f.kinect_intr, f.kinect_pose), n)


def stereo_tracker_ms_median(n: int = 50) -> float:
    """Median wall time (ms) of StereoTracker.process on one 720x480 frame, ball at 0.3 m."""
    f = bench_frames()
    m = f.stereo_model
    tracker = StereoTracker(load_profiles()[TARGET], _params(load_config("targets").get("trackers", {})))

    def run() -> object:
        return tracker.process(f.stereo.bgr, f.stereo.disparity, m.f_px, m.baseline_m, f.stereo_intr.cx,
                               f.stereo_intr.cy, m.min_disparity, m.max_disparity, f.stereo_pose)

    result = run()
    if not isinstance(result, Detection):
        raise RuntimeError(f"bench frame: the stereo tracker found no ball ({result.reason}: {result.detail})")
    return _median_ms(run, n)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50, help="timed calls per tracker")
    args = parser.parse_args()
    out = {
        "kinect_tracker_ms_median": kinect_tracker_ms_median(args.repeats),
        "stereo_tracker_ms_median": stereo_tracker_ms_median(args.repeats),
        "repeats": args.repeats,
        "load_average_1min": os.getloadavg()[0],
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
