"""The math of the sensors' extrinsic calibration (the paper's "Proposed Approach"), ROS-free.

* :func:`fit_sphere`: the centre of the spherical marker from the points of its surface that one
  camera sees (a one-sided cap), optionally with its known radius;
  :func:`fit_sphere_on_ray`: the same with the centre on a known ray (its direction from the
  colour image) and the known radius, only the range fitted.
* :func:`procrustes`: the rigid transform between corresponding marker centres seen by two
  cameras (Kabsch / SVD, no scale).
* :class:`AprilGrid`: the board of AprilTags (36h11) on the table top that gives the reference
  Kinect's pose in ``world``.
* :func:`hand_eye`: the wrist stereo sensor's pose in ``tool0`` from a still marker seen from
  several arm poses.

Conventions: ``a_T_b`` (4x4) maps points in frame b into frame a (hybrid_vs.transforms); lengths
in m, angles in rad, pixels (u, v) = (column, row) with centres at integer coordinates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Sequence

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from hybrid_vs.transforms import make_transform
from hybrid_vs.types import Rows, Vector

__all__ = [
    "SphereFit",
    "fit_sphere",
    "fit_sphere_on_ray",
    "RigidFit",
    "procrustes",
    "similarity_scale",
    "AprilGrid",
    "AprilGridDetection",
    "HandEyeFit",
    "hand_eye",
    "skew",
]

# Relative singular value below which a linear system counts as rank deficient.
_RANK_TOLERANCE = 1e-10
# Solver tolerances: the fits are small, so iterate to machine precision.
_LSQ_TOLERANCE = 1e-15
_LSQ_MAX_EVALUATIONS = 200
_GN_MAX_ITERATIONS = 100
_GN_STEP_TOLERANCE = 1e-14


# ----------------------------------------------------------------------------------------------
# Sphere fit
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SphereFit:
    """A fitted sphere: ``centre`` (3,) and ``radius_m`` (m, the given one when it was known),
    ``rms_m`` the rms distance of the points from the surface (m), ``n`` the number of points."""

    centre: np.ndarray
    radius_m: float
    rms_m: float
    n: int


def _as_points(points: np.ndarray, name: str) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name}: expected (N, 3) points, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError(f"{name}: points must be finite")
    return pts


def _sphere_residuals(params: np.ndarray, q: np.ndarray, radius: Optional[float]) -> np.ndarray:
    r = params[3] if radius is None else radius
    return np.linalg.norm(q - params[:3], axis=1) - r


def _sphere_jacobian(params: np.ndarray, q: np.ndarray, radius: Optional[float]) -> np.ndarray:
    diff = q - params[:3]
    dist = np.maximum(np.linalg.norm(diff, axis=1), np.finfo(float).tiny)
    jac_c = -diff / dist[:, None]
    if radius is not None:
        return jac_c
    return np.hstack([jac_c, -np.ones((len(q), 1))])


def _refine_sphere(q: np.ndarray, seed: np.ndarray, radius: Optional[float]) -> np.ndarray:
    """Geometric least squares (Levenberg-Marquardt) on normalised points from ``seed``
    ((4,) centre and radius, or (3,) centre when ``radius`` is known)."""
    result = least_squares(_sphere_residuals, seed, jac=_sphere_jacobian, args=(q, radius), method="lm",
                           ftol=_LSQ_TOLERANCE, xtol=_LSQ_TOLERANCE, gtol=_LSQ_TOLERANCE,
                           max_nfev=_LSQ_MAX_EVALUATIONS * (len(seed) + 1))
    return result.x


def fit_sphere(points: np.ndarray, radius_m: Optional[float] = None,
               viewpoint: Optional[Vector] = None) -> SphereFit:
    """Fit a sphere to surface points (N, 3) (m): algebraic least squares (|p|^2 = 2 c.p + d,
    linear in c and d), then geometric refinement of sum (|p_i - c| - r)^2.

    With ``radius_m`` known only the centre is fitted; the seeds are the algebraic centre (when
    the points determine it) and the points' centroid moved one radius along either normal of
    their best plane, and the refined candidate with the smallest cost wins. ``viewpoint`` (e.g.
    (0, 0, 0) for points in a camera's optical frame) rejects candidates that lie nearer to it
    than the points' centroid: a camera sees the near side of the sphere. It is exact on a
    one-sided cap (no centroid bias).

    Raises ValueError for fewer than 4 points (3 with a known radius), non-finite input, a
    non-positive radius, or degenerate points (coincident or collinear; coplanar without a
    known radius).
    """
    pts = _as_points(points, "fit_sphere")
    n = len(pts)
    if radius_m is not None and not (math.isfinite(radius_m) and radius_m > 0.0):
        raise ValueError(f"fit_sphere: radius_m must be finite and > 0, got {radius_m}")
    need = 4 if radius_m is None else 3
    if n < need:
        raise ValueError(f"fit_sphere: need at least {need} points, got {n}")
    # Normalise: centred, unit rms spread (conditioning of the algebraic system).
    mean = pts.mean(axis=0)
    centred = pts - mean
    scale = float(np.sqrt(np.mean(np.sum(centred * centred, axis=1))))
    if not scale > 0.0:
        raise ValueError("fit_sphere: the points coincide")
    q = centred / scale
    spread = np.linalg.svd(q, compute_uv=False)
    if spread[1] < _RANK_TOLERANCE * spread[0]:
        raise ValueError("fit_sphere: the points are collinear")
    coplanar = spread[2] < _RANK_TOLERANCE * spread[0]

    algebraic: Optional[np.ndarray] = None
    if not coplanar and n >= 4:
        a = np.hstack([2.0 * q, np.ones((n, 1))])
        b = np.sum(q * q, axis=1)
        sol, _, rank, sv = np.linalg.lstsq(a, b, rcond=None)
        if rank == 4 and sv[-1] >= _RANK_TOLERANCE * sv[0]:
            r2 = sol[3] + float(sol[:3] @ sol[:3])
            if r2 > 0.0:
                algebraic = np.append(sol[:3], math.sqrt(r2))
    if radius_m is None:
        if algebraic is None:
            raise ValueError("fit_sphere: the points are coplanar (or otherwise do not determine a sphere)")
        params = _refine_sphere(q, algebraic, None)
        centre_n, radius_n = params[:3], abs(float(params[3]))
    else:
        radius_n = radius_m / scale
        _, _, vt = np.linalg.svd(q, full_matrices=False)
        normal = vt[2]
        seeds = [normal * radius_n, -normal * radius_n]
        if algebraic is not None:
            seeds.insert(0, algebraic[:3])
        view_n = None if viewpoint is None else (np.asarray(viewpoint, dtype=float) - mean) / scale
        best, best_cost = None, math.inf
        for seed in seeds:
            cand = _refine_sphere(q, seed, radius_n)
            if view_n is not None and np.linalg.norm(cand - view_n) < np.linalg.norm(view_n):
                continue  # nearer the viewpoint than the points' centroid: the wrong side
            cost = float(np.sum(_sphere_residuals(cand, q, radius_n) ** 2))
            if cost < best_cost:
                best, best_cost = cand, cost
        if best is None:
            raise ValueError("fit_sphere: no centre on the far side of the points from the viewpoint")
        centre_n = best
    res = _sphere_residuals(centre_n, q, radius_n) * scale
    return SphereFit(centre=mean + centre_n * scale,
                     radius_m=float(radius_m) if radius_m is not None else radius_n * scale,
                     rms_m=float(np.sqrt(np.mean(res * res))), n=n)


def fit_sphere_on_ray(points: np.ndarray, radius_m: float, direction: Vector,
                      origin: Vector = (0.0, 0.0, 0.0)) -> SphereFit:
    """Fit a sphere of known radius ``radius_m`` (m) whose centre lies on the ray ``origin +
    t direction`` (t > 0; e.g. the camera centre and the ray through the marker's centre in the
    colour image) to surface points (N, 3) (m): only the range t is fitted (least squares on
    |p_i - c| - r). Each point seeds the range at which it lies on the sphere's far side of the
    ray; their median starts the refinement.

    Raises ValueError for no points, non-finite input, a zero direction or a non-positive radius.
    """
    pts = _as_points(points, "fit_sphere_on_ray")
    if len(pts) < 1:
        raise ValueError("fit_sphere_on_ray: need at least 1 point")
    if not (math.isfinite(radius_m) and radius_m > 0.0):
        raise ValueError(f"fit_sphere_on_ray: radius_m must be finite and > 0, got {radius_m}")
    d = np.asarray(direction, dtype=np.float64).reshape(3)
    o = np.asarray(origin, dtype=np.float64).reshape(3)
    norm = float(np.linalg.norm(d))
    if not (math.isfinite(norm) and norm > 0.0) or not np.all(np.isfinite(o)):
        raise ValueError("fit_sphere_on_ray: direction must be finite and non-zero, origin finite")
    d = d / norm
    rel = pts - o
    along = rel @ d
    # |rel - t d| = r  <=>  t = along + sqrt(along^2 - |rel|^2 + r^2) (the centre beyond the point)
    disc = np.maximum(along * along - np.sum(rel * rel, axis=1) + radius_m * radius_m, 0.0)
    t0 = float(np.median(along + np.sqrt(disc)))

    def residuals(t: np.ndarray) -> np.ndarray:
        return np.linalg.norm(rel - t[0] * d, axis=1) - radius_m

    def jacobian(t: np.ndarray) -> np.ndarray:
        diff = rel - t[0] * d
        dist = np.maximum(np.linalg.norm(diff, axis=1), np.finfo(float).tiny)
        return (-(diff @ d) / dist)[:, None]

    result = least_squares(residuals, [t0], jac=jacobian, method="lm", ftol=_LSQ_TOLERANCE,
                           xtol=_LSQ_TOLERANCE, gtol=_LSQ_TOLERANCE, max_nfev=_LSQ_MAX_EVALUATIONS)
    t = float(result.x[0])
    res = residuals(result.x)
    return SphereFit(centre=o + t * d, radius_m=float(radius_m), rms_m=float(np.sqrt(np.mean(res * res))),
                     n=len(pts))


# ----------------------------------------------------------------------------------------------
# Procrustes (Kabsch)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RigidFit:
    """``dst_T_src`` (4x4) with the distances |dst_T_src src_i - dst_i| (N,) (m) and their rms (m)."""

    dst_T_src: np.ndarray
    residuals_m: np.ndarray
    rms_m: float


def procrustes(src: np.ndarray, dst: np.ndarray) -> RigidFit:
    """The rigid transform (rotation and translation, no scale) that best maps points ``src``
    (N, 3) onto ``dst`` (N, 3) in least squares (Kabsch: SVD of the cross-covariance, with the
    determinant correction so that the result is a rotation, never a reflection).

    Raises ValueError for different shapes, fewer than 3 points or collinear points.
    """
    a = _as_points(src, "procrustes src")
    b = _as_points(dst, "procrustes dst")
    if a.shape != b.shape:
        raise ValueError(f"procrustes: src {a.shape} and dst {b.shape} differ")
    if len(a) < 3:
        raise ValueError(f"procrustes: need at least 3 point pairs, got {len(a)}")
    mu_a, mu_b = a.mean(axis=0), b.mean(axis=0)
    ac, bc = a - mu_a, b - mu_b
    for name, c in (("src", ac), ("dst", bc)):
        sv = np.linalg.svd(c, compute_uv=False)
        if not sv[0] > 0.0 or sv[1] < _RANK_TOLERANCE * sv[0]:
            raise ValueError(f"procrustes: the {name} points are collinear or coincide")
    u, _, vt = np.linalg.svd(ac.T @ bc)
    d = 1.0 if np.linalg.det(vt.T @ u.T) >= 0.0 else -1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    trans = mu_b - rot @ mu_a
    res = np.linalg.norm(a @ rot.T + trans - b, axis=1)
    return RigidFit(make_transform(rot, trans), res, float(np.sqrt(np.mean(res * res))))


def similarity_scale(src: np.ndarray, dst: np.ndarray) -> float:
    """The scale of the best similarity transform from ``src`` (N, 3) onto ``dst`` (N, 3)
    (Umeyama 1991), a diagnostic beside :func:`procrustes`: for marker centres of two depth
    cameras it is the ratio of their depth scales (1 when they agree). ValueError as procrustes."""
    fit = procrustes(src, dst)
    a = _as_points(src, "similarity_scale src")
    b = _as_points(dst, "similarity_scale dst")
    ac, bc = a - a.mean(axis=0), b - b.mean(axis=0)
    rotated = ac @ fit.dst_T_src[:3, :3].T
    return float(np.sum(rotated * bc) / np.sum(ac * ac))


# ----------------------------------------------------------------------------------------------
# AprilGrid
# ----------------------------------------------------------------------------------------------

_CORNER_REFINEMENT = {"apriltag": cv2.aruco.CORNER_REFINE_APRILTAG, "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
                      "none": cv2.aruco.CORNER_REFINE_NONE}
APRILTAG_PIXEL_OFFSET_PX = 0.5  # AprilTag corners: pixel centres at (0.5, 0.5); CameraInfo: at (0, 0)


@dataclass(frozen=True)
class AprilGridDetection:
    """A board pose: ``camera_T_board`` (4x4, board frame in the camera's optical frame), the
    number of tags and corners used and the rms reprojection error (px)."""

    camera_T_board: np.ndarray
    n_tags: int
    n_corners: int
    reprojection_rms_px: float


@dataclass(frozen=True)
class AprilGrid:
    """A planar grid of AprilTags (Kalibr's "april-grid"), ``rows`` x ``cols`` tags of
    ``tag_size_m`` (outer edge of the black border, m) with ``spacing_m`` of white between
    neighbouring tags and ``margin_m`` of white around the grid; ids ``first_id`` onward, row by
    row from the top row, left to right; dictionary ``cv2.aruco.DICT_APRILTAG_36h11``.

    The board frame: origin at the centre of the grid on the printed face, x to the right of the
    printed image (along the columns), y up the image (from the bottom row to the top row), z
    out of the face. Lying face up on the table, centred and with its image's right-hand edge
    toward +x, the board frame is ``world`` (table centre on the table top, z up) raised by the
    board's ``thickness_m``.

    Defaults: 3 x 3 tags of 0.20 m, 0.05 m apart (a 0.8 m square board, lengths whole multiples
    of a tag cell): at the reference Kinect's ~2 m (f = 365 px, 40 deg elevation) a tag cell is
    ~4.5 x 3 px and all 9 tags are read, reprojection rms ~0.1 px, pose within ~1 mm / 1 mrad.
    """

    rows: int = 3
    cols: int = 3
    tag_size_m: float = 0.20
    spacing_m: float = 0.05
    margin_m: float = 0.05
    first_id: int = 0
    dictionary: int = cv2.aruco.DICT_APRILTAG_36h11
    thickness_m: float = 0.002

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"AprilGrid: rows and cols must be >= 1, got {self.rows} x {self.cols}")
        if not (self.tag_size_m > 0.0 and self.spacing_m >= 0.0 and self.margin_m >= 0.0 and self.thickness_m >= 0.0):
            raise ValueError("AprilGrid: tag_size_m must be > 0; spacing_m, margin_m, thickness_m >= 0")
        n_dict = len(self._dict().bytesList)
        if self.first_id < 0 or self.first_id + self.rows * self.cols > n_dict:
            raise ValueError(f"AprilGrid: ids {self.first_id}..{self.first_id + self.rows * self.cols - 1} "
                             f"are not all in the dictionary ({n_dict} tags)")

    def _dict(self) -> cv2.aruco.Dictionary:
        return cv2.aruco.getPredefinedDictionary(self.dictionary)

    @property
    def ids(self) -> np.ndarray:
        """Tag ids (rows * cols,), in the order of :attr:`object_points`."""
        return self.first_id + np.arange(self.rows * self.cols)

    @property
    def size_m(self) -> tuple[float, float]:
        """(width along board x, height along board y) of the whole board, margins included (m)."""
        return (self.cols * self.tag_size_m + (self.cols - 1) * self.spacing_m + 2.0 * self.margin_m,
                self.rows * self.tag_size_m + (self.rows - 1) * self.spacing_m + 2.0 * self.margin_m)

    @property
    def object_points(self) -> np.ndarray:
        """(rows * cols, 4, 3) corners of every tag in the board frame (m), in the order the
        detector reports them: top-left, top-right, bottom-right, bottom-left of the tag image."""
        pitch = self.tag_size_m + self.spacing_m
        grid_w = self.cols * self.tag_size_m + (self.cols - 1) * self.spacing_m
        grid_h = self.rows * self.tag_size_m + (self.rows - 1) * self.spacing_m
        out = np.zeros((self.rows * self.cols, 4, 3))
        for r in range(self.rows):
            for c in range(self.cols):
                x0 = -grid_w / 2.0 + c * pitch
                y1 = grid_h / 2.0 - r * pitch
                x1, y0 = x0 + self.tag_size_m, y1 - self.tag_size_m
                out[r * self.cols + c] = [[x0, y1, 0.0], [x1, y1, 0.0], [x1, y0, 0.0], [x0, y0, 0.0]]
        return out

    def default_px_per_m(self, px_per_cell: int = 8) -> float:
        """Image resolution (px/m) that draws each tag cell (1/8 of a 36h11 tag) with ``px_per_cell`` px."""
        return px_per_cell * (self._dict().markerSize + 2) / self.tag_size_m

    def image(self, px_per_m: Optional[float] = None) -> np.ndarray:
        """The printed board (uint8 grey, white background), ``px_per_m`` px per m (default:
        :meth:`default_px_per_m`); row 0 is the top (+y) edge, column 0 the left (-x) edge.
        Tag edges are rounded to whole pixels (exact when the lengths are whole pixels)."""
        ppm = self.default_px_per_m() if px_per_m is None else float(px_per_m)
        width_m, height_m = self.size_m
        w, h = int(round(width_m * ppm)), int(round(height_m * ppm))
        img = np.full((h, w), 255, dtype=np.uint8)
        dictionary = self._dict()
        for tag_id, corners in zip(self.ids, self.object_points):
            u0 = int(round((corners[0, 0] + width_m / 2.0) * ppm))
            u1 = int(round((corners[1, 0] + width_m / 2.0) * ppm))
            v0 = int(round((height_m / 2.0 - corners[0, 1]) * ppm))
            side = u1 - u0
            if side < dictionary.markerSize + 2:
                raise ValueError(f"AprilGrid.image: {px_per_m} px/m draws a tag with only {side} px")
            img[v0:v0 + side, u0:u0 + side] = cv2.aruco.generateImageMarker(dictionary, int(tag_id), side, borderBits=1)
        return img

    def board(self) -> cv2.aruco.Board:
        """The OpenCV board of the tags (object points in the board frame)."""
        return cv2.aruco.Board(list(self.object_points.astype(np.float32)), self._dict(), self.ids.astype(np.int32))

    def detector(self, refinement: str = "apriltag") -> cv2.aruco.ArucoDetector:
        """An ArucoDetector for the grid's dictionary; ``refinement`` of the corners: 'apriltag'
        (the AprilTag library's edge refinement), 'subpix' (cv2.cornerSubPix) or 'none'."""
        if refinement not in _CORNER_REFINEMENT:
            raise ValueError(f"refinement: {refinement!r} is not one of {sorted(_CORNER_REFINEMENT)}")
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = _CORNER_REFINEMENT[refinement]
        return cv2.aruco.ArucoDetector(self._dict(), params)

    def detect_full(self, bgr: np.ndarray, camera_matrix: np.ndarray,
                    dist_coeffs: Optional[np.ndarray] = None, min_tags: int = 2,
                    refinement: str = "apriltag") -> Optional[AprilGridDetection]:
        """Detect the grid's tags in a bgr8 (or grey) image and solve the board's pose
        (cv2.solvePnP IPPE, refined by Levenberg-Marquardt) with the 3x3 ``camera_matrix`` (px)
        and distortion (default none). None when fewer than ``min_tags`` of its tags are seen.

        'apriltag' corners come in the AprilTag library's pixel convention (pixel centres at
        +0.5, AprilRobotics/apriltag#121) and are shifted by -0.5 px into the CameraInfo one. On
        the simulator's renders (tags of ~8 px cells at 2 m) they were unbiased to 0.1 px with
        0.07 px spread, against 0.3-0.45 px for 'subpix', whose bias gave 4-8 mm pose errors."""
        grey = bgr if bgr.ndim == 2 else cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
        corners, ids, _ = self.detector(refinement).detectMarkers(grey)
        if ids is None:
            return None
        ids = ids.reshape(-1)
        ours = np.isin(ids, self.ids)
        n_tags = int(np.count_nonzero(ours))
        if n_tags < max(1, min_tags):
            return None
        offset = APRILTAG_PIXEL_OFFSET_PX if refinement == "apriltag" else 0.0
        corners = [np.asarray(c, dtype=np.float32) - np.float32(offset) for c, keep in zip(corners, ours) if keep]
        obj, img = self.board().matchImagePoints(corners, ids[ours].reshape(-1, 1))
        obj = obj.reshape(-1, 3).astype(np.float64)
        img = img.reshape(-1, 2).astype(np.float64)
        k = np.asarray(camera_matrix, dtype=np.float64)
        dist = np.zeros(5) if dist_coeffs is None else np.asarray(dist_coeffs, dtype=np.float64)
        ok, rvec, tvec = cv2.solvePnP(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            return None
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec, tvec)
        proj, _ = cv2.projectPoints(obj, rvec, tvec, k, dist)
        err = proj.reshape(-1, 2) - img
        rms = float(np.sqrt(np.mean(np.sum(err * err, axis=1))))
        return AprilGridDetection(make_transform(cv2.Rodrigues(rvec)[0], tvec.reshape(3)), n_tags, len(obj), rms)



# ----------------------------------------------------------------------------------------------
# Hand-eye (marker fixed in the world, sensor on the arm)
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class HandEyeFit:
    """``tool0_T_optical`` (4x4) and the marker's world position ``marker_world`` (3,) (m); the
    distances |world_T_tool0_i tool0_T_optical (scale p_i) - X| (N,) (m) and their rms (m);
    ``covariance`` (9, 9), or (10, 10) with the scale, of [rotation perturbation (rad, applied on
    the left of tool0_R_optical), translation (m), X (m), scale] scaled by the residual
    variance; ``condition`` of the Jacobian; ``scale`` the sensor's depth scale factor (1.0
    unless estimated)."""

    tool0_T_optical: np.ndarray
    marker_world: np.ndarray
    residuals_m: np.ndarray
    rms_m: float
    covariance: np.ndarray
    condition: float
    scale: float = 1.0


def skew(v: Vector) -> np.ndarray:
    """3x3 cross-product matrix [v]x (skew(v) @ w = v x w)."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _hand_eye_system(world_T_tool0: np.ndarray, p: np.ndarray, rot: np.ndarray, trans: np.ndarray,
                     x: np.ndarray, scale: Optional[float]) -> tuple[np.ndarray, np.ndarray]:
    """Stacked residuals (3N,) and Jacobian (3N, 9 or 10) w.r.t. [dw, dt, dX(, ds)]
    (rot <- Exp(dw) rot; the scale column only when ``scale`` is estimated)."""
    n = len(p)
    rp = p @ rot.T                                          # R p_i
    srp = rp if scale is None else scale * rp
    a = world_T_tool0[:, :3, :3]
    res = np.einsum("nij,nj->ni", a, srp + trans) + world_T_tool0[:, :3, 3] - x
    jac = np.zeros((n, 3, 9 if scale is None else 10))
    for i in range(n):
        jac[i, :, 0:3] = -a[i] @ skew(srp[i])
        jac[i, :, 3:6] = a[i]
        jac[i, :, 6:9] = -np.eye(3)
        if scale is not None:
            jac[i, :, 9] = a[i] @ rp[i]
    return res.reshape(-1), jac.reshape(3 * n, jac.shape[2])


def hand_eye(world_T_tool0_list: Sequence[np.ndarray], marker_in_optical_list: Rows,
             initial_tool0_T_optical: np.ndarray, initial_marker_world: Optional[Vector] = None,
             max_condition: float = 1e8, estimate_scale: bool = False) -> HandEyeFit:
    """Solve ``world_T_tool0_i @ tool0_T_optical @ p_i = X`` for the sensor's mount
    ``tool0_T_optical`` (6 dof) and the still marker's world position X (3) jointly, by
    Gauss-Newton (Levenberg-Marquardt damping) over a rotation perturbation, the translation and
    X, seeded from ``initial_tool0_T_optical`` (the design pose) and X (default: the mean of the
    seed's world points).

    Poses needed: each gives 3 equations for 9 unknowns, so at least 3; with noise use 8 or more.
    Translations of the arm alone leave the mount's translation undetermined (it trades against
    X): the arm's orientations must differ by rotations about at least two non-parallel axes
    (e.g. tilts of 15-30 deg about two axes across the marker). Because the marker's direction in
    the sensor fixes the mount's rotation, the marker must also appear at different places in the
    image (not always on the optical axis), else the roll about that axis is lost. ValueError
    when the poses do not determine the solution (Jacobian condition above ``max_condition``).

    ``estimate_scale`` also fits a depth scale factor s of the sensor (points s p_i: e.g. a
    stereo baseline that is off by 1 - 1/s); it needs the marker's distance to vary across
    the poses. Without it, such an error is absorbed into the mount's translation (by about
    (s - 1) times the mean distance, along the optical axis).
    """
    poses = np.asarray(world_T_tool0_list, dtype=np.float64)
    p = np.asarray(marker_in_optical_list, dtype=np.float64)
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise ValueError(f"hand_eye: expected (N, 4, 4) poses, got shape {poses.shape}")
    if p.shape != (len(poses), 3):
        raise ValueError(f"hand_eye: expected ({len(poses)}, 3) marker points, got shape {p.shape}")
    if len(poses) < (4 if estimate_scale else 3):
        raise ValueError(f"hand_eye: need at least {4 if estimate_scale else 3} poses, got {len(poses)}")
    if not (np.all(np.isfinite(poses)) and np.all(np.isfinite(p))):
        raise ValueError("hand_eye: inputs must be finite")
    init = np.asarray(initial_tool0_T_optical, dtype=np.float64)
    rot, trans = init[:3, :3].copy(), init[:3, 3].copy()
    scale: Optional[float] = 1.0 if estimate_scale else None
    if initial_marker_world is None:
        world_pts = np.einsum("nij,nj->ni", poses[:, :3, :3], p @ rot.T + trans) + poses[:, :3, 3]
        x = world_pts.mean(axis=0)
    else:
        x = np.asarray(initial_marker_world, dtype=np.float64).copy()
    res, jac = _hand_eye_system(poses, p, rot, trans, x, scale)
    cost = float(res @ res)
    damping = 1e-6
    for _ in range(_GN_MAX_ITERATIONS):
        jtj = jac.T @ jac
        grad = jac.T @ res
        step = -np.linalg.solve(jtj + damping * np.diag(np.diag(jtj) + 1e-12), grad)
        rot_new = Rotation.from_rotvec(step[:3]).as_matrix() @ rot
        trans_new, x_new = trans + step[3:6], x + step[6:9]
        scale_new = None if scale is None else scale + float(step[9])
        res_new, jac_new = _hand_eye_system(poses, p, rot_new, trans_new, x_new, scale_new)
        cost_new = float(res_new @ res_new)
        if cost_new <= cost:
            rot, trans, x, res, jac, cost, scale = rot_new, trans_new, x_new, res_new, jac_new, cost_new, scale_new
            damping = max(damping / 10.0, 1e-12)
            if np.linalg.norm(step) < _GN_STEP_TOLERANCE * (1.0 + np.linalg.norm(trans) + np.linalg.norm(x)):
                break
        else:
            damping *= 10.0
            if damping > 1e8:
                break
    # Re-orthonormalise the rotation (accumulated products drift by ~1e-16).
    u, _, vt = np.linalg.svd(rot)
    rot = u @ vt
    sv = np.linalg.svd(jac, compute_uv=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
    if condition > max_condition:
        raise ValueError(f"hand_eye: the poses do not determine the mount (Jacobian condition {condition:.3g}); "
                         "rotate the arm about at least two different axes and move the marker in the image")
    dof = max(1, res.size - jac.shape[1])
    covariance = np.linalg.inv(jac.T @ jac) * (cost / dof)
    per_pose = np.linalg.norm(res.reshape(-1, 3), axis=1)
    return HandEyeFit(make_transform(rot, trans), x, per_pose, float(np.sqrt(np.mean(per_pose ** 2))),
                      covariance, condition, 1.0 if scale is None else float(scale))
