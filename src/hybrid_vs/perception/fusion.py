"""The paper's eye-to-hand fusion of the Kinects' target positions (Sec. "Hybrid Object
Tracking"): "Normally the fusion uses only the 3D positions from the two Kinects that are
closest to the target and have it in their field of view. The data from all four Kinects is used
if target detection fails."

:class:`EtohFusion` keeps each camera's latest detection (world frame, m, with its stamp in s)
and, on :meth:`EtohFusion.fuse`:

1. keeps the *fresh* detections (age ``now_s - stamp_s <= max_age_s``) of the allowed cameras;
2. the cameras that *see* the target are those with a fresh detection and, when a field-of-view
   check is given, whose field of view contains the previous fused estimate;
3. if at least two see it: the provisional target is the mean of their detections, and the
   result is the mean of the two of them closest to it (camera position to provisional target,
   ties broken by name): rule ``closest_two``;
4. otherwise: the mean of all fresh detections of the allowed cameras: rule ``all_available``;
5. no fresh detection at all: None.

:meth:`EtohFusion.fuse_new` is what the virtual sensor publishes (the etoh_fusion node and the
in-process pipeline alike): a fused estimate only when a detection newer than the last one it
gave has gone into it, so that a detection of a camera not among the two closest adds no copy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, Optional

import numpy as np

__all__ = ["RULE_CLOSEST_TWO", "RULE_ALL_AVAILABLE", "FusionResult", "FovCheck", "EtohFusion"]

RULE_CLOSEST_TWO = "closest_two"
RULE_ALL_AVAILABLE = "all_available"
_CLOSEST_COUNT = 2   # the paper fuses the two closest Kinects

FovCheck = Callable[[str, np.ndarray], bool]
"""``fov_check(camera, point_world)``: whether ``camera``'s field of view contains the point (m)."""


@dataclass
class FusionResult:
    """A fused target position (3,) (m, world), the cameras averaged (sorted), the rule used
    (``closest_two`` or ``all_available``) and the newest stamp among them (s)."""

    position_world: np.ndarray
    cameras_used: list[str]
    rule: str
    stamp_s: float


def _as_point(value: Iterable[float], what: str) -> np.ndarray:
    p = np.asarray(value, dtype=np.float64).reshape(-1)
    if p.shape != (3,):
        raise ValueError(f"{what}: expected a point (3,), got shape {np.asarray(value).shape}")
    return p


