"""The Kinects' poses and depth corrections in one fit over every marker sighting.

A rigid registration onto the reference Kinect's marker centres (``procedure.solve_kinects``)
keeps every Kinect's depth bias: the reference's scale error moves the whole cell along its
rays, and each camera's radial error bends its view. Here each Kinect i gets a pose
``world_T_i`` and a :class:`~hybrid_vs.perception.depth_correction.DepthCorrection`, and every
marker location k a position ``P_k`` (world), fitted together so that every corrected sighting
lands on its location:

    world_T_i * correct_i(c_ik) = P_k        (sigma_marker_m)

Cameras seen from different sides of the cell disagree where their depth bias differs, which
fixes each camera's radial term and its scale relative to the others. A common scale of every
camera (the cell seen larger by all) is left: the AprilGrid, measured in each Kinect's colour
image, fixes it, with the board's pose in each camera as a prior:

    inv(world_T_i) * world_T_board = camera_T_board_i     (sigma_board_m, sigma_board_rad)

Units: m, rad; poses 4x4.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hybrid_vs.perception.depth_correction import DepthCorrection, corrected_centres
from hybrid_vs.transforms import invert

__all__ = ["BundleParams", "BundleFit", "fit_kinects"]

# a fitted scale or radial term beyond this (10 % of depth) is a failed fit, not a sensor's bias
MAX_CORRECTION = 0.1


@dataclass(frozen=True)
class BundleParams:
    """sigma_marker_m: a marker centre's error in one sighting (m); sigma_board_m,
    sigma_board_rad: the board pose's error in one Kinect's colour image (m, rad); min_sightings:
    locations seen by fewer Kinects are left out; outlier_m: after a first fit, sightings
    farther than this from their location (m) are dropped, worst first."""

    sigma_marker_m: float = 0.003
    sigma_board_m: float = 0.005
    sigma_board_rad: float = 0.005
    min_sightings: int = 2
    outlier_m: float = 0.04

    def __post_init__(self) -> None:
        for name in ("sigma_marker_m", "sigma_board_m", "sigma_board_rad", "outlier_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"BundleParams.{name}: must be > 0, got {getattr(self, name)}")
        if self.min_sightings < 2:
            raise ValueError(f"BundleParams.min_sightings: must be >= 2, got {self.min_sightings}")


@dataclass
class BundleFit:
    """The fit: each Kinect's ``world_T_optical`` and depth correction, each location's
    position (world, m; NaN where left out), each sighting's residual (m; NaN where not used),
    each board prior's residual (m, rad) and the solver's cost."""

    world_T_optical: dict[str, np.ndarray]
    corrections: dict[str, DepthCorrection]
    locations_world: np.ndarray
    residuals_m: dict[str, np.ndarray]
    board_residuals: dict[str, tuple[float, float]]
    cost: float

    def rms_m(self, name: str) -> float:
        r = self.residuals_m[name]
        r = r[np.isfinite(r)]
        return float(np.sqrt(np.mean(r * r))) if r.size else float("nan")


def _pose(world_T0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """world_T0 moved by x = (rotation vector, translation) in its own frame."""
    delta = np.eye(4)
    delta[:3, :3] = Rotation.from_rotvec(x[:3]).as_matrix()
    delta[:3, 3] = x[3:6]
    return world_T0 @ delta


@dataclass
class _Problem:
    """One pass's sightings: camera index, location index (among the pass's) and centre as read."""

    names: list[str]
    initial: Mapping[str, np.ndarray]
    board_T_cam: dict[str, np.ndarray]
    board_T_world: np.ndarray
    cam: np.ndarray
    loc: np.ndarray
    centres: np.ndarray
    radius_m: float
    params: BundleParams

    def poses(self, x: np.ndarray) -> list[np.ndarray]:
        return [_pose(self.initial[n], x[8 * i:8 * i + 6]) for i, n in enumerate(self.names)]

    def world_points(self, x: np.ndarray) -> np.ndarray:
        """Every sighting, corrected and in world (m)."""
        out = np.empty_like(self.centres)
        for i, pose in enumerate(self.poses(x)):
            sel = self.cam == i
            if sel.any():
                corr = corrected_centres(self.centres[sel], x[8 * i + 6], x[8 * i + 7], self.radius_m)
                out[sel] = corr @ pose[:3, :3].T + pose[:3, 3]
        return out

    def board_errors(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """Per Kinect that saw it, measured inv(camera_T_board) times the predicted one."""
        return {n: self.board_T_cam[n] @ invert(pose) @ invert(self.board_T_world)
                for n, pose in zip(self.names, self.poses(x)) if n in self.board_T_cam}

    def residuals(self, x: np.ndarray) -> np.ndarray:
        p = self.params
        out = [np.concatenate([err[:3, 3] / p.sigma_board_m,
                               Rotation.from_matrix(err[:3, :3]).as_rotvec() / p.sigma_board_rad])
               for err in self.board_errors(x).values()]
        locations = x[8 * len(self.names):].reshape(-1, 3)
        out.append(((self.world_points(x) - locations[self.loc]) / p.sigma_marker_m).ravel())
        return np.concatenate(out)


def fit_kinects(centres: Mapping[str, np.ndarray], initial_world_T: Mapping[str, np.ndarray],
                board_T: Mapping[str, Optional[np.ndarray]], world_T_board: np.ndarray, radius_m: float,
                params: BundleParams = BundleParams()) -> BundleFit:
    """Fit every Kinect's pose and depth correction and every location's position.

    Args:
        centres: per Kinect, (K, 3) the marker's centre at each location in its optical frame
            (m; NaN rows where it was not measured), as read (uncorrected).
        initial_world_T: per Kinect, a first world_T_optical (the rigid registration's).
        board_T: per Kinect, camera_T_board from its colour image, or None where unseen.
        world_T_board: the board's pose on the table (world).
        radius_m: the marker's radius (m).

    Raises:
        ValueError: no Kinect sees the board, fewer than 3 locations are seen by min_sightings
            Kinects, or the fit diverges.
    """
    names = list(centres)
    if not any(board_T.get(n) is not None for n in names):
        raise ValueError("fit_kinects: no Kinect sees the AprilGrid: nothing fixes the cell's scale")
    read = {n: np.asarray(centres[n], dtype=np.float64) for n in names}
    k_count = len(read[names[0]])
    use = {n: np.all(np.isfinite(read[n]), axis=1) for n in names}
    board_T_cam = {n: invert(T) for n in names if (T := board_T.get(n)) is not None}
    x_cam = np.zeros(8 * len(names))
    while True:   # one sighting dropped per pass, the worst, while it is beyond outlier_m
        locs = np.flatnonzero(np.sum([use[n] for n in names], axis=0) >= params.min_sightings)
        if locs.size < 3:
            raise ValueError(f"fit_kinects: {locs.size} locations seen by {params.min_sightings} Kinects or more "
                             f"(need 3)")
        sightings = [(i, j, n, int(k)) for i, n in enumerate(names) for j, k in enumerate(locs) if use[n][k]]
        problem = _Problem(names, initial_world_T, board_T_cam, invert(world_T_board),
                           np.array([s[0] for s in sightings]), np.array([s[1] for s in sightings]),
                           np.array([read[s[2]][s[3]] for s in sightings]), radius_m, params)
        # each location starts at the mean of its sightings through the current poses
        first = problem.world_points(np.concatenate([x_cam, np.zeros(3 * locs.size)]))
        counts = np.bincount(problem.loc, minlength=locs.size)
        p0 = np.stack([np.bincount(problem.loc, first[:, a], locs.size) for a in range(3)], axis=1) / counts[:, None]
        result = least_squares(problem.residuals, np.concatenate([x_cam, p0.ravel()]), method="lm", x_scale="jac")
        x_cam = result.x[:8 * len(names)].copy()
        located = result.x[8 * len(names):].reshape(-1, 3)
        dist = np.linalg.norm(problem.world_points(result.x) - located[problem.loc], axis=1)
        worst = int(np.argmax(dist))
        if dist[worst] <= params.outlier_m:
            break
        _i, _j, name, k = sightings[worst]
        use[name] = use[name].copy()
        use[name][k] = False
    terms = x_cam.reshape(len(names), 8)[:, 6:]
    if not np.all(np.isfinite(terms)) or np.max(np.abs(terms)) > MAX_CORRECTION:
        raise ValueError(f"fit_kinects: the depth corrections diverged ({terms.round(4).tolist()}, beyond "
                         f"+/-{MAX_CORRECTION}): too few locations seen from more than one side")
    locations = np.full((k_count, 3), np.nan)
    locations[locs] = located
    residual = {n: np.full(k_count, np.nan) for n in names}
    for (_i, _j, name, k), d in zip(sightings, dist):
        residual[name][k] = d
    board_res = {n: (float(np.linalg.norm(err[:3, 3])),
                     float(np.linalg.norm(Rotation.from_matrix(err[:3, :3]).as_rotvec())))
                 for n, err in problem.board_errors(result.x).items()}
    corrections = {n: DepthCorrection(float(terms[i, 0]), float(terms[i, 1])) for i, n in enumerate(names)}
    return BundleFit(dict(zip(names, problem.poses(result.x))), corrections, locations, residual, board_res,
                     float(result.cost))
