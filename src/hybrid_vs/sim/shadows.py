"""Shadows of the renderer's light in the colour images: a shadow map, tested per pixel.

The renderers shade with one directional light (TinyRenderer's, see
:mod:`hybrid_vs.sim.gl_render`) and draw no shadows. :func:`light_view` is a camera far along
the light's direction that sees the cell nearly orthographically; its depth image is the shadow
map. :func:`shade` darkens each pixel of a camera's colour image whose surface point lies
behind the map's surface: there the light's diffuse part is blocked and only the ambient stays,
``ambient / (ambient + diffuse max(n.l, 0))``. The test runs on a grid of a third of a map cell
as the camera sees it (2 to 8 px) and is interpolated between (shadows under several lamps are
soft at their edges anyway). A fixed camera's background keeps its light geometry on that
grid (:class:`FixedShadowGrid`), so its frames recompute only what lies in front of it. Pure
numpy/OpenCV; units m, px.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.sim.gl_render import AMBIENT, DIFFUSE

_DISTANCE_M = 20.0      # the light camera's distance from the cell: near-orthographic
_STEP = 2               # the test's finest grid (px)


@dataclass(frozen=True)
class LightView:
    """The shadow map's camera: intrinsics, pose, clip range (m), a pixel's footprint (m) and the
    depth tolerance (m)."""

    intrinsics: PinholeIntrinsics
    world_T_light: np.ndarray
    near_m: float
    far_m: float
    cell_m: float       # one map pixel's footprint
    bias_m: float
    light_T_world: np.ndarray


def light_view(light_world: np.ndarray, centre_world: np.ndarray, half_extent_m: float,
               size_px: int) -> LightView:
    """The camera that looks at ``centre_world`` (m) from :data:`_DISTANCE_M` toward the light
    (unit vector ``light_world``, world), its ``size_px`` square image covering ``half_extent_m``
    either side. The tolerance is two map pixels' footprint, so a lit surface does not shadow
    itself."""
    lw = np.asarray(light_world, dtype=float)
    lw = lw / np.linalg.norm(lw)
    z_axis = -lw                                   # the camera looks along the light's rays
    up = np.array([0.0, 0.0, 1.0]) if abs(z_axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    x_axis = np.cross(up, z_axis)
    x_axis /= np.linalg.norm(x_axis)
    y_axis = np.cross(z_axis, x_axis)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x_axis, y_axis, z_axis])
    pose[:3, 3] = np.asarray(centre_world, dtype=float) + _DISTANCE_M * lw
    f = 0.5 * size_px * _DISTANCE_M / half_extent_m
    c = 0.5 * (size_px - 1)
    intr = PinholeIntrinsics(int(size_px), int(size_px), f, f, c, c)
    pixel_m = 2.0 * half_extent_m / size_px
    return LightView(intr, pose, _DISTANCE_M - 3.0 * half_extent_m, _DISTANCE_M + 3.0 * half_extent_m,
                     pixel_m, 2.0 * pixel_m, np.linalg.inv(pose))


@dataclass(frozen=True)
class _Geometry:
    """The light geometry of points of a camera's test grid (float32 arrays of one shape): where
    each falls in the shadow map (px), its depth along the light (m), the depth tolerance (m,
    slope-scaled), n . l, and which points show a surface (bool)."""

    map_u: np.ndarray
    map_v: np.ndarray
    lz: np.ndarray
    tolerance: np.ndarray
    n_dot_l: np.ndarray
    ok: np.ndarray

    def scatter(self, mask: np.ndarray, part: "_Geometry") -> "_Geometry":
        """A copy of this grid's geometry with ``part`` (that of the points of the bool ``mask``) in place."""
        fields = {}
        for name in ("map_u", "map_v", "lz", "tolerance", "n_dot_l", "ok"):
            whole = getattr(self, name).copy()
            whole[mask] = getattr(part, name)
            fields[name] = whole
        return _Geometry(**fields)