class EtohFusion:
    """The EtoH fusion state: the latest detection of each Kinect and the previous estimate."""

    def __init__(self, camera_positions_world: Mapping[str, Iterable[float]], max_age_s: float) -> None:
        """``camera_positions_world``: each camera's optical centre in the world (m), by name;
        ``max_age_s``: detections older than this (s) relative to ``now_s`` are not used."""
        if not camera_positions_world:
            raise ValueError("EtohFusion: no cameras")
        if not (math.isfinite(max_age_s) and max_age_s >= 0.0):
            raise ValueError(f"EtohFusion: max_age_s must be finite and >= 0, got {max_age_s}")
        self.camera_positions_world: dict[str, np.ndarray] = {}
        for name, pos in camera_positions_world.items():
            p = _as_point(pos, f"EtohFusion: camera {name!r} position")
            if not np.all(np.isfinite(p)):
                raise ValueError(f"EtohFusion: camera {name!r} position {p.tolist()} is not finite")
            self.camera_positions_world[str(name)] = p
        self.max_age_s = float(max_age_s)
        self._latest: dict[str, tuple[float, np.ndarray]] = {}
        self.previous: Optional[FusionResult] = None
        self._last_new_stamp = -math.inf    # the stamp of the last estimate fuse_new gave (s)
        """The last result of :meth:`fuse` (None before the first, or after :meth:`reset`)."""

    @property
    def camera_positions(self) -> dict[str, np.ndarray]:
        """Alias of :attr:`camera_positions_world` (m, world)."""
        return self.camera_positions_world

    def _check_camera(self, camera: str) -> None:
        if camera not in self.camera_positions_world:
            raise ValueError(f"EtohFusion: unknown camera {camera!r} "
                             f"(known: {', '.join(sorted(self.camera_positions_world))})")

    def update(self, camera: str, stamp_s: float, position_world: Iterable[float]) -> bool:
        """Record ``camera``'s detection at ``stamp_s`` (s) at ``position_world`` (3,) (m).

        A non-finite position or stamp is ignored (never stored; the camera's previous detection
        stays until it is stale). Returns whether it was stored. Unknown cameras raise ValueError.
        """
        self._check_camera(camera)
        p = _as_point(position_world, f"EtohFusion.update({camera!r})")
        stamp = float(stamp_s)
        if not (np.all(np.isfinite(p)) and math.isfinite(stamp)):
            return False
        self._latest[camera] = (stamp, p.copy())
        return True

    def clear(self, camera: str) -> None:
        """Forget ``camera``'s detection (e.g. its tracker reported no detection)."""
        self._check_camera(camera)
        self._latest.pop(camera, None)

    def reset(self) -> None:
        """Forget every detection and the previous estimate."""
        self._latest.clear()
        self.previous = None
        self._last_new_stamp = -math.inf

    def fuse_new(self, now_s: float, allowed: Optional[Iterable[str]] = None,
                 fov_check: Optional[FovCheck] = None) -> Optional[FusionResult]:
        """:meth:`fuse`, or None when its result holds no detection newer (by stamp) than the
        last one this returned: nothing new to publish."""
        result = self.fuse(now_s, allowed, fov_check)
        if result is None or result.stamp_s <= self._last_new_stamp:
            return None
        self._last_new_stamp = result.stamp_s
        return result

    def fresh(self, now_s: float, allowed: Optional[Iterable[str]] = None) -> dict[str, tuple[float, np.ndarray]]:
        """The detections (stamp s, position m) of the allowed cameras no older than
        ``max_age_s`` at ``now_s`` (s), by camera."""
        names = self.camera_positions_world.keys() if allowed is None else set(allowed)
        return {cam: det for cam, det in self._latest.items()
                if cam in names and now_s - det[0] <= self.max_age_s}

    def fuse(self, now_s: float, allowed: Optional[Iterable[str]] = None,
             fov_check: Optional[FovCheck] = None) -> Optional[FusionResult]:
        """The fused target position at ``now_s`` (s), or None without any fresh detection.

        Args:
            now_s: the current time (s), on the detections' clock.
            allowed: the cameras to use (None = all); names outside the known cameras raise
                ValueError.
            fov_check: optional ``fov_check(camera, point_world) -> bool``; with it (and once a
                previous estimate exists), a camera sees the target only if its field of view
                contains the previous fused estimate.
        """
        if allowed is not None:
            allowed = set(allowed)
            for cam in allowed:
                self._check_camera(cam)
        fresh = self.fresh(now_s, allowed)
        if not fresh:
            return None
        seeing = sorted(fresh)
        if fov_check is not None and self.previous is not None:
            prev = self.previous.position_world
            seeing = [cam for cam in seeing if fov_check(cam, prev.copy())]
        if len(seeing) >= _CLOSEST_COUNT:
            provisional = np.mean([fresh[cam][1] for cam in seeing], axis=0)
            by_distance = sorted(seeing, key=lambda cam: (
                float(np.linalg.norm(self.camera_positions_world[cam] - provisional)), cam))
            used, rule = sorted(by_distance[:_CLOSEST_COUNT]), RULE_CLOSEST_TWO
        else:
            used, rule = sorted(fresh), RULE_ALL_AVAILABLE
        position = np.mean([fresh[cam][1] for cam in used], axis=0)
        result = FusionResult(position, used, rule, max(fresh[cam][0] for cam in used))
        self.previous = result
        return result
