"""A flat target's centre from its quantised 3D points: a plane, and the pixels' areas on it.

The centre of mass of a blob's 3D points is not the centre of a flat target seen at an angle.
Each pixel covers an area of the target that grows with its depth: a pixel whose ray meets the
plane n . p = c (n a unit normal, p in the camera's optical frame) at depth z covers

    dA = z^3 / (f_x f_y |c|)  (m^2 per px),

so the nearer half of a tilted disk holds more pixels than the farther half and the plain mean
moves toward the camera's side (about 3 sin(tilt) <r^2> / z: 3-4 mm for the bulls-eye's red rings
seen 0.25 rad off their normal at 0.3 m). Here the points give the plane (a total least squares
fit, refitted without its outliers), every pixel of the target's mask is cast onto it along its
ray, and the centre is the area-weighted mean of those points. Casting onto the fitted plane also
replaces each pixel's quantised depth (the wrist stereo's 7 mm planes) by the plane's.

A circular target (the bulls-eye's rings) is also found where part of it is hidden, as the tool
in front of it hides the bottom of the outer red ring from the wrist sensor: the blob's outer
contour is cast onto the plane and a circle fitted to it, the contour's stretches inside the
circle (along an occluder or the image's edge) dropped as outliers (:func:`circle_centre`).

A sphere of known radius (the ball) is found the same way where part of it is hidden or missing
from its blob (the tool in front of it, a highlight or a dark limb outside the colour profile):
the rays of its outer contour are tangent to it, so they lie on a cone about the ray to its
centre, fitted with the contour's stretches inside the cone dropped (:func:`fit_cone`); the
distance along that ray comes from the points, each of which lies on the sphere
(:func:`sphere_centre`). The centre of mass of the visible points moves away from whatever hides
part of the cap.

Points and rays are in the optical frame (x right, y down, z forward; m).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, TypeVar

import cv2
import numpy as np

from hybrid_vs.perception.points import mask_roi

__all__ = ["SURFACE_MODELS", "PlaneFit", "depth_step", "fit_plane", "mask_rays", "contour_rays", "planar_centre",
           "fit_circle", "circle_centre", "fit_cone", "sphere_centre"]

SURFACE_MODELS = ("points", "plane", "circle", "sphere")
"""How a tracker turns a target's points into its centre: ``points``, the (robust) centre of mass
of the points (the paper's); ``plane``, a flat target's area-weighted centre on its fitted plane;
``circle``, a flat circular target's centre from its outer contour on that plane; ``sphere``, a
sphere's centre from the cone of its outer contour and its points."""

Model = TypeVar("Model")
_MAD_TO_SIGMA = 1.4826      # a normal distribution's sigma over its median absolute deviation
CLIP_SIGMAS = 3.0           # points beyond this many sigmas of the plane are outliers
RESIDUAL_FLOOR_M = 0.001    # ... with sigma never taken below this (m): quantised depth can give MAD 0
QUANTISED_KEEP_STEPS = 1.5  # ... nor a point within this many depth steps: rounding (1/2) and the next plane (1)
MIN_GRAZING_COS = 0.05      # rays meeting the plane at a lower |cos| than this are not cast (grazing)
CIRCLE_FLOOR_M = 0.0005     # the circle fit's robust sigma is never taken below this (m)
MIN_CONTOUR_POINTS = 12     # fewest contour points for a circle or a cone
CONE_FLOOR_RAD = 0.001      # the cone fit's robust sigma is never taken below this (rad; ~1 px at f 1000 px)


@dataclass(frozen=True)
class PlaneFit:
    """The plane n . p = offset_m (optical frame): ``normal`` (3,) unit, facing the camera
    (n_z < 0); ``rms_m`` of the inliers' distances (m); ``inliers`` (N,) bool over the points."""

    normal: np.ndarray
    offset_m: float
    rms_m: float
    inliers: np.ndarray


def _tls_plane(p: np.ndarray) -> tuple[np.ndarray, float]:
    mean = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - mean, full_matrices=False)
    normal = vt[-1]
    if normal[2] > 0.0:
        normal = -normal
    return normal, float(normal @ mean)


