"""Dev builds only: the Kinects' rigid registration against the bundle fit, scored on the truth.

For each build, measures the marker at the calibration's locations (the procedure's own
measure_kinects, the arm stowed), solves both ways, and prints per Kinect the drawn depth scale
and radial terms beside the fitted correction, and the world error of a grid of workspace points
read with the drawn terms (the other error sources left out), median and max (mm). Reads the
simulator's truth: a development check, never run on a reported build.

    python bench/kinect_fit_dev.py --builds 1 2 3 4 5 6 8 9 10 11
"""
from __future__ import annotations

import argparse
import json

import numpy as np

from hybrid_vs.arm.trajectory import default_tcp_speed_limit
from hybrid_vs.calibration.bundle import fit_kinects
from hybrid_vs.calibration.procedure import board_pose, calibration_params, measure_kinects, move_arm, solve_kinects
from hybrid_vs.experiments.builds import build_sim_config
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.sim.calibration_cell import SimCell, prepare_cell
from hybrid_vs.sim.simulation import Simulation
from hybrid_vs.transforms import invert

GRID = np.stack(np.meshgrid(np.linspace(-0.6, 0.6, 5), np.linspace(-0.6, 0.6, 5), np.linspace(0.25, 0.95, 3)),
                -1).reshape(-1, 3)


def grid_error_mm(world_T_est, world_T_true, intr, scale, radial, correction=None):
    """(median, max) world error (mm) of the grid points the camera sees, read with the drawn
    terms (the simulator's rho: 1 at the image corner farthest from the principal point)."""
    pc = (invert(world_T_true) @ np.c_[GRID, np.ones(len(GRID))].T).T[:, :3]
    u = intr.fx * pc[:, 0] / pc[:, 2] + intr.cx
    v = intr.fy * pc[:, 1] / pc[:, 2] + intr.cy
    seen = (pc[:, 2] > 0) & (u > 0) & (u < intr.width) & (v > 0) & (v < intr.height)
    corners = [(0.0, 0.0), (intr.width, 0.0), (0.0, intr.height), (intr.width, intr.height)]
    rho2 = ((u - intr.cx) ** 2 + (v - intr.cy) ** 2) / max((a - intr.cx) ** 2 + (b - intr.cy) ** 2
                                                           for a, b in corners)
    read = pc * (1.0 + scale + radial * rho2)[:, None]
    if correction is not None:
        read = correction.apply(read)
    world = (world_T_est @ np.c_[read, np.ones(len(read))].T).T[:, :3]
    err = 1000.0 * np.linalg.norm(world - GRID, axis=1)[seen]
    return float(np.median(err)), float(np.max(err))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--builds", type=int, nargs="+", default=[3, 5])
    args = parser.parse_args()
    rows = []
    for build in args.builds:
        if build > 20:
            parser.error(f"build {build} is not a dev build (1-20): this check reads the truth")
        sim = Simulation("idle", tcp_speed_limit=default_tcp_speed_limit(), sim_cfg=build_sim_config(build),
                         render_workers=0)
        try:
            params = calibration_params(registration="rigid")
            prepare_cell(sim, params)
            cell = SimCell(sim)
            move_arm(cell, params.kinect.stow_q, params)
            obs = measure_kinects(cell, params, load_profiles()[params.profile])
            rigid, _, _ = solve_kinects(obs, params)
            fit = fit_kinects(obs.centres, {n: r.world_T_optical for n, r in rigid.items()},
                              {n: None if d is None else d.camera_T_board for n, d in obs.boards.items()},
                              board_pose(params), params.marker_radius_m)
            for name in rigid:
                model = sim.pool._inline.models[name]
                true_T = sim.world.kinect_pose(name)
                intr = cell.intrinsics[name]
                r = grid_error_mm(rigid[name].world_T_optical, true_T, intr, model.depth_scale_error,
                                  model.radial_error)
                b = grid_error_mm(fit.world_T_optical[name], true_T, intr, model.depth_scale_error,
                                  model.radial_error, fit.corrections[name])
                rows.append({"build": build, "kinect": name, "true_scale": model.depth_scale_error,
                             "fit": fit.corrections[name].to_dict(), "rigid_mm": r, "bundle_mm": b})
                print(json.dumps(rows[-1]), flush=True)
        finally:
            sim.close()
    print(json.dumps({"builds": args.builds,
                      "rigid_median_mm": float(np.median([r["rigid_mm"][0] for r in rows])),
                      "bundle_median_mm": float(np.median([r["bundle_mm"][0] for r in rows]))}))


if __name__ == "__main__":
    main()
