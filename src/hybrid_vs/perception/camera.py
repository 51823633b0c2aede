"""Pinhole camera geometry, free of pybullet and of the simulator: what a camera_info says.

Pixel (u, v) = (column, row) with pixel centres at integer coordinates, row 0 at the top, as in
``sensor_msgs/CameraInfo``; the optical frame has z forward, x right, y down. Units: px and m.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["PinholeIntrinsics"]


@dataclass(frozen=True)
class PinholeIntrinsics:
    """Pinhole intrinsics: image size and focal lengths / principal point, all in px.

    Pixel (u, v) = (column, row) with pixel centres at integer coordinates (CameraInfo).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"PinholeIntrinsics: bad image size {self.width}x{self.height}")
        if not (self.fx > 0.0 and self.fy > 0.0):
            raise ValueError(f"PinholeIntrinsics: focal lengths must be > 0 (fx={self.fx}, fy={self.fy})")

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_rad: float) -> "PinholeIntrinsics":
        """Square pixels and a centred principal point ((W-1)/2, (H-1)/2) for a horizontal
        field of view ``hfov_rad`` spanning the full image width (outer pixel edges)."""
        if not 0.0 < hfov_rad < math.pi:
            raise ValueError(f"PinholeIntrinsics.from_fov: hfov_rad={hfov_rad} not in (0, pi)")
        f = 0.5 * width / math.tan(0.5 * hfov_rad)
        return cls(int(width), int(height), f, f, 0.5 * (width - 1), 0.5 * (height - 1))

    @property
    def K(self) -> np.ndarray:
        """3x3 camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] (px)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def hfov_rad(self) -> float:
        """Horizontal field of view between the outer pixel edges (rad)."""
        return math.atan((self.cx + 0.5) / self.fx) + math.atan((self.width - 0.5 - self.cx) / self.fx)

    def project(self, points_optical: np.ndarray) -> np.ndarray:
        """Pixel coordinates (..., 2) = (u, v) in px of points (..., 3) in the optical frame (m).

        Points with z <= 0 give NaN.
        """
        p = np.asarray(points_optical, dtype=np.float64)
        if p.shape[-1] != 3:
            raise ValueError(f"project: expected (..., 3) points, got shape {p.shape}")
        z = p[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv_z = np.where(z > 0.0, 1.0 / z, np.nan)
        return np.stack([self.fx * p[..., 0] * inv_z + self.cx,
                         self.fy * p[..., 1] * inv_z + self.cy], axis=-1)

    def backproject(self, u: np.ndarray | float, v: np.ndarray | float,
                    z_m: np.ndarray | float) -> np.ndarray:
        """Points (..., 3) in the optical frame (m) at pixels (u, v) (px) with optical-axis
        depth ``z_m`` (m); the inputs broadcast against each other."""
        u, v, z = np.broadcast_arrays(np.asarray(u, dtype=np.float64),
                                      np.asarray(v, dtype=np.float64),
                                      np.asarray(z_m, dtype=np.float64))
        return np.stack([(u - self.cx) / self.fx * z, (v - self.cy) / self.fy * z, z], axis=-1)

    def ray_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """float32 (H, W) arrays x/z = (u - cx)/fx and y/z = (v - cy)/fy of every pixel's ray."""
        rx = (np.arange(self.width, dtype=np.float64) - self.cx) / self.fx
        ry = (np.arange(self.height, dtype=np.float64) - self.cy) / self.fy
        gx, gy = np.meshgrid(rx, ry)
        return gx.astype(np.float32), gy.astype(np.float32)