def _robust_refit(fit: Callable[[np.ndarray], Model], residuals: Callable[[Model], np.ndarray], keep: np.ndarray,
                  floor_m: float, need: int, iterations: int, min_clip_m: float = 0.0) -> tuple[Model, np.ndarray]:
    """``fit(keep)`` to the kept points, then refitted up to ``iterations`` times to the points
    whose |``residuals(model)``| (m, non-finite: out) lie within :data:`CLIP_SIGMAS` robust sigmas
    (from the kept points' median, never below ``floor_m``), and never within less than
    ``min_clip_m``; it stops when the inliers no longer change or fewer than ``need`` would
    remain. Returns (the model, its inliers (N,) bool)."""
    model = fit(keep)
    for _ in range(max(0, int(iterations))):
        distance = np.abs(residuals(model))
        distance[~np.isfinite(distance)] = np.inf
        sigma = max(_MAD_TO_SIGMA * float(np.median(distance[keep])), floor_m)
        new_keep = distance <= max(CLIP_SIGMAS * sigma, min_clip_m)
        if new_keep.sum() < need:
            break
        changed = not np.array_equal(new_keep, keep)
        keep = new_keep
        model = fit(keep)
        if not changed:
            break
    return model, keep


def depth_step(z_m: np.ndarray) -> float:
    """The smallest gap (m) between the distinct depths ``z_m`` (N,) holds: a quantising sensor's
    step (the wrist stereo's planes), about 0 for a sensor that resolves finer; 0 for fewer than
    two distinct depths."""
    levels = np.unique(np.asarray(z_m, dtype=np.float64))
    levels = levels[np.isfinite(levels)]
    return float(np.diff(levels).min()) if levels.size >= 2 else 0.0


def fit_plane(points: np.ndarray, min_points: int = 3, iterations: int = 3) -> Optional[PlaneFit]:
    """The total least squares plane of (N, 3) points (m, optical frame), refitted ``iterations``
    times without the points beyond :data:`CLIP_SIGMAS` robust sigmas of it, but never without
    those within :data:`QUANTISED_KEEP_STEPS` of the points' own depth step (:func:`depth_step`):
    a target seen nearly face on lies mostly on one of a quantising sensor's planes, and the
    patches snapped to the next plane carry the depth between them; None if fewer than
    ``max(3, min_points)`` points (or inliers) or if they are collinear."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"fit_plane: expected (N, 3) points, got shape {p.shape}")
    need = max(3, int(min_points))
    keep = np.asarray(np.isfinite(p).all(axis=1), dtype=bool)
    if keep.sum() < need:
        return None
    (normal, offset), keep = _robust_refit(lambda k: _tls_plane(p[k]), lambda m: p @ m[0] - m[1], keep,
                                           RESIDUAL_FLOOR_M, need, iterations,
                                           QUANTISED_KEEP_STEPS * depth_step(p[keep, 2]))
    sv = np.linalg.svd(p[keep] - p[keep].mean(axis=0), compute_uv=False)
    if sv[1] <= 1e-9 * max(sv[0], 1e-12):
        return None   # collinear: no plane
    residual = p[keep] @ normal - offset
    return PlaneFit(normal, offset, float(np.sqrt(np.mean(residual * residual))), np.asarray(keep, dtype=bool))


def mask_rays(mask: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The rays (N, 3) through the centres of the nonzero pixels of a uint8 / bool (H, W) mask,
    scaled to z = 1: ((u - cx) / fx, (v - cy) / fy, 1), in row-major pixel order (px -> m/m)."""
    m = np.asarray(mask)
    if m.ndim != 2:
        raise ValueError(f"mask_rays: mask must be (H, W), got shape {m.shape}")
    if not (fx > 0.0 and fy > 0.0):
        raise ValueError(f"mask_rays: need fx, fy > 0, got {fx}, {fy}")
    roi = mask_roi(m)
    if roi is None:
        return np.zeros((0, 3))
    rows, cols = roi
    vv, uu = np.nonzero(m[rows, cols])
    rays = np.ones((vv.size, 3))
    rays[:, 0] = (uu + cols.start - cx) / fx
    rays[:, 1] = (vv + rows.start - cy) / fy
    return rays


