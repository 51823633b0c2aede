"""The wrist sensor's own tool in its images: the pixels a tracker leaves out (a self-filter).

The stereo sensor and the tool are both fixed to the flange, so the tool covers the same pixels
of the sensor's images in every frame. A block matcher spreads the disparity of the nearer
surface up to half its correlation window across a depth edge (foreground fattening): next to
the tool, the target's pixels take the tool's nearer depth. Near contact the tool lies in front
of the target, and the fattened pixels pull the target's centre toward the camera (the straw
stopped 1-3 mm short of the mouth on dev build 3).

:class:`SelfFilter` draws the tool's silhouette, a cylinder along tool0's z from the flange
(config/workcell.yaml ``tools``), into the image from the hand-eye calibration's
``tool0_T_optical`` and widens it by the margin (half of the correlation window, px). A tracker
takes those pixels out of the target's mask. Pixels: x right, y down; frames: m.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import cv2
import numpy as np

from hybrid_vs.config import ConfigError, as_float

__all__ = ["ToolShape", "SelfFilter", "tool_shape", "wrist_self_filter"]

AXIS_STEP_M = 0.002   # the silhouette's discs along the axis, this far apart (m)
MIN_DEPTH_M = 0.01    # the axis nearer than this to the camera (or behind it) is not drawn (m)


@dataclass(frozen=True)
class ToolShape:
    """A straight tool: a cylinder of ``radius_m`` along tool0's z from the flange to ``length_m`` (m)."""

    length_m: float
    radius_m: float

    def __post_init__(self) -> None:
        as_float(self.length_m, "ToolShape.length_m", 1e-3, 2.0)
        as_float(self.radius_m, "ToolShape.radius_m", 1e-4, 0.1)


def tool_shape(tools_cfg: Mapping[str, Any], name: str) -> Optional[ToolShape]:
    """The shape of tool ``name`` from config/workcell.yaml's ``tools``: a cylinder for a tool
    with ``length`` and ``radius`` (touch, pointer, straw); None for one without a radius (the
    gripper, not filtered). ConfigError for an unknown tool."""
    if name not in tools_cfg or not isinstance(tools_cfg[name], Mapping):
        known = ", ".join(k for k, v in tools_cfg.items() if isinstance(v, Mapping))
        raise ConfigError(f"tool {name!r} is not one of {known}")
    spec = tools_cfg[name]
    if "radius" not in spec:
        return None
    return ToolShape(as_float(spec["length"], f"tools.{name}.length", 1e-3, 2.0),
                     as_float(spec["radius"], f"tools.{name}.radius", 1e-4, 0.1))


@dataclass
class SelfFilter:
    """The pixels of the tool ``shape`` in a camera at ``tool0_T_optical`` (4x4, m; the hand-eye
    calibration's), widened by ``margin_px`` (px). :meth:`mask` gives them for an image's
    intrinsics, computed once per set of intrinsics."""

    tool0_T_optical: np.ndarray
    shape: ToolShape
    margin_px: int
    _cache: dict = field(default_factory=dict, init=False, repr=False)

    def __post_init__(self) -> None:
        pose = np.asarray(self.tool0_T_optical, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ConfigError(f"SelfFilter.tool0_T_optical: expected a finite 4x4 pose, got shape {pose.shape}")
        if isinstance(self.margin_px, bool) or not isinstance(self.margin_px, (int, np.integer)) or self.margin_px < 0:
            raise ConfigError(f"SelfFilter.margin_px: expected an integer >= 0, got {self.margin_px!r}")
        self.tool0_T_optical = pose
        rotation, translation = pose[:3, :3], pose[:3, 3]
        # the tool's axis in the optical frame: optical_T_tool0 applied to (0, 0, z)
        steps = max(2, int(np.ceil(self.shape.length_m / AXIS_STEP_M)) + 1)
        z = np.linspace(0.0, self.shape.length_m, steps)
        axis_tool0 = np.stack([np.zeros_like(z), np.zeros_like(z), z], axis=1)
        self._axis_optical = (axis_tool0 - translation) @ rotation

    def mask(self, width: int, height: int, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
        """(height, width) bool: True where the tool, widened by the margin, covers the image."""
        key = (int(width), int(height), float(fx), float(fy), float(cx), float(cy))
        cached = self._cache.get(key)
        if cached is not None:
            return cached
        canvas = np.zeros((key[1], key[0]), dtype=np.uint8)
        for x, y, z in self._axis_optical:
            if z < MIN_DEPTH_M:
                continue
            u, v = fx * x / z + cx, fy * y / z + cy
            radius = max(fx, fy) * self.shape.radius_m / z + self.margin_px
            if not (-radius <= u <= key[0] + radius and -radius <= v <= key[1] + radius):
                continue
            cv2.circle(canvas, (int(round(u)), int(round(v))), int(np.ceil(radius)), 1, thickness=-1)
        out = canvas.astype(bool)
        out.setflags(write=False)
        self._cache[key] = out
        return out


def wrist_self_filter(workcell_cfg: Mapping[str, Any], tool: str,
                      tool0_T_optical: np.ndarray) -> Optional[SelfFilter]:
    """The wrist stereo's self-filter for ``tool`` from config/workcell.yaml (its ``tools`` and
    the stereo's ``correlation_window_px``, half of which is the margin) and the hand-eye
    calibration's ``tool0_T_optical``; None for a tool without a cylinder's shape."""
    shape = tool_shape(workcell_cfg["tools"], tool)
    if shape is None:
        return None
    window = workcell_cfg["stereo"].get("correlation_window_px")
    if isinstance(window, bool) or not isinstance(window, int) or window < 1 or window % 2 == 0:
        raise ConfigError(f"workcell.stereo.correlation_window_px: expected an odd integer >= 1, got {window!r}")
    return SelfFilter(tool0_T_optical, shape, window // 2)
