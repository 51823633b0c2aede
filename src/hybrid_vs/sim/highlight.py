"""Surface normals from a depth image, and the specular lobe of a glossy surface under the light.

One geometry for the two sensors that feel a glossy highlight: the stereo's false matches
(:mod:`hybrid_vs.sim.stereo_model`) and the bright spot in a colour image
(:mod:`hybrid_vs.sim.rendering`). Pure numpy/OpenCV; the optical frame (z along the axis),
units m and px.
"""
from __future__ import annotations

from typing import Any, Optional

import cv2
import numpy as np


def surface_normals(z_m: np.ndarray, intr: Any, x0: int = 0, y0: int = 0) -> np.ndarray:
    """Unit outward normals (toward the camera; (H, W, 3), optical frame) of the surface seen in
    the depth patch ``z_m`` (m; non-finite: nothing seen, normal 0) whose top-left pixel is
    (``x0``, ``y0``) of the image of intrinsics ``intr``."""
    zb = np.asarray(z_m, dtype=np.float64).copy()
    zb[~np.isfinite(zb)] = 0.0
    h, w = zb.shape
    rx = ((np.arange(x0, x0 + w) - intr.cx) / intr.fx)[None, :]
    ry = ((np.arange(y0, y0 + h) - intr.cy) / intr.fy)[:, None]
    a = intr.fx * cv2.Sobel(zb, cv2.CV_64F, 1, 0, ksize=3) / 8.0
    b = intr.fy * cv2.Sobel(zb, cv2.CV_64F, 0, 1, ksize=3) / 8.0
    # the point z (rx, ry, 1): its tangents give the normal (a, b, -(a rx + b ry + z))
    n = np.empty((h, w, 3))
    n[..., 0], n[..., 1], n[..., 2] = a, b, -(a * rx + b * ry + zb)
    n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    return n


def specular_lobe(z_m: np.ndarray, mask: np.ndarray, intr: Any, light_optical: np.ndarray,
                  exponent: float) -> Optional[tuple[tuple[slice, slice], np.ndarray]]:
    """The Blinn-Phong lobe ``(n . h)^exponent`` (0..1) over the pixels of ``mask`` (bool or
    uint8 (H, W)) of the depth image ``z_m`` (m), with ``h`` the half vector of the view and the
    unit vector toward the light ``light_optical`` (optical frame). Returns (the mask's bounding
    box as slices, the lobe over that box, 0 outside the mask), or None if the mask covers less
    than 3x3 px."""
    m8 = np.ascontiguousarray(mask).view(np.uint8) if np.asarray(mask).dtype == bool else np.asarray(mask, np.uint8)
    x, y, bw, bh = cv2.boundingRect(m8)
    if bw < 3 or bh < 3:
        return None
    box = (slice(y, y + bh), slice(x, x + bw))
    n = surface_normals(z_m[box], intr, x, y)
    view = np.empty((bh, bw, 3))
    view[..., 0] = -((np.arange(x, x + bw) - intr.cx) / intr.fx)[None, :]
    view[..., 1] = -((np.arange(y, y + bh) - intr.cy) / intr.fy)[:, None]
    view[..., 2] = -1.0
    view /= np.linalg.norm(view, axis=-1, keepdims=True)
    light = np.asarray(light_optical, dtype=float)
    half = view + light / np.linalg.norm(light)
    half /= np.maximum(np.linalg.norm(half, axis=-1, keepdims=True), 1e-12)
    lobe = np.clip(np.sum(n * half, axis=-1), 0.0, 1.0) ** float(exponent)
    return box, np.where(m8[box] > 0, lobe, 0.0)
