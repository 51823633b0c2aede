#!/usr/bin/env python3
"""The wrist stereo's depth steps on a flat target: the plane of all points against the plane of
the step boundaries, one frame and five frames fused while the arm moves.

The paper puts its EinH error down to the stereo's ~7 mm planes. Two ways below the step that
its conclusion suggests are measured here on the simulator's own stereo model
(hybrid_vs.sim.stereo_model), on a disk of 5 cm radius (the bulls-eye's size) seen at 0.24-0.36 m
and 0-0.5 rad off its normal:

- ``centroid``: the paper's, the mean of the target's points;
- ``points``: the tracker's ``surface: plane`` (hybrid_vs.perception.surface): the total least
  squares plane of every point, each pixel's ray cast onto it, the centre their area-weighted mean;
- ``boundaries``: where two neighbouring pixels of the target lie on neighbouring planes, the
  true depth between them is the half step; the plane is fitted to those boundary points (where
  they span the disk; where they lie on one line, the plane of all points is moved through them),
  and the centre cast as above.

Each is scored on one frame and on the mean of five frames between which the target moved up to
7 mm along the axis (the arm's motion, known from its joints, taken out), for three noise models:
``paper`` (the paper world's block matching, config/sim.yaml ``stereo_block_matching`` and
``stereo_edge_fattening``), ``ideal`` (independent noise per pixel before rounding, the ideal
world's) and ``no_noise`` (a pure quantiser). The error is the centre's distance from the disk's
true centre (mm). The ball (radius 4 cm, 0.26-0.36 m) is scored the same way, one frame at a time:
the paper's centre of mass moved 2r/3 along its ray (``cap``) against the tracker's ``surface:
sphere`` (the cone of the outer contour and the points' distance). This reads the truth: it is a
bench, not part of the package.

    python bench/plane_steps.py [--trials 40] [--seed 1] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Optional

import numpy as np

from hybrid_vs.config import load_config
from hybrid_vs.perception.points import points_from_disparity
from hybrid_vs.perception.surface import PlaneFit, contour_rays, fit_plane, mask_rays, planar_centre, sphere_centre
from hybrid_vs.sim.errors import active_errors, with_world
from hybrid_vs.sim.stereo_model import StereoDisparityModel, StereoErrors, StereoParams

WIDTH, HEIGHT = 720, 540
DISK_RADIUS_M = 0.05
DEPTHS_M = (0.24, 0.36)
TILTS_RAD = (0.0, 0.1, 0.25, 0.5)
FRAMES = 5
MOTION_M = 0.007           # the target's shift along the axis between fused frames, at most (m)
MIN_POINTS = 15
METHODS = ("centroid", "points", "boundaries")
LINE_SPREAD_M = 0.01       # boundary points whose spread across their line is under this lie on one line


def pixel_rays(f_px: float) -> np.ndarray:
    """(H, W, 3) the ray (z = 1) through every pixel's centre (:func:`mask_rays` of the whole image)."""
    return mask_rays(np.ones((HEIGHT, WIDTH), bool), f_px, f_px, WIDTH / 2.0, HEIGHT / 2.0).reshape(HEIGHT, WIDTH, 3)