def _geometry(zs: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics, step: int, world_T_optical: np.ndarray,
              view: LightView, light_world: np.ndarray,
              mask: Optional[np.ndarray] = None) -> _Geometry:
    """The light geometry of the test grid ``zs`` (the camera's depth every ``step`` px, m;
    ``seen`` its bool mask): of the whole grid, or of the points of the bool ``mask`` (1-D)."""
    u_px = (np.arange(zs.shape[1], dtype=np.float32) * step)[None, :]
    v_px = (np.arange(zs.shape[0], dtype=np.float32) * step)[:, None]
    if mask is None:
        box = (0, zs.shape[0], 0, zs.shape[1])
        zp, okp = zs, seen & np.isfinite(zs)
    else:
        any_row, any_col = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        box = (int(any_row[0]), int(any_row[-1]) + 1, int(any_col[0]), int(any_col[-1]) + 1)
        zp = zs[mask]
        okp = seen[mask] & np.isfinite(zp)
        u_px = np.broadcast_to(u_px, zs.shape)[mask]
        v_px = np.broadcast_to(v_px, zs.shape)[mask]
    rx = (u_px - np.float32(intr.cx)) / np.float32(intr.fx)
    ry = (v_px - np.float32(intr.cy)) / np.float32(intr.fy)
    z = np.where(okp, zp, np.float32(1.0))
    x, y = z * rx, z * ry
    light_T_optical = (view.light_T_world @ np.asarray(world_T_optical, dtype=float)).astype(np.float32)
    r, t = light_T_optical[:3, :3], light_T_optical[:3, 3]
    lx = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z + t[0]
    ly = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z + t[1]
    lz = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z + t[2]
    li = view.intrinsics
    inv_lz = np.float32(1.0) / lz
    # n . l, the normal from the depth's 3x3 gradient over the grid, as surface_normals gives it;
    # the Sobel runs on the points' box and one point around it, so a point's normal does not
    # depend on the box
    h, w = zs.shape
    r0, r1, c0, c1 = box
    e0, f0 = max(0, r0 - 1), max(0, c0 - 1)
    patch = np.ascontiguousarray(zs[e0:min(h, r1 + 1), f0:min(w, c1 + 1)], dtype=np.float32)
    if not np.isfinite(patch).all():
        patch = np.where(np.isfinite(patch), patch, np.float32(0.0)).astype(np.float32)
    a = cv2.Sobel(patch, cv2.CV_32F, 1, 0, ksize=3, scale=float(intr.fx) / (8.0 * step))
    b = cv2.Sobel(patch, cv2.CV_32F, 0, 1, ksize=3, scale=float(intr.fy) / (8.0 * step))
    zn = np.where(np.isfinite(zp), zp, np.float32(0.0))
    if mask is not None:
        inside = mask[e0:e0 + patch.shape[0], f0:f0 + patch.shape[1]]
        a, b = a[inside], b[inside]
    c = -(a * rx + b * ry + zn)
    light_opt = np.asarray(world_T_optical, dtype=float)[:3, :3].T @ np.asarray(light_world, dtype=float)
    lo = light_opt / np.linalg.norm(light_opt)
    norm = np.sqrt(a * a + b * b + c * c) + np.float32(1e-12)
    n_dot_l = np.clip((a * np.float32(lo[0]) + b * np.float32(lo[1]) + c * np.float32(lo[2])) / norm, 0.0, 1.0)
    # a surface at a grazing angle to the light spans more depth within one map cell: the
    # tolerance grows with the tangent of that angle (slope-scaled bias), up to elevenfold
    sine = np.sqrt(np.maximum(np.float32(1.0) - n_dot_l * n_dot_l, np.float32(0.0)))
    tangent = sine / np.maximum(n_dot_l, np.float32(0.1))
    return _Geometry(np.float32(li.fx) * lx * inv_lz + np.float32(li.cx),
                     np.float32(li.fy) * ly * inv_lz + np.float32(li.cy),
                     lz, np.float32(view.bias_m) * (np.float32(1.0) + tangent), n_dot_l.astype(np.float32), okp)


@dataclass(frozen=True)
class FixedShadowGrid:
    """A fixed camera's static background on the test grid, with its light geometry computed
    once (:meth:`of`). Per frame :func:`shade` then recomputes only the points in front of the
    background and those beside them; the result is the same as without it."""

    world_T_optical: np.ndarray
    step: int
    zs: np.ndarray          # the background's depth on the grid (m)
    geometry: _Geometry

    @classmethod
    def of(cls, z_m: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics, world_T_optical: np.ndarray,
           view: LightView, light_world: np.ndarray) -> "FixedShadowGrid":
        """The grid of the background depth ``z_m`` (m; ``seen`` its bool mask) of the camera at
        ``world_T_optical``."""
        step = grid_step(z_m, seen, intr, view)
        zs = np.ascontiguousarray(np.asarray(z_m, dtype=np.float32)[::step, ::step])
        ok = np.asarray(seen, dtype=bool)[::step, ::step]
        return cls(np.array(world_T_optical, dtype=float), step, zs,
                   _geometry(zs, ok, intr, step, world_T_optical, view, light_world))


