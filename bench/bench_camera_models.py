"""Timings of hybrid_vs.sim.camera_models (not a test): prints one JSON object of medians in ms.

    PYTHONPATH=src .venv/bin/python bench/bench_camera_models.py [--repeats N] [--render-repeats N]

Scene: a floor, a table-top box, a few spheres and a cylinder in a pybullet DIRECT client; the
Kinect (512x424, fx = fy = 365 px) looks at it from 2 m, the wrist stereo camera (720x480, 45 deg)
from 0.3 m. The noise models run on the rendered frames (with the colour image and a glossy mask).
The machine's 1-min load average is reported too: other processes on it skew every number.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from typing import Callable

import numpy as np
import pybullet

from hybrid_vs.sim.camera_models import (
    KinectDepthModel,
    KinectNoiseParams,
    PinholeIntrinsics,
    StereoDisparityModel,
    StereoParams,
    add_color_noise,
    render,
)


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 3) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return round(1e3 * float(np.median(times)), 3)


def look_at(eye, target) -> np.ndarray:
    """world_T_optical of a camera at ``eye`` looking at ``target`` (optical y ~ world -z)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    t = np.eye(4)
    t[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    t[:3, 3] = eye
    return t


def build_scene(cid: int) -> list[int]:
    def body(shape, pos, rgba, **kw):
        vs = pybullet.createVisualShape(shape, rgbaColor=rgba, physicsClientId=cid, **kw)
        return pybullet.createMultiBody(0, baseVisualShapeIndex=vs, basePosition=pos, physicsClientId=cid)

    body(pybullet.GEOM_BOX, [0, 0, -0.01], [0.6, 0.6, 0.6, 1], halfExtents=[3, 3, 0.01])
    body(pybullet.GEOM_BOX, [0, 0, 0.35], [0.5, 0.35, 0.2, 1], halfExtents=[0.5, 0.4, 0.35])
    glossy = [body(pybullet.GEOM_SPHERE, [0.1 * i - 0.2, 0.05 * i, 0.74], [0.9, 0.1, 0.1, 1], radius=0.04)
              for i in range(5)]
    body(pybullet.GEOM_CYLINDER, [0.25, -0.2, 0.8], [0.1, 0.3, 0.8, 1], radius=0.05, length=0.1)
    return glossy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=200, help="calls per noise-model timing")
    ap.add_argument("--render-repeats", type=int, default=15, help="calls per render timing")
    args = ap.parse_args()

    cid = pybullet.connect(pybullet.DIRECT)
    glossy_ids = build_scene(cid)
    kinect = PinholeIntrinsics(512, 424, 365.0, 365.0, 255.5, 211.5)
    stereo = PinholeIntrinsics.from_fov(720, 480, math.radians(45.0))
    kinect_pose = look_at([1.6, -1.2, 1.9], [0.0, 0.0, 0.7])
    stereo_pose = look_at([0.05, -0.05, 1.04], [0.0, 0.02, 0.74])
    near_k, far_k, near_s, far_s = 0.3, 6.0, 0.05, 5.0

    out: dict[str, float | int | str] = {}
    for name, intr, pose, near, far in (("512x424", kinect, kinect_pose, near_k, far_k),
                                        ("720x480", stereo, stereo_pose, near_s, far_s)):
        for seg in (True, False):
            key = f"render_{name}{'' if seg else '_noseg'}_ms"
            def once(intr=intr, pose=pose, near=near, far=far, seg=seg):
                return render(cid, intr, pose, near, far, seg)
            out[key] = median_ms(once, args.render_repeats, 1)

    bgr_k, z_k, seg_k = render(cid, kinect, kinect_pose, near_k, far_k, True)
    bgr_s, z_s, seg_s = render(cid, stereo, stereo_pose, near_s, far_s, True)
    glossy_k, glossy_s = np.isin(seg_k, glossy_ids), np.isin(seg_s, glossy_ids)

    kin = KinectDepthModel(kinect, KinectNoiseParams(), np.random.default_rng(0))
    ste = StereoDisparityModel(StereoParams(f_px=stereo.fx), np.random.default_rng(1))
    rng = np.random.default_rng(2)
    out["kinect_apply_512x424_ms"] = median_ms(lambda: kin.apply(z_k, bgr_k, glossy_k), args.repeats)
    out["kinect_apply_512x424_depth_only_ms"] = median_ms(lambda: kin.apply(z_k), args.repeats)
    # the edge work (lateral noise, over-smoothing) covers the bounding box of the depth edges:
    # the worst case has edges in all four corners
    z_worst = z_k.copy()
    for rows, cols in ((slice(2, 30), slice(2, 30)), (slice(-30, -2), slice(-30, -2))):
        z_worst[rows, cols] = 1.0
    out["kinect_apply_512x424_edges_full_frame_ms"] = median_ms(
        lambda: kin.apply(z_worst, bgr_k, glossy_k), args.repeats)
    out["stereo_apply_720x480_ms"] = median_ms(lambda: ste.apply(z_s, bgr_s, glossy_s), args.repeats)
    out["stereo_apply_720x480_depth_only_ms"] = median_ms(lambda: ste.apply(z_s), args.repeats)
    out["color_noise_512x424_ms"] = median_ms(lambda: add_color_noise(bgr_k, 3.0, rng), args.repeats)
    out["color_noise_720x480_ms"] = median_ms(lambda: add_color_noise(bgr_s, 2.0, rng), args.repeats)
    out["kinect_valid_fraction"] = round(float((kin.apply(z_k, bgr_k, glossy_k) > 0).mean()), 3)
    out["stereo_valid_fraction"] = round(float((ste.apply(z_s, bgr_s, glossy_s) > 0).mean()), 3)
    out["load_average_1min"] = round(os.getloadavg()[0], 2)
    out["cpu_count"] = os.cpu_count() or 0
    pybullet.disconnect(cid)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
