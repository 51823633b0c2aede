"""Colour segmentation in Lab, as the paper does it: threshold, morphological opening and
closing, then the largest connected component.

Profiles (config/targets.yaml) give bounds on OpenCV's 8-bit Lab (L in 0..255 for 0..100,
a and b offset by 128) and the morphology kernel sizes.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import cv2
import numpy as np

from hybrid_vs.config import ConfigError, as_float, as_vector, load_config, reject_unknown

PROFILE_KEYS = {"lab_min", "lab_max", "open_px", "close_px", "min_area_px", "doc"}


@dataclass(frozen=True)
class LabProfile:
    """Lab thresholds (OpenCV 8-bit Lab, inclusive), kernel sizes (px) and the smallest blob (px)."""

    name: str
    lab_min: tuple[int, int, int]
    lab_max: tuple[int, int, int]
    open_px: int = 3
    close_px: int = 5
    min_area_px: int = 20

    @classmethod
    def from_dict(cls, name: str, spec: Mapping) -> "LabProfile":
        where = f"targets.{name}"
        reject_unknown(spec, PROFILE_KEYS, where)
        lo3 = [int(v) for v in as_vector(spec["lab_min"], f"{where}.lab_min", 3)]
        hi3 = [int(v) for v in as_vector(spec["lab_max"], f"{where}.lab_max", 3)]
        lab_min, lab_max = (lo3[0], lo3[1], lo3[2]), (hi3[0], hi3[1], hi3[2])
        if any(lo > hi or lo < 0 or hi > 255 for lo, hi in zip(lab_min, lab_max)):
            raise ConfigError(f"{where}: lab_min {lab_min} / lab_max {lab_max} must be 0 <= min <= max <= 255")
        return cls(name, lab_min, lab_max,
                   int(as_float(spec.get("open_px", 3), f"{where}.open_px", 0, 31)),
                   int(as_float(spec.get("close_px", 5), f"{where}.close_px", 0, 31)),
                   int(as_float(spec.get("min_area_px", 20), f"{where}.min_area_px", 1, 1e6)))


def load_profiles(cfg: Optional[Mapping] = None) -> dict[str, LabProfile]:
    """Every profile of config/targets.yaml, by name."""
    cfg = load_config("targets") if cfg is None else cfg
    return {name: LabProfile.from_dict(name, spec) for name, spec in cfg["profiles"].items()}


@dataclass
class Segmentation:
    """The largest blob: a uint8 mask (255 inside), its area (px) and centroid (u, v) in px."""

    mask: np.ndarray
    area_px: int
    centroid_px: tuple[float, float]
    blobs: int


_KERNELS: dict[int, np.ndarray] = {}


def _kernel(size: int) -> np.ndarray:
    if size not in _KERNELS:
        _KERNELS[size] = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
    return _KERNELS[size]


def threshold_lab(bgr: np.ndarray, profile: LabProfile) -> np.ndarray:
    """uint8 mask (255 = in the profile's Lab box) of a bgr8 image."""
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise ValueError(f"expected a bgr8 image (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}")
    lab = cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB)
    return cv2.inRange(lab, np.array(profile.lab_min, np.uint8), np.array(profile.lab_max, np.uint8))


def segment(bgr: np.ndarray, profile: LabProfile) -> Optional[Segmentation]:
    """The largest connected blob of the profile's colour after opening and closing, or None
    when nothing of at least ``min_area_px`` remains. Raises ValueError for a non-bgr8 image.

    The closing and the connected components run on the bounding box of the opened mask, padded
    by the closing kernel: exact (the closing cannot reach farther than its kernel, and the
    components inside the box are those of the whole image), and about twice as fast for a
    target that covers a small part of the image."""
    mask = threshold_lab(bgr, profile)
    if profile.open_px > 1:
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, _kernel(profile.open_px))
    x, y, w, h = cv2.boundingRect(mask)
    if w == 0 or h == 0:
        return None
    height, width = mask.shape
    pad = profile.close_px + 1
    r0, r1 = max(0, y - pad), min(height, y + h + pad)
    c0, c1 = max(0, x - pad), min(width, x + w + pad)
    sub = mask[r0:r1, c0:c1]
    if profile.close_px > 1:
        sub = cv2.morphologyEx(sub, cv2.MORPH_CLOSE, _kernel(profile.close_px))
    count, labels, stats, centroids = cv2.connectedComponentsWithStats(sub, connectivity=8)
    if count <= 1:
        return None
    best = int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) + 1
    area = int(stats[best, cv2.CC_STAT_AREA])
    if area < profile.min_area_px:
        return None
    blob = np.zeros((height, width), dtype=np.uint8)
    blob[r0:r1, c0:c1][labels == best] = 255
    return Segmentation(blob, area, (float(centroids[best, 0]) + c0, float(centroids[best, 1]) + r0), count - 1)