def contour_rays(mask: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The rays (N, 3), z = 1, through the pixels of the outer contour of a uint8 / bool (H, W)
    mask's largest blob, without those on the image's border (where the view, not the target,
    ends the blob)."""
    m = np.ascontiguousarray(np.asarray(mask).astype(np.uint8))
    if m.ndim != 2:
        raise ValueError(f"contour_rays: mask must be (H, W), got shape {m.shape}")
    contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if not contours:
        return np.zeros((0, 3))
    uv = max(contours, key=cv2.contourArea).reshape(-1, 2)
    h, w = m.shape
    inside = (uv[:, 0] > 0) & (uv[:, 0] < w - 1) & (uv[:, 1] > 0) & (uv[:, 1] < h - 1)
    edge = np.zeros(m.shape, np.uint8)
    edge[uv[inside, 1], uv[inside, 0]] = 1
    return mask_rays(edge, fx, fy, cx, cy)


def planar_centre(plane: PlaneFit, rays: np.ndarray) -> Optional[np.ndarray]:
    """The area-weighted centre (3,) (m, optical frame) of the pixels whose rays (N, 3), z = 1,
    meet ``plane``: each ray cast onto the plane at depth z, weighted by z^3 (its area there);
    rays at a grazing angle or meeting the plane behind the camera are left out. None if none is
    left."""
    r = np.asarray(rays, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"planar_centre: expected (N, 3) rays, got shape {r.shape}")
    if r.shape[0] == 0:
        return None
    denom = r @ plane.normal
    cos = np.abs(denom) / np.linalg.norm(r, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = plane.offset_m / denom
    usable = (cos >= MIN_GRAZING_COS) & np.isfinite(z) & (z > 0.0)
    if not usable.any():
        return None
    z = z[usable]
    weights = z ** 3
    cast = r[usable] * z[:, None]
    return (weights[:, None] * cast).sum(axis=0) / weights.sum()


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal axes of the plane with unit ``normal``."""
    seed = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(normal, seed)
    a /= np.linalg.norm(a)
    return np.stack([a, np.cross(normal, a)])


def _kasa(xy: np.ndarray) -> tuple[np.ndarray, float]:
    a = np.column_stack([2.0 * xy, np.ones(len(xy))])
    sol = np.linalg.lstsq(a, (xy * xy).sum(axis=1), rcond=None)[0]
    centre = sol[:2]
    return centre, float(np.sqrt(max(sol[2] + centre @ centre, 0.0)))


def fit_circle(xy: np.ndarray, iterations: int = 8) -> Optional[tuple[np.ndarray, float, np.ndarray]]:
    """A circle through (N, 2) points (m) of which a minority lie inside it (an occluder's edge):
    fitted (algebraically) to the outer half of the points about their mean, then refitted to
    the points within :data:`CLIP_SIGMAS` robust sigmas of it. Returns (centre (2,), radius (m),
    inliers (N,) bool), None with fewer than :data:`MIN_CONTOUR_POINTS` points or inliers."""
    p = np.asarray(xy, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"fit_circle: expected (N, 2) points, got shape {p.shape}")
    if p.shape[0] < MIN_CONTOUR_POINTS:
        return None
    distance = np.linalg.norm(p - p.mean(axis=0), axis=1)
    keep = distance >= np.median(distance)
    if keep.sum() < MIN_CONTOUR_POINTS:
        return None
    (centre, radius), keep = _robust_refit(lambda k: _kasa(p[k]),
                                           lambda m: np.linalg.norm(p - m[0], axis=1) - m[1], keep,
                                           CIRCLE_FLOOR_M, MIN_CONTOUR_POINTS, iterations)
    return centre, radius, keep


def circle_centre(plane: PlaneFit, rays: np.ndarray) -> Optional[np.ndarray]:
    """The centre (3,) (m, optical frame) of the circle through the contour rays (N, 3), z = 1,
    cast onto ``plane`` (:func:`fit_circle`); None where too few of them meet the plane."""
    r = np.asarray(rays, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"circle_centre: expected (N, 3) rays, got shape {r.shape}")
    denom = r @ plane.normal
    with np.errstate(divide="ignore", invalid="ignore"):
        z = plane.offset_m / denom
        cos = np.abs(denom) / np.linalg.norm(r, axis=1)
    usable = (cos >= MIN_GRAZING_COS) & np.isfinite(z) & (z > 0.0)
    cast = r[usable] * z[usable, None]
    if cast.shape[0] < MIN_CONTOUR_POINTS:
        return None
    origin = plane.normal * plane.offset_m         # the plane's point nearest the camera
    basis = _plane_basis(plane.normal)
    fit = fit_circle((cast - origin) @ basis.T)
    if fit is None:
        return None
    return origin + fit[0] @ basis


def _cone(u: np.ndarray) -> tuple[np.ndarray, float]:
    # unit rays on a cone of unit axis a and half-angle alpha satisfy u . w = 1, w = a / cos(alpha)
    w = np.linalg.lstsq(u, np.ones(len(u)), rcond=None)[0]
    norm = float(np.linalg.norm(w))
    if not norm > 1.0:
        return w / max(norm, 1e-12), 0.0
    return w / norm, float(np.arccos(1.0 / norm))


def fit_cone(rays: np.ndarray, iterations: int = 8) -> Optional[tuple[np.ndarray, float, np.ndarray]]:
    """The circular cone with its apex at the camera through (N, 3) rays (any length, pointing
    forward) of which a minority lie inside it (an occluder's edge): a sphere's silhouette, whose
    rays are tangent to it, lies on the cone about the ray to its centre. Fitted (algebraically,
    to unit rays) to the outer half of the rays about their mean direction, then refitted to the
    rays within :data:`CLIP_SIGMAS` robust sigmas (angles) of it. Returns (axis (3,) unit, half-
    angle (rad), inliers (N,) bool); None with fewer than :data:`MIN_CONTOUR_POINTS` rays or
    inliers, or no cone."""
    r = np.asarray(rays, dtype=np.float64)
    if r.ndim != 2 or r.shape[1] != 3:
        raise ValueError(f"fit_cone: expected (N, 3) rays, got shape {r.shape}")
    if r.shape[0] < MIN_CONTOUR_POINTS:
        return None
    u = r / np.linalg.norm(r, axis=1, keepdims=True)
    mean = u.mean(axis=0)
    mean /= np.linalg.norm(mean)
    angle = np.arccos(np.clip(u @ mean, -1.0, 1.0))
    keep = angle >= np.median(angle)
    if keep.sum() < MIN_CONTOUR_POINTS:
        return None
    (axis, half_angle), keep = _robust_refit(
        lambda k: _cone(u[k]), lambda m: np.arccos(np.clip(u @ m[0], -1.0, 1.0)) - m[1], keep,
        CONE_FLOOR_RAD, MIN_CONTOUR_POINTS, iterations)
    if not half_angle > 0.0 or axis[2] <= 0.0:
        return None
    return axis, half_angle, keep


def sphere_centre(points: np.ndarray, rays: np.ndarray, radius_m: float) -> Optional[tuple[np.ndarray, np.ndarray]]:
    """The centre (3,) (m, optical frame) of a sphere of ``radius_m`` from its outer contour's
    rays (N, 3) (:func:`fit_cone`: the direction) and its surface points (M, 3) (m, optical
    frame: the distance). A point p on the near side of a sphere whose centre lies at distance d
    along the unit axis a satisfies |p - d a| = r, so d = |p| cos t + sqrt(r^2 - |p|^2 sin^2 t),
    t the angle between p and a; the distance is the median of the points' d (the points that
    an occluder's disparity spreads over are a minority). Returns (centre, axis); None where no
    cone fits or no point is left."""
    if not radius_m > 0.0:
        raise ValueError(f"sphere_centre: radius_m must be > 0, got {radius_m}")
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"sphere_centre: expected (M, 3) points, got shape {p.shape}")
    p = p[np.isfinite(p).all(axis=1)]
    fit = fit_cone(rays)
    if fit is None or p.shape[0] == 0:
        return None
    axis = fit[0]
    along = p @ axis
    across2 = np.maximum((p * p).sum(axis=1) - along * along, 0.0)
    distance = along + np.sqrt(np.maximum(radius_m * radius_m - across2, 0.0))
    return float(np.median(distance)) * axis, axis
