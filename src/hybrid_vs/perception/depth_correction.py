"""A depth camera's smooth depth bias, as calibration measures it, and its removal.

A time-of-flight camera reads depth off by a factor that varies smoothly over its image: a
scale error and a radial term that grows toward the corners (the Kinect v2: Lachat et al. 2015,
ISPRS XL-5/W4; Fankhauser et al. 2015). The model here is that factor,
``z_read = z_true (1 + scale + radial (x^2 + y^2))``, with (x, y) = (X/Z, Y/Z) a pixel's
normalised image coordinates, fitted per camera by the calibration
(``hybrid_vs.calibration.bundle``) and undone by the Kinect tracker before back-projection.
It is more than kinect2_calibration's single ``depthShift``: that is a constant offset, this a
map over the image. A point scaled along its ray keeps (x, y), so the correction acts on points.
Units: dimensionless factors; points in m, in the camera's optical frame.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from hybrid_vs.config import ConfigError

__all__ = ["DepthCorrection", "NO_CORRECTION", "corrected_centres"]

# the largest |scale| and |radial| a file may give: 10 % of depth, far beyond any ToF camera's
_MAX_TERM = 0.1


def corrected_centres(centres_optical: np.ndarray, scale: float, radial: float, radius_m: float) -> np.ndarray:
    """(N, 3) sphere centres (m) fitted to their read surfaces, corrected by ``scale`` and
    ``radial`` (unchecked: a fit's trial values): the visible cap lies one radius in front of
    each centre, along its ray, and only it was read."""
    c = np.asarray(centres_optical, dtype=np.float64).reshape(-1, 3)
    ray = c / np.linalg.norm(c, axis=1, keepdims=True)
    factor = 1.0 + scale + radial * (c[:, 0] ** 2 + c[:, 1] ** 2) / (c[:, 2] ** 2)
    return (c - radius_m * ray) / factor[:, None] + radius_m * ray


@dataclass(frozen=True)
class DepthCorrection:
    """``z_read = z_true (1 + scale + radial r^2)``, r^2 = x^2 + y^2 in normalised image
    coordinates (dimensionless). The identity is ``DepthCorrection()``."""

    scale: float = 0.0
    radial: float = 0.0

    def __post_init__(self) -> None:
        for name in ("scale", "radial"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
                raise ConfigError(f"DepthCorrection.{name}: expected a finite number, got {value!r}")
            if abs(value) > _MAX_TERM:
                raise ConfigError(f"DepthCorrection.{name}: {value} is beyond +/-{_MAX_TERM} (10 % of depth)")

    @property
    def is_identity(self) -> bool:
        return self.scale == 0.0 and self.radial == 0.0

    def factor(self, points_optical: np.ndarray) -> np.ndarray:
        """(N,) the read-over-true depth factor along each point's ray ((N, 3), z > 0)."""
        p = np.asarray(points_optical, dtype=np.float64).reshape(-1, 3)
        z2 = p[:, 2] * p[:, 2]
        r2 = (p[:, 0] * p[:, 0] + p[:, 1] * p[:, 1]) / z2
        return 1.0 + self.scale + self.radial * r2

    def apply(self, points_optical: np.ndarray) -> np.ndarray:
        """(N, 3) the points as read, each moved along its ray to its true depth (m)."""
        p = np.asarray(points_optical, dtype=np.float64).reshape(-1, 3)
        if self.is_identity or p.shape[0] == 0:
            return p
        return p / self.factor(p)[:, None]

    def apply_to_centre(self, centre_optical: np.ndarray, radius_m: float) -> np.ndarray:
        """A sphere's centre fitted to its read surface (m), corrected: the visible cap's
        points lie one radius in front of the centre, along its ray, and only they were read."""
        c = np.asarray(centre_optical, dtype=np.float64).reshape(3)
        if self.is_identity:
            return c
        return corrected_centres(c, self.scale, self.radial, radius_m)[0]

    def to_dict(self) -> dict:
        return {"scale": float(self.scale), "radial": float(self.radial)}

    @classmethod
    def from_dict(cls, data: Any, where: str = "depth_correction") -> "DepthCorrection":
        if not isinstance(data, Mapping):
            raise ConfigError(f"{where}: expected a mapping with scale and radial, got {data!r}")
        unknown = set(data) - {"scale", "radial"}
        if unknown:
            raise ConfigError(f"{where}: unknown keys {sorted(unknown)} (expected scale, radial)")
        try:
            return cls(data.get("scale", 0.0), data.get("radial", 0.0))
        except ConfigError as err:
            raise ConfigError(f"{where}: {err}") from None


NO_CORRECTION = DepthCorrection()
