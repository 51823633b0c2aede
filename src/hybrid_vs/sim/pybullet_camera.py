"""pybullet's TinyRenderer as an exact pinhole camera: projection and view matrices, depth buffer
to depth, and :func:`render`.

Pose ``world_T_optical`` (4x4, optical frame: z forward, x right, y down; pixel (u, v) =
(column, row), pixel centres at integer coordinates, row 0 at the top, as in
``sensor_msgs/CameraInfo``).
"""
from __future__ import annotations

from typing import Any, Optional, Sequence

import cv2
import numpy as np
import pybullet

from hybrid_vs.perception.camera import PinholeIntrinsics

# The optical frame (x right, y down, z forward) as seen from the OpenGL camera frame
# (x right, y up, looking along -z): flip y and z.
_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])

# TinyRenderer samples image column u at NDC x = 2u/W - 1 and image row v (0 = top) at
# NDC y = 1 - 2(v + 1)/H (its viewport puts samples on integer positions of a bottom-up raster
# that pybullet flips). These offsets (in px) make pixel (u, v) sample the ray through (u, v)
# of the pinhole model; measured against the depth of a tilted plane (see the unit tests).
_TINY_RENDERER_U_OFFSET_PX = 0.0
_TINY_RENDERER_V_OFFSET_PX = 1.0


def projection_matrix(intr: PinholeIntrinsics, near_m: float, far_m: float) -> list[float]:
    """OpenGL projection matrix (16 floats, column-major) that makes pybullet's TinyRenderer
    render exactly the pinhole image of ``intr`` (principal point included), with clip planes
    at ``near_m`` and ``far_m`` (m, 0 < near < far)."""
    if not 0.0 < near_m < far_m:
        raise ValueError(f"projection_matrix: need 0 < near_m < far_m, got {near_m}, {far_m}")
    w, h = float(intr.width), float(intr.height)
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * intr.fx / w
    m[0, 2] = 1.0 - 2.0 * (intr.cx + _TINY_RENDERER_U_OFFSET_PX) / w
    m[1, 1] = 2.0 * intr.fy / h
    m[1, 2] = 2.0 * (intr.cy + _TINY_RENDERER_V_OFFSET_PX) / h - 1.0
    m[2, 2] = -(far_m + near_m) / (far_m - near_m)
    m[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    m[3, 2] = -1.0
    return m.flatten(order="F").tolist()


def view_matrix(world_T_optical: np.ndarray) -> list[float]:
    """OpenGL view matrix (16 floats, column-major): world -> camera frame of the OpenGL camera
    (x right, y up, looking along -z) that coincides with the optical frame of the pose
    ``world_T_optical`` (4x4, m)."""
    t = np.asarray(world_T_optical, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"view_matrix: expected a 4x4 pose, got shape {t.shape}")
    world_T_gl = t @ _OPTICAL_TO_GL
    rot, pos = world_T_gl[:3, :3], world_T_gl[:3, 3]
    gl_T_world = np.eye(4)
    gl_T_world[:3, :3] = rot.T
    gl_T_world[:3, 3] = -rot.T @ pos
    return gl_T_world.flatten(order="F").tolist()


def depth_buffer_to_z(depth_buffer: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Metric depth along the optical axis (float32, m) of an OpenGL depth buffer in [0, 1]
    rendered with clip planes ``near_m``/``far_m``; empty pixels (buffer 1) read ``far_m``."""
    d = np.asarray(depth_buffer, dtype=np.float32)
    denom = np.float32(far_m) - np.float32(far_m - near_m) * d
    return (np.float32(far_m * near_m) / denom).astype(np.float32, copy=False)


def render(client_id: int, intr: PinholeIntrinsics, world_T_optical: np.ndarray,
           near_m: float, far_m: float, need_segmentation: bool, *,
           light_direction: Optional[Sequence[float]] = None,
           ) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """Render the pinhole image of ``intr`` from pose ``world_T_optical`` with TinyRenderer.

    Args:
        client_id: pybullet physics client.
        intr: intrinsics (px).
        world_T_optical: 4x4 pose of the optical frame in the world (m).
        near_m, far_m: clip planes (m); pixels that see nothing read ``far_m`` in ``z_m``.
        need_segmentation: return the segmentation image (else None).
        light_direction: world-frame vector from the scene towards the light (pybullet's
            ``lightDirection``); None keeps pybullet's default light and all its default shading.

    Returns:
        ``(bgr, z_m, seg)``: uint8 (H, W, 3) colour image, float32 (H, W) depth along the optical
        axis (m), and int32 (H, W) pybullet segmentation ids (-1 = background) or None.

    TinyRenderer draws the segmentation buffer whether or not it is asked for:
    ``ER_NO_SEGMENTATION_MASK`` is passed when it is not needed but saves no measurable time
    (it only matters for the OpenGL renderer).
    """
    kwargs: dict[str, Any] = {
        "renderer": pybullet.ER_TINY_RENDERER,
        "flags": 0 if need_segmentation else pybullet.ER_NO_SEGMENTATION_MASK,
        "physicsClientId": client_id,
    }
    if light_direction is not None:
        kwargs["lightDirection"] = [float(x) for x in light_direction]
    _, _, rgba, depth, seg = pybullet.getCameraImage(
        intr.width, intr.height, view_matrix(world_T_optical),
        projection_matrix(intr, near_m, far_m), **kwargs)
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)
    bgr = cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR)
    z_m = depth_buffer_to_z(np.asarray(depth).reshape(intr.height, intr.width), near_m, far_m)
    seg_out = None
    if need_segmentation:
        seg_out = np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width)
    return bgr, z_m, seg_out


