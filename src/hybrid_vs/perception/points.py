"""3D points of a segmented target from a depth or a disparity image, and their centre of mass.

Points are in the camera's optical frame (x right, y down, z forward; m). Pixel (u, v) =
(column, row) with pixel centres at integer coordinates, as in ``sensor_msgs/CameraInfo``.

Only the bounding box of the mask is read, so the cost follows the target's size, not the
image's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from hybrid_vs.perception.camera import PinholeIntrinsics

__all__ = [
    "M_PER_MM",
    "CentroidParams",
    "mask_roi",
    "points_from_depth",
    "points_from_disparity",
    "WINDOW_SUBDIVISIONS",
    "densest_depth_window",
    "centroid",
    "robust_centroid",
    "target_points",
    "target_centroid",
]

M_PER_MM = 1e-3
_EMPTY_POINTS = np.zeros((0, 3), dtype=np.float64)


def _as_mask_u8(mask: np.ndarray, shape: tuple[int, int], who: str) -> np.ndarray:
    """``mask`` (uint8 / bool (H, W), nonzero = inside) as a uint8 array of ``shape``."""
    m = np.asarray(mask)
    if m.shape != shape:
        raise ValueError(f"{who}: mask shape {m.shape} != image shape {shape}")
    if m.dtype == np.bool_:
        return m.view(np.uint8)
    if m.dtype != np.uint8:
        raise ValueError(f"{who}: mask must be uint8 or bool, got {m.dtype}")
    return m


def mask_roi(mask: np.ndarray) -> Optional[tuple[slice, slice]]:
    """(rows, cols) slices of the bounding box of the nonzero pixels of a uint8 / bool (H, W)
    mask, or None if it is empty."""
    m = np.asarray(mask)
    if m.dtype == np.bool_:
        m = m.view(np.uint8)
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(m))
    if w == 0 or h == 0:
        return None
    return slice(y, y + h), slice(x, x + w)


def points_from_depth(depth_mm: np.ndarray, mask: np.ndarray, intr: "PinholeIntrinsics") -> np.ndarray:
    """Back-project the masked pixels of a depth image into the optical frame.

    Args:
        depth_mm: (H, W) depth along the optical axis in mm: uint16 (0 = no depth) or float
            (0, negative or non-finite = no depth), registered to the mask.
        mask: (H, W) uint8 or bool, nonzero = the target's pixels.
        intr: intrinsics of the depth image (px); its size must be (W, H).

    Returns:
        (N, 3) float64 points (m) of the masked pixels with a valid depth, in row-major pixel
        order.

    Raises:
        ValueError: shapes or dtypes that do not fit.
    """
    depth = np.asarray(depth_mm)
    if depth.ndim != 2:
        raise ValueError(f"points_from_depth: depth_mm must be (H, W), got shape {depth.shape}")
    if depth.shape != (intr.height, intr.width):
        raise ValueError(f"points_from_depth: depth_mm shape {depth.shape} != intrinsics "
                         f"{intr.height}x{intr.width}")
    if not (depth.dtype == np.uint16 or np.issubdtype(depth.dtype, np.floating)):
        raise ValueError(f"points_from_depth: depth_mm must be uint16 or float, got {depth.dtype}")
    m = _as_mask_u8(mask, depth.shape, "points_from_depth")
    roi = mask_roi(m)
    if roi is None:
        return _EMPTY_POINTS.copy()
    rows, cols = roi
    d = depth[rows, cols]
    if depth.dtype == np.uint16:
        valid = d > 0
    else:
        with np.errstate(invalid="ignore"):
            valid = np.isfinite(d) & (d > 0)
    valid &= m[rows, cols] != 0
    vv, uu = np.nonzero(valid)
    z = d[vv, uu].astype(np.float64) * M_PER_MM
    u = uu.astype(np.float64) + cols.start
    v = vv.astype(np.float64) + rows.start
    out = np.empty((z.size, 3), dtype=np.float64)
    out[:, 0] = (u - intr.cx) * (z / intr.fx)
    out[:, 1] = (v - intr.cy) * (z / intr.fy)
    out[:, 2] = z
    return out


def points_from_disparity(disparity: np.ndarray, mask: np.ndarray, f_px: float, baseline_m: float,
                          cx: float, cy: float, min_disparity: float, max_disparity: float,
                          rel_tol: float = 1e-5) -> np.ndarray:
    """Triangulate the masked pixels of a rectified disparity image (square pixels).

    z = f T / d, x = (u - cx) z / f, y = (v - cy) z / f for the masked pixels whose disparity d is
    finite, positive and within [min_disparity, max_disparity] (widened by ``rel_tol`` relative, so
    that a float32 image and float64 limits of the same levels agree); 0, a value below
    min_disparity (stereo_image_proc's -1) or NaN means invalid.

    Args:
        disparity: (H, W) float disparity (px) of ``stereo_msgs/DisparityImage``.
        mask: (H, W) uint8 or bool, nonzero = the target's pixels.
        f_px: focal length f (px); baseline_m: baseline T (m), both > 0.
        cx, cy: principal point (px).
        min_disparity, max_disparity: valid disparity range (px), 0 <= min <= max (stereo_image_proc's
            default min_disparity is 0).
        rel_tol: relative slack on both range limits (dimensionless).

    Returns:
        (N, 3) float64 points (m) in the left camera's optical frame.

    Raises:
        ValueError: shapes, dtypes or parameters that do not fit.
    """
    disp = np.asarray(disparity)
    if disp.ndim != 2:
        raise ValueError(f"points_from_disparity: disparity must be (H, W), got shape {disp.shape}")
    if not np.issubdtype(disp.dtype, np.floating):
        raise ValueError(f"points_from_disparity: disparity must be float, got {disp.dtype}")
    params = np.array([f_px, baseline_m, cx, cy, min_disparity, max_disparity], dtype=np.float64)
    if not np.all(np.isfinite(params)):
        raise ValueError(f"points_from_disparity: non-finite parameter in f={f_px}, T={baseline_m}, "
                         f"cx={cx}, cy={cy}, d=[{min_disparity}, {max_disparity}]")
    if f_px <= 0.0 or baseline_m <= 0.0 or not 0.0 <= min_disparity <= max_disparity:
        raise ValueError(f"points_from_disparity: need f_px > 0, baseline_m > 0 and "
                         f"0 <= min_disparity <= max_disparity; got f={f_px}, T={baseline_m}, "
                         f"d=[{min_disparity}, {max_disparity}]")
    m = _as_mask_u8(mask, disp.shape, "points_from_disparity")
    roi = mask_roi(m)
    if roi is None:
        return _EMPTY_POINTS.copy()
    rows, cols = roi
    d = disp[rows, cols]
    lo = min_disparity * (1.0 - rel_tol)
    hi = max_disparity * (1.0 + rel_tol)
    with np.errstate(invalid="ignore"):
        valid = (d >= lo) & (d <= hi) & (d > 0.0)          # False for NaN
    valid &= m[rows, cols] != 0
    vv, uu = np.nonzero(valid)
    z = (f_px * baseline_m) / d[vv, uu].astype(np.float64)
    scale = z / f_px
    out = np.empty((z.size, 3), dtype=np.float64)
    out[:, 0] = (uu.astype(np.float64) + (cols.start - cx)) * scale
    out[:, 1] = (vv.astype(np.float64) + (rows.start - cy)) * scale
    out[:, 2] = z
    return out


# The densest-window search bins depth into bins of depth_window_m / this: the window's ends
# snap to bins, i.e. the window is found to within 1/8 of its width.
WINDOW_SUBDIVISIONS = 8


@dataclass(frozen=True)
class CentroidParams:
    """How a target's points become one position.

    ``robust`` False: the paper's plain centre of mass. True: the centre of mass of the points
    whose depth z lies in the densest window of width ``depth_window_m`` (m), the target's own
    surface: background pixels at the blob's rim (the depth and colour edges never coincide),
    multipath outliers of glossy targets and occluders fall outside it. ``depth_window_m`` should
    cover the target's depth extent (a sphere's radius, a flat target's diameter when tilted).
    """

    min_points: int = 15            # fewer points (after rejection) give no centroid
    robust: bool = True             # densest depth window before the mean
    depth_window_m: float = 0.05    # width of that window (m)

    def __post_init__(self) -> None:
        if self.min_points < 1:
            raise ValueError(f"CentroidParams.min_points: {self.min_points} must be >= 1")
        if not (np.isfinite(self.depth_window_m) and self.depth_window_m > 0.0):
            raise ValueError(f"CentroidParams.depth_window_m: {self.depth_window_m} must be > 0")


def _finite_points(points: np.ndarray, who: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"{who}: expected (N, 3) points, got shape {p.shape}")
    finite = np.isfinite(p).all(axis=1)
    return p if finite.all() else p[finite]


def densest_depth_window(z_m: np.ndarray, window_m: float) -> np.ndarray:
    """bool mask (N,) of the depths (m, finite, N >= 1) in the window of width ``window_m`` (m)
    that holds the most of them; of equally full windows, the nearest. The window's ends lie on
    a grid of ``window_m / WINDOW_SUBDIVISIONS`` from the smallest depth."""
    z = np.asarray(z_m, dtype=np.float64)
    if not (np.isfinite(window_m) and window_m > 0.0):
        raise ValueError(f"densest_depth_window: window_m must be > 0, got {window_m}")
    if z.size == 0:
        return np.zeros(0, dtype=bool)
    step = window_m / WINDOW_SUBDIVISIONS
    z0 = float(z.min())
    index = ((z - z0) / step).astype(np.int64)
    counts = np.bincount(index)
    if counts.size <= WINDOW_SUBDIVISIONS:
        return np.ones(z.shape, dtype=bool)
    cum = np.concatenate(([0], np.cumsum(counts)))
    in_window = cum[WINDOW_SUBDIVISIONS:] - cum[:-WINDOW_SUBDIVISIONS]   # window from bin i
    first = int(np.argmax(in_window))
    return (index >= first) & (index < first + WINDOW_SUBDIVISIONS)


def centroid(points: np.ndarray, min_points: int) -> Optional[np.ndarray]:
    """Centre of mass (3,) (m) of (N, 3) points, the paper's estimate; None if fewer than
    ``min_points`` finite points."""
    p = _finite_points(points, "centroid")
    if p.shape[0] < max(1, int(min_points)):
        return None
    return p.mean(axis=0)


def robust_centroid(points: np.ndarray, min_points: int,
                    depth_window_m: float = CentroidParams.depth_window_m) -> Optional[np.ndarray]:
    """Centre of mass (3,) (m) of the points whose z lies in the densest depth window of width
    ``depth_window_m`` (m, see :func:`densest_depth_window`); None if fewer than ``min_points``
    finite points remain."""
    position, _ = target_centroid(points, CentroidParams(max(1, int(min_points)), True, depth_window_m))
    return position


def target_points(points: np.ndarray, params: CentroidParams) -> np.ndarray:
    """The finite ones of (N, 3) points (m) that the centroid averages: for ``params.robust``
    those in the densest depth window (:func:`densest_depth_window`), else all."""
    p = _finite_points(points, "target_points")
    if params.robust and p.shape[0] >= params.min_points:
        p = p[densest_depth_window(p[:, 2], params.depth_window_m)]
    return p


def target_centroid(points: np.ndarray, params: CentroidParams) -> tuple[Optional[np.ndarray], int]:
    """Position (3,) (m) of (N, 3) points as ``params`` say (robust or plain centre of mass) and
    the number of points it averages; (None, that number) when fewer than ``params.min_points``."""
    p = target_points(points, params)
    if p.shape[0] < params.min_points:
        return None, int(p.shape[0])
    return p.mean(axis=0), int(p.shape[0])
