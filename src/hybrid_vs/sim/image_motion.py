"""A moving body in a colour image: where the colour camera saw it, not where the depth camera did.

A Kinect's colour is not captured with its depth (the two are not triggered together) and is
exposed for a while: the colour of a body that moves is displaced by its image motion over the
capture offset and smeared over the exposure. :func:`move_body_colour` does both to the body's
pixels (from a segmentation image), on the body's bounding box only; the pixels it uncovers show
the background. Pure numpy/OpenCV; units px, s, m.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from hybrid_vs.perception.camera import PinholeIntrinsics

_MASK_BITS = 0xFFFFFF   # pybullet's segmentation: body id in the low 24 bits
_FLOW_STEP_S = 0.01     # the time step of the finite-difference projection (s)


def image_flow(intr: PinholeIntrinsics, world_T_optical: np.ndarray, position_world: np.ndarray,
               velocity_world: np.ndarray) -> np.ndarray:
    """The image velocity (px/s, (u, v)) of a point at ``position_world`` (m) moving at
    ``velocity_world`` (m/s); zeros if it is behind the camera."""
    optical_T_world = np.linalg.inv(np.asarray(world_T_optical, dtype=float))
    p0 = optical_T_world[:3, :3] @ np.asarray(position_world, dtype=float) + optical_T_world[:3, 3]
    p1 = p0 + optical_T_world[:3, :3] @ (np.asarray(velocity_world, dtype=float) * _FLOW_STEP_S)
    if p0[2] <= 1e-3 or p1[2] <= 1e-3:
        return np.zeros(2)
    uv0 = np.array([intr.fx * p0[0] / p0[2], intr.fy * p0[1] / p0[2]])
    uv1 = np.array([intr.fx * p1[0] / p1[2], intr.fy * p1[1] / p1[2]])
    return (uv1 - uv0) / _FLOW_STEP_S


def _motion_kernel(shift_px: np.ndarray, smear_px: np.ndarray) -> np.ndarray:
    """A correlation kernel that moves content by ``shift_px`` and averages it along
    ``smear_px`` (the segment from shift - smear/2 to shift + smear/2), normalised."""
    reach = int(math.ceil(np.abs(shift_px).max() + 0.5 * np.abs(smear_px).max())) + 1
    size = 2 * reach + 1
    kernel = np.zeros((size, size), np.float32)
    samples = max(2, int(math.ceil(float(np.linalg.norm(smear_px)) * 2)) + 1)
    for s in np.linspace(-0.5, 0.5, samples):
        # content at x moves to x + d: the correlation kernel samples the input at x - d
        d = -(shift_px + s * smear_px)
        x, y = reach + d[0], reach + d[1]
        x0, y0 = int(math.floor(x)), int(math.floor(y))
        fx, fy = x - x0, y - y0
        for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
            if 0 <= y0 + dy < size and 0 <= x0 + dx < size:
                kernel[y0 + dy, x0 + dx] += w
    return kernel / kernel.sum()


def move_body_colour(bgr: np.ndarray, seg: np.ndarray, body: int, flow_px_s: np.ndarray, offset_s: float,
                     exposure_s: float, background: np.ndarray | None = None) -> np.ndarray:
    """``bgr`` (uint8 (H, W, 3)) with body ``body``'s pixels (``seg``, pybullet segmentation)
    displaced by ``flow_px_s * offset_s`` and smeared over ``flow_px_s * exposure_s``. Uncovered
    pixels show ``background`` (default: the image itself). A new array; ``bgr`` itself when the
    body is not in view or does not move."""
    shift = np.asarray(flow_px_s, dtype=float) * float(offset_s)
    smear = np.asarray(flow_px_s, dtype=float) * float(exposure_s)
    if np.abs(shift).max() < 0.05 and np.abs(smear).max() < 0.05:
        return bgr
    mask = ((seg & _MASK_BITS) == body) & (seg >= 0)
    x, y, w, h = cv2.boundingRect(mask.astype(np.uint8))
    if w == 0:
        return bgr
    kernel = _motion_kernel(shift, smear)
    pad = kernel.shape[0] // 2 + 1
    H, W = mask.shape
    x0, y0, x1, y1 = max(0, x - pad), max(0, y - pad), min(W, x + w + pad), min(H, y + h + pad)
    box = (slice(y0, y1), slice(x0, x1))
    m = mask[box].astype(np.float32)
    col = bgr[box].astype(np.float32)
    alpha = cv2.filter2D(m, -1, kernel, borderType=cv2.BORDER_CONSTANT)
    moved = cv2.filter2D(col * m[..., None], -1, kernel, borderType=cv2.BORDER_CONSTANT)
    moved /= np.maximum(alpha, 1e-6)[..., None]
    behind = (background if background is not None else bgr)[box].astype(np.float32)
    base = np.where(m[..., None] > 0, behind, col)
    a = alpha[..., None]
    out = bgr.copy()
    out[box] = np.clip(np.rint(base * (1.0 - a) + moved * a), 0, 255).astype(np.uint8)
    return out


_MAX_BLUR_SAMPLES = 12   # a smear longer than this many px is sampled this many times


def camera_flow(intr: PinholeIntrinsics, z_m: np.ndarray, linear_optical: np.ndarray,
                angular_optical: np.ndarray,
                bodies: tuple[tuple[np.ndarray, np.ndarray], ...] = ()) -> np.ndarray:
    """The image velocity (px/s, (H, W, 2) float32, (u, v)) of every pixel of a camera moving at
    ``linear_optical`` (m/s) and ``angular_optical`` (rad/s), both in its optical frame, over the
    depth image ``z_m`` (m, > 0). ``bodies``: (mask (H, W) bool, velocity m/s in the optical frame)
    of what moves in the world, whose pixels add their own motion."""
    z = np.maximum(np.asarray(z_m, dtype=np.float32), np.float32(1e-3))
    h, w = z.shape
    rx = ((np.arange(w, dtype=np.float32) - np.float32(intr.cx)) / np.float32(intr.fx))[None, :]
    ry = ((np.arange(h, dtype=np.float32) - np.float32(intr.cy)) / np.float32(intr.fy))[:, None]
    v = np.asarray(linear_optical, dtype=np.float32)
    om = np.asarray(angular_optical, dtype=np.float32)
    # a fixed point P = z (rx, ry, 1) moves by -v - omega x P in the camera's frame
    px_dot = -v[0] - z * (om[1] - om[2] * ry)
    py_dot = -v[1] - z * (om[2] * rx - om[0])
    pz_dot = -v[2] - z * (om[0] * ry - om[1] * rx)
    for mask, velocity in bodies:
        vb = np.asarray(velocity, dtype=np.float32)
        px_dot = px_dot + np.where(mask, vb[0], np.float32(0.0))
        py_dot = py_dot + np.where(mask, vb[1], np.float32(0.0))
        pz_dot = pz_dot + np.where(mask, vb[2], np.float32(0.0))
    flow = np.empty((h, w, 2), np.float32)
    flow[..., 0] = np.float32(intr.fx) * (px_dot - rx * pz_dot) / z
    flow[..., 1] = np.float32(intr.fy) * (py_dot - ry * pz_dot) / z
    return flow


def blur_along_flow(bgr: np.ndarray, flow_px_s: np.ndarray, exposure_s: float) -> np.ndarray:
    """``bgr`` (uint8 (H, W, 3)) integrated over an exposure of ``exposure_s`` centred on its
    instant: each pixel averages the image along its own smear ``flow * exposure`` (px), sampled
    at least once a pixel up to :data:`_MAX_BLUR_SAMPLES`. ``bgr`` itself when nothing smears by
    half a pixel."""
    smear = np.asarray(flow_px_s, dtype=np.float32) * np.float32(exposure_s)
    longest = float(np.sqrt((smear ** 2).sum(axis=-1)).max()) if smear.size else 0.0
    if longest < 0.5:
        return bgr
    samples = min(_MAX_BLUR_SAMPLES, int(math.ceil(longest)) + 1)
    h, w = bgr.shape[:2]
    gx = np.arange(w, dtype=np.float32)[None, :].repeat(h, axis=0)
    gy = np.arange(h, dtype=np.float32)[:, None].repeat(w, axis=1)
    acc = np.zeros(bgr.shape, np.float32)
    for s in np.linspace(-0.5, 0.5, samples, dtype=np.float32):
        acc += cv2.remap(bgr, gx - s * smear[..., 0], gy - s * smear[..., 1], cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_REPLICATE)
    return np.clip(acc / samples + 0.5, 0, 255).astype(np.uint8)
