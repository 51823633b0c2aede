"""Shadows of the renderer's light in the colour images: a shadow map, tested per pixel.

The renderers shade with one directional light (TinyRenderer's, see
:mod:`hybrid_vs.sim.gl_render`) and draw no shadows. :func:`light_view` is a camera far along
the light's direction that sees the cell nearly orthographically; its depth image is the shadow
map. :func:`shade` darkens each pixel of a camera's colour image whose surface point lies
behind the map's surface: there the light's diffuse part is blocked and only the ambient stays,
``ambient / (ambient + diffuse max(n.l, 0))``. The test runs on a grid of a third of a map cell
as the camera sees it (2 to 8 px) and is interpolated between (shadows under several lamps are
soft at their edges anyway). Pure numpy/OpenCV; units m, px.
"""
from __future__ import annotations

from dataclasses import dataclass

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
                     pixel_m, 2.0 * pixel_m)


def shade(bgr: np.ndarray, z_m: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics,
          world_T_optical: np.ndarray, view: LightView, light_depth_m: np.ndarray,
          light_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(the colour image with its shadows, the lit fraction (H, W) float32, 1 = lit) of a camera
    at ``world_T_optical`` whose perfect depth is ``z_m`` (m), ``seen`` (bool) marking the pixels
    that show a surface, under the shadow map ``light_depth_m`` of ``view``. ``bgr`` itself (and
    None) when nothing is in shadow."""
    step = grid_step(z_m, seen, intr, view)
    zs = np.asarray(z_m, dtype=np.float32)[::step, ::step]
    ok = np.asarray(seen, dtype=bool)[::step, ::step] & np.isfinite(zs)
    if not ok.any():
        return bgr, None
    z = np.where(ok, zs, np.float32(1.0))
    x = z * ((np.arange(zs.shape[1], dtype=np.float32) * step - np.float32(intr.cx)) / np.float32(intr.fx))[None, :]
    y = z * ((np.arange(zs.shape[0], dtype=np.float32) * step - np.float32(intr.cy)) / np.float32(intr.fy))[:, None]
    light_T_optical = (np.linalg.inv(view.world_T_light) @ np.asarray(world_T_optical, dtype=float)).astype(np.float32)
    r, t = light_T_optical[:3, :3], light_T_optical[:3, 3]
    lx = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z + t[0]
    ly = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z + t[1]
    lz = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z + t[2]
    li = view.intrinsics
    inv_lz = np.float32(1.0) / lz
    map_u = np.float32(li.fx) * lx * inv_lz + np.float32(li.cx)
    map_v = np.float32(li.fy) * ly * inv_lz + np.float32(li.cy)
    # outside the map nothing is in front: the border reads as infinitely far
    occluder = cv2.remap(np.asarray(light_depth_m, dtype=np.float32), map_u, map_v, cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=float(np.finfo(np.float32).max))
    behind_all = lz - occluder           # how far the surface lies behind the map's (m)
    dark_grid = ok & (behind_all > np.float32(view.bias_m))
    rows, cols = np.nonzero(dark_grid)
    if rows.size == 0:
        return bgr, None
    behind = behind_all[rows, cols]
    # the diffuse part that the shadow takes away, from the surface's normal (optical frame),
    # over the shadow's bounding box on the test's grid
    r0, r1, c0, c1 = rows.min(), rows.max() + 1, cols.min(), cols.max() + 1
    light_opt = np.asarray(world_T_optical, dtype=float)[:3, :3].T @ np.asarray(light_world, dtype=float)
    n_dot_l = _cosine_to_light(zs[r0:r1, c0:c1], intr, step, int(c0), int(r0),
                               light_opt / np.linalg.norm(light_opt))[rows - r0, cols - c0]
    # a surface at a grazing angle to the light spans more depth within one map cell: the
    # tolerance grows with the tangent of that angle (slope-scaled bias), up to elevenfold
    tangent = np.sqrt(np.maximum(1.0 - n_dot_l ** 2, 0.0)) / np.maximum(n_dot_l, 0.1)
    shadowed = behind > view.bias_m * (1.0 + tangent)
    if not shadowed.any():
        return bgr, None
    lit = np.ones(zs.shape, np.float32)
    lit[rows[shadowed], cols[shadowed]] = AMBIENT / (AMBIENT + DIFFUSE * n_dot_l[shadowed])
    full = cv2.resize(lit, (zs.shape[1] * step, zs.shape[0] * step), interpolation=cv2.INTER_LINEAR)
    full = np.ascontiguousarray(full[:bgr.shape[0], :bgr.shape[1]])
    # darken only the shadows' bounding box (one grid cell more for the interpolation)
    box = (slice(max(0, (r0 - 1) * step), (r1 + 1) * step), slice(max(0, (c0 - 1) * step), (c1 + 1) * step))
    out = bgr.copy()
    out[box] = cv2.multiply(bgr[box], cv2.merge([full[box]] * 3), dtype=cv2.CV_8U)
    return out, full


def _cosine_to_light(z_m: np.ndarray, intr: PinholeIntrinsics, step: int, c0: int, r0: int,
                     light_optical: np.ndarray) -> np.ndarray:
    """n . l (float32, clipped to [0, 1]) of the surface in the depth patch ``z_m`` (m), sampled
    every ``step`` px from pixel (``c0 step``, ``r0 step``), for the unit vector toward the light
    ``light_optical``: the normal from the depth's gradient, as :func:`surface_normals` gives it."""
    z = np.where(np.isfinite(z_m), z_m, np.float32(0.0)).astype(np.float32)
    h, w = z.shape
    rx = ((np.arange(c0, c0 + w, dtype=np.float32) * step - np.float32(intr.cx)) / np.float32(intr.fx))[None, :]
    ry = ((np.arange(r0, r0 + h, dtype=np.float32) * step - np.float32(intr.cy)) / np.float32(intr.fy))[:, None]
    a = cv2.Sobel(z, cv2.CV_32F, 1, 0, ksize=3, scale=float(intr.fx) / (8.0 * step))
    b = cv2.Sobel(z, cv2.CV_32F, 0, 1, ksize=3, scale=float(intr.fy) / (8.0 * step))
    c = -(a * rx + b * ry + z)
    lx, ly, lz = (np.float32(v) for v in light_optical)
    norm = np.sqrt(a * a + b * b + c * c) + np.float32(1e-12)
    return np.clip((a * lx + b * ly + c * lz) / norm, 0.0, 1.0)


def grid_step(z_m: np.ndarray, seen: np.ndarray, intr: PinholeIntrinsics, view: LightView) -> int:
    """The test's grid (px): a third of a shadow-map cell as the camera sees it at the median
    depth of what it sees, 2 to 8 px."""
    sample = np.asarray(z_m, dtype=np.float32)[::16, ::16][np.asarray(seen, dtype=bool)[::16, ::16]]
    if sample.size == 0:
        return _STEP
    cell_px = intr.fx * view.cell_m / max(float(np.median(sample)), 1e-3)
    return int(np.clip(cell_px // 3, _STEP, 8))
