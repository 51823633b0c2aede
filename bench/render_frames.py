"""The published frames of a ball run, saved, and two such files compared (not a test).

    python bench/render_frames.py --out FILE [--frames N]     (at each commit)
    python bench/render_frames.py --compare OLD NEW

The first records a short ball run as bench/bench_render.py does and renders its first ``N``
frames through ``CameraRenderer.render`` (the drawing alone, then the colour and the depth or
disparity that the camera publishes) into FILE (.npz). The second prints, per kind, the largest
difference between two such files and the share of the values that differ: what a change to the
renderer or the sensor models did to the images.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_render  # noqa: E402

KINDS = ("draw", "colour", "depth")


def save(out: str, frames: int) -> None:
    from hybrid_vs.sim.rendering import CameraRenderer
    from hybrid_vs.sim.simulation import camera_specs
    cv2.setNumThreads(1)
    sim, shots = bench_render.record(2.0)
    renderer = CameraRenderer(sim.world_spec, camera_specs(sim.sim_cfg), bench_render.SEED, renderer="gl",
                              gl_threads=1)
    images = {}
    try:
        for i, (camera, pose, snapshot, at, velocity) in enumerate(shots[:frames]):
            images[f"draw{i}"] = renderer._draw(renderer.cameras[camera], pose, snapshot)[0]
            frame = renderer.render(camera, pose, snapshot, at, camera_velocity=velocity)
            images[f"colour{i}"] = frame.bgr
            images[f"depth{i}"] = frame.depth_mm if frame.depth_mm is not None else frame.disparity
    finally:
        renderer.close()
        sim.close()
    np.savez_compressed(out, **images)


def compare(old: str, new: str) -> dict:
    a, b = np.load(old), np.load(new)
    result = {}
    for kind in KINDS:
        keys = sorted(k for k in a.files if k.startswith(kind))
        if keys != sorted(k for k in b.files if k.startswith(kind)):
            raise SystemExit(f"{old} and {new} hold different frames")
        largest, shares = 0.0, []
        for k in keys:
            d = np.abs(np.nan_to_num(a[k].astype(float)) - np.nan_to_num(b[k].astype(float)))
            largest = max(largest, float(d.max()))
            shares.append(float((d > 0).mean()))
        result[kind] = {"frames": len(keys), "largest_difference": round(largest, 3),
                        "share_differing_median": round(float(np.median(shares)), 6),
                        "share_differing_max": round(float(np.max(shares)), 6)}
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--compare", nargs=2, metavar=("OLD", "NEW"))
    args = parser.parse_args()
    if bool(args.out) == bool(args.compare):
        parser.error("give --out FILE or --compare OLD NEW")
    if args.frames < 1:
        parser.error("--frames must be at least 1")
    if args.out:
        save(args.out, args.frames)
    else:
        print(json.dumps(compare(*args.compare), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