def shade(bgr: np.ndarray, z_m: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics,
          world_T_optical: np.ndarray, view: LightView, light_depth_m: np.ndarray,
          light_world: np.ndarray, fixed: Optional[FixedShadowGrid] = None) -> tuple[np.ndarray, np.ndarray]:
    """(the colour image with its shadows, the lit fraction (H, W) float32, 1 = lit) of a camera
    at ``world_T_optical`` whose perfect depth is ``z_m`` (m), ``seen`` (bool) marking the pixels
    that show a surface, under the shadow map ``light_depth_m`` of ``view``. ``bgr`` itself (and
    None) when nothing is in shadow. ``fixed``: the camera's background grid, when ``z_m`` is
    that background with nearer surfaces composited over it (a fixed Kinect's frames)."""
    seen = np.asarray(seen, dtype=bool)
    if fixed is not None and np.array_equal(fixed.world_T_optical, world_T_optical):
        step = fixed.step
        zs = np.ascontiguousarray(np.asarray(z_m, dtype=np.float32)[::step, ::step])
        geo = fixed.geometry
        front = zs < fixed.zs                         # what lies in front of the background
        if front.any():
            # and one grid point around it: the normals of the points beside it change too
            near = cv2.dilate(front.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
            geo = geo.scatter(near, _geometry(zs, seen[::step, ::step], intr, step, world_T_optical, view,
                                              light_world, near))
    else:
        step = grid_step(z_m, seen, intr, view)
        zs = np.ascontiguousarray(np.asarray(z_m, dtype=np.float32)[::step, ::step])
        geo = _geometry(zs, seen[::step, ::step], intr, step, world_T_optical, view, light_world)
    if not geo.ok.any():
        return bgr, None
    # outside the map nothing is in front: the border reads as infinitely far
    occluder = cv2.remap(np.asarray(light_depth_m, dtype=np.float32), geo.map_u, geo.map_v, cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=float(np.finfo(np.float32).max))
    # how far each surface lies behind the map's (m), against its tolerance
    shadowed = geo.ok & (geo.lz - occluder > geo.tolerance)
    any_row = np.flatnonzero(shadowed.any(axis=1))
    if any_row.size == 0:
        return bgr, None
    any_col = np.flatnonzero(shadowed.any(axis=0))
    # the light's diffuse part is blocked there: only the ambient stays
    lit = np.where(shadowed, np.float32(AMBIENT) / (np.float32(AMBIENT) + np.float32(DIFFUSE) * geo.n_dot_l),
                   np.float32(1.0)).astype(np.float32)
    full = cv2.resize(lit, (zs.shape[1] * step, zs.shape[0] * step), interpolation=cv2.INTER_LINEAR)
    full = np.ascontiguousarray(full[:bgr.shape[0], :bgr.shape[1]])
    # darken only the shadows' bounding box (one grid cell more for the interpolation), in 8 bits
    r0, r1, c0, c1 = any_row[0], any_row[-1] + 1, any_col[0], any_col[-1] + 1
    box = (slice(max(0, (r0 - 1) * step), (r1 + 1) * step), slice(max(0, (c0 - 1) * step), (c1 + 1) * step))
    out = bgr.copy()
    lit8 = cv2.cvtColor(cv2.convertScaleAbs(full[box], alpha=255.0), cv2.COLOR_GRAY2BGR)
    out[box] = cv2.multiply(bgr[box], lit8, scale=1.0 / 255.0)
    return out, full


def grid_step(z_m: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics, view: LightView) -> int:
    """The test's grid (px): a third of a shadow-map cell as the camera sees it at the median
    depth of what it sees, 2 to 8 px."""
    sample = np.asarray(z_m, dtype=np.float32)[::16, ::16][np.asarray(seen, dtype=bool)[::16, ::16]]
    if sample.size == 0:
        return _STEP
    cell_px = intr.fx * view.cell_m / max(float(np.median(sample)), 1e-3)
    return int(np.clip(cell_px // 3, _STEP, 8))