def render_disk(params: StereoParams, z0_m: float, tilt_rad: float, azimuth_rad: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(the perfect depth image (m, inf off the disk), the disk's mask, its centre (m)) for a disk
    on the optical axis at ``z0_m`` whose normal is ``tilt_rad`` off the axis toward ``azimuth_rad``."""
    centre = np.array([0.0, 0.0, z0_m])
    normal = np.array([math.sin(tilt_rad) * math.cos(azimuth_rad), math.sin(tilt_rad) * math.sin(azimuth_rad),
                       -math.cos(tilt_rad)])
    rays = pixel_rays(params.f_px)
    depth = (normal @ centre) / (rays @ normal)
    inside = np.linalg.norm(rays * depth[..., None] - centre, axis=-1) <= DISK_RADIUS_M
    return np.where(inside, depth, np.inf).astype(np.float32), inside, centre


def boundary_points(disparity: np.ndarray, mask: np.ndarray, model: StereoDisparityModel) -> np.ndarray:
    """(N, 3) points (m) midway between each pair of neighbouring target pixels on neighbouring
    planes, at the half step between their depths."""
    d = disparity.astype(np.float64)
    valid = mask & (d > 0.0)
    z = np.where(valid, model.f_px * model.baseline_m / np.where(valid, d, 1.0), np.nan)
    pairs = [(z[:, :-1], z[:, 1:], (0.5, 0.0)), (z[:-1, :], z[1:, :], (0.0, 0.5))]
    steps = np.concatenate([np.abs(a - b)[np.isfinite(a) & np.isfinite(b) & (a != b)] for a, b, _ in pairs])
    if steps.size == 0:
        return np.zeros((0, 3))
    step = float(np.median(steps))       # most neighbours that differ are one plane apart
    cx, cy, f = WIDTH / 2.0, HEIGHT / 2.0, model.f_px
    out = []
    for a, b, (du, dv) in pairs:
        one = np.isfinite(a) & np.isfinite(b) & (a != b) & (np.abs(a - b) < 1.5 * step)
        vv, uu = np.nonzero(one)
        zm = 0.5 * (a[one] + b[one])
        out.append(np.stack([(uu + du - cx) / f * zm, (vv + dv - cy) / f * zm, zm], axis=-1))
    return np.concatenate(out)


def boundary_plane(boundary: np.ndarray, points: np.ndarray) -> Optional[PlaneFit]:
    """The plane of the boundary points where they span the target; where they lie on one line,
    the plane of all ``points`` moved through them; where there are none, the plane of all points."""
    base = fit_plane(points, MIN_POINTS)
    if base is None or boundary.shape[0] < MIN_POINTS:
        return base
    plane = fit_plane(boundary, MIN_POINTS)
    if plane is not None:
        kept = boundary[plane.inliers]
        spread = np.linalg.svd(kept - kept.mean(axis=0), compute_uv=False)
        if spread[1] / math.sqrt(kept.shape[0]) > LINE_SPREAD_M:
            return plane
    return PlaneFit(base.normal, float(np.median(boundary @ base.normal)), base.rms_m, base.inliers)


def noise_models() -> dict[str, tuple[StereoParams, StereoErrors]]:
    paper = active_errors(with_world(load_config("sim"), "paper"))
    return {"paper": (StereoParams(), StereoErrors.from_sources(
                {k: v for k, v in paper.items() if k in ("stereo_block_matching", "stereo_edge_fattening")})),
            "ideal": (StereoParams(), StereoErrors()),
            "no_noise": (StereoParams(plane_noise_std=0.0), StereoErrors())}


def errors_of_frame(model: StereoDisparityModel, z0_m: float, tilt_rad: float,
                    azimuth_rad: float) -> list[np.ndarray]:
    """The ``centroid``, ``points`` and ``boundaries`` centres minus the truth (m) in one frame."""
    depth, mask, centre = render_disk(model.params, z0_m, tilt_rad, azimuth_rad)
    disparity = model.apply(depth)
    cx, cy = WIDTH / 2.0, HEIGHT / 2.0
    points = points_from_disparity(disparity, mask, model.f_px, model.baseline_m, cx, cy,
                                   model.min_disparity, model.max_disparity)
    rays = mask_rays(mask, model.f_px, model.f_px, cx, cy)
    out = [points.mean(axis=0) - centre if points.shape[0] else np.full(3, np.nan)]
    for plane in (fit_plane(points, MIN_POINTS), boundary_plane(boundary_points(disparity, mask, model), points)):
        found = None if plane is None else planar_centre(plane, rays)
        out.append(np.full(3, np.nan) if found is None else found - centre)
    return out


BALL_RADIUS_M = 0.04
BALL_DEPTHS_M = (0.26, 0.36)


def ball_errors(model: StereoDisparityModel, z0_m: float, x_m: float) -> tuple[float, float]:
    """(the cap's centroid moved 2r/3 along its ray, the sphere model's centre) minus the truth,
    as distances (m), for a ball of :data:`BALL_RADIUS_M` centred at (x_m, 0, z0_m)."""
    f, cx, cy = model.f_px, WIDTH / 2.0, HEIGHT / 2.0
    centre = np.array([x_m, 0.0, z0_m])
    rays = pixel_rays(f)
    a = (rays * rays).sum(axis=-1)
    b = rays @ centre
    disc = b * b - a * (centre @ centre - BALL_RADIUS_M ** 2)
    hit = disc > 0.0
    t = np.where(hit, (b - np.sqrt(np.where(hit, disc, 0.0))) / a, np.inf)
    disparity = model.apply(np.where(hit, t, np.inf).astype(np.float32))
    points = points_from_disparity(disparity, hit, model.f_px, model.baseline_m, cx, cy,
                                   model.min_disparity, model.max_disparity)
    if points.shape[0] == 0:
        return math.nan, math.nan
    mean = points.mean(axis=0)
    cap = mean + (2.0 * BALL_RADIUS_M / 3.0) * mean / np.linalg.norm(mean)
    fit = sphere_centre(points, contour_rays(hit, f, f, cx, cy), BALL_RADIUS_M)
    return float(np.linalg.norm(cap - centre)), math.nan if fit is None else float(np.linalg.norm(fit[0] - centre))


def run(trials: int, seed: int) -> dict:
    results = {}
    for name, (params, errors) in noise_models().items():
        rng = np.random.default_rng(seed)
        model = StereoDisparityModel(params, np.random.default_rng(seed + 100), errors)
        for tilt in TILTS_RAD:
            one: dict[str, list[float]] = {m: [] for m in METHODS}
            fused: dict[str, list[float]] = {m: [] for m in METHODS}
            for _ in range(trials):
                z0, azimuth = rng.uniform(*DEPTHS_M), rng.uniform(0.0, 2.0 * math.pi)
                frames = [errors_of_frame(model, z0 + (0.0 if k == 0 else rng.uniform(-MOTION_M, MOTION_M)),
                                          tilt, azimuth) for k in range(FRAMES)]
                for i, method in enumerate(METHODS):
                    one[method].append(float(np.linalg.norm(frames[0][i])))
                    fused[method].append(float(np.linalg.norm(np.mean([f[i] for f in frames], axis=0))))
            row = {}
            for method in METHODS:
                row[f"{method}_1frame_median_mm"] = round(1e3 * float(np.nanmedian(one[method])), 3)
                row[f"{method}_1frame_p90_mm"] = round(1e3 * float(np.nanpercentile(one[method], 90)), 3)
                row[f"{method}_{FRAMES}frames_median_mm"] = round(1e3 * float(np.nanmedian(fused[method])), 3)
            results[f"{name}, tilt {tilt} rad"] = row
            print(f"{name}, tilt {tilt} rad: {json.dumps(row)}", file=sys.stderr, flush=True)
        rng = np.random.default_rng(seed)
        errors_mm = np.array([ball_errors(model, rng.uniform(*BALL_DEPTHS_M), rng.uniform(-0.05, 0.05))
                              for _ in range(trials)]) * 1e3
        row = {f"{method}_1frame_median_mm": round(float(np.nanmedian(errors_mm[:, i])), 3)
               for i, method in enumerate(("cap", "sphere"))}
        row.update({f"{method}_1frame_p90_mm": round(float(np.nanpercentile(errors_mm[:, i], 90)), 3)
                    for i, method in enumerate(("cap", "sphere"))})
        results[f"{name}, ball"] = row
        print(f"{name}, ball: {json.dumps(row)}", file=sys.stderr, flush=True)
    return {"trials": trials, "seed": seed, "disk_radius_m": DISK_RADIUS_M, "depths_m": list(DEPTHS_M),
            "frames_fused": FRAMES, "motion_m": MOTION_M, "ball_radius_m": BALL_RADIUS_M,
            "ball_depths_m": list(BALL_DEPTHS_M), "results": results}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=40, help="disks per noise model and tilt")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--json", default=None, help="write the figures here as well")
    args = parser.parse_args()
    if args.trials < 1:
        parser.error("--trials: at least 1")
    out = run(args.trials, args.seed)
    text = json.dumps(out, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
