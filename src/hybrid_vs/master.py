"""The Master's switching between the EtoH and the EinH sensor, as a pure state machine (the
paper's "Proposed Approach"):

- it starts in EtoH;
- it switches to EinH when the stereo tracker sees the target and the target is inside the EinH
  view frustum by more than the hysteresis margin (5 cm), or inside it at all without a break
  for ``inside_dwell_s`` (the hysteresis keeps a target at the frustum's edge from toggling the
  mode; a servo whose goal itself lies within the margin, 3 cm off a ball near the stereo's
  near face, would otherwise rest there in EtoH for good);
- it switches back to EtoH at once (no hysteresis) when the target leaves the frustum or the
  stereo tracker loses it (occlusion, or a detection older than ``einh_max_age_s``);
- in kinect_only mode it stays in EtoH;
- with no fresh estimate from either sensor for longer than ``no_target_timeout_s`` it reports
  that there is no target, and the replanner holds the arm;
- it picks the Kinects that perceive the target well (:func:`select_etoh_cameras`) for fusion.

No ROS here: the Master node feeds it estimates and publishes what it decides.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional, Sequence

import numpy as np

from hybrid_vs.config import checked_fields, choice_of, float_in

ETOH = "EtoH"
EINH = "EinH"
MODES = ("hybrid", "kinect_only")


@dataclass(frozen=True)
class MasterParams:
    """Switching parameters: margin (m) and ages/timeouts (s)."""

    mode: str = "hybrid"
    hysteresis_m: float = 0.05
    einh_max_age_s: float = 0.35
    etoh_max_age_s: float = 0.6
    no_target_timeout_s: float = 2.0
    camera_agree_m: float = 0.08
    inside_dwell_s: float = 0.0      # 0: the margin only (the paper's rule)

    @classmethod
    def from_dict(cls, spec: Mapping, where: str = "master") -> "MasterParams":
        seconds_or_metres = float_in(0.0, 60.0)
        return cls(**checked_fields(spec, {"mode": choice_of(MODES), "hysteresis_m": seconds_or_metres,
                                           "einh_max_age_s": seconds_or_metres, "etoh_max_age_s": seconds_or_metres,
                                           "no_target_timeout_s": seconds_or_metres,
                                           "camera_agree_m": seconds_or_metres,
                                           "inside_dwell_s": seconds_or_metres}, where))


@dataclass
class Sighting:
    """An estimate (m, world) stamped in sim s; for the EinH one also its signed distance (m)
    inside the EinH frustum (positive inside)."""

    stamp_s: float
    position_world: np.ndarray
    frustum_distance_m: Optional[float] = None


@dataclass
class Decision:
    """What the Master says at a time: the mode, the selected estimate (None when there is
    none), whether the target is lost (hold the arm), and why the mode is what it is."""

    mode: str
    target: Optional[Sighting]
    target_lost: bool
    reason: str
    switched: bool


class MasterStateMachine:
    """Feed :meth:`etoh` and :meth:`einh` sightings, call :meth:`decide` with the time."""

    def __init__(self, params: MasterParams = MasterParams()) -> None:
        self.params = params
        self.mode = ETOH
        self.switches = 0
        self._etoh: Optional[Sighting] = None
        self._einh: Optional[Sighting] = None
        self._started_s: Optional[float] = None
        self._inside_since_s: Optional[float] = None   # the stereo's target inside the frustum since (s)

    def etoh(self, sighting: Sighting) -> None:
        """A fused EtoH estimate."""
        if self._etoh is None or sighting.stamp_s >= self._etoh.stamp_s:
            self._etoh = sighting

    def einh(self, sighting: Sighting) -> None:
        """A stereo estimate, with its signed distance inside the EinH frustum."""
        if self._einh is None or sighting.stamp_s >= self._einh.stamp_s:
            self._einh = sighting

    def _fresh(self, sighting: Optional[Sighting], now_s: float, max_age_s: float) -> bool:
        return sighting is not None and now_s - sighting.stamp_s <= max_age_s

    def decide(self, now_s: float) -> Decision:
        """The mode and the selected target at ``now_s`` (sim s)."""
        p = self.params
        einh_fresh = self._fresh(self._einh, now_s, p.einh_max_age_s)
        distance = self._einh.frustum_distance_m if einh_fresh and self._einh is not None else None
        previous = self.mode
        if distance is None or distance <= 0.0:
            self._inside_since_s = None
        elif self._inside_since_s is None:
            self._inside_since_s = now_s
        dwelt = p.inside_dwell_s > 0.0 and self._inside_since_s is not None \
            and now_s - self._inside_since_s >= p.inside_dwell_s
        if p.mode == "kinect_only":
            self.mode, reason = ETOH, "kinect_only mode"
        elif self.mode == ETOH:
            if distance is not None and distance > p.hysteresis_m:
                self.mode, reason = EINH, f"target {distance:.3f} m inside the EinH frustum"
            elif distance is not None and dwelt:
                self.mode, reason = EINH, (f"target {distance:.3f} m inside the EinH frustum for "
                                           f"{p.inside_dwell_s:.1f} s")
            else:
                reason = "stereo does not see the target" if distance is None else \
                    f"target {distance:.3f} m inside the frustum, margin {p.hysteresis_m:.3f} m"
        else:
            if distance is None:
                self.mode, reason = ETOH, "stereo lost the target"
            elif distance < 0.0:
                self.mode, reason = ETOH, "target left the EinH frustum"
            else:
                reason = "target in the EinH frustum"
        switched = self.mode != previous
        self.switches += int(switched)
        if self.mode == EINH:
            target = self._einh
        else:
            target = self._etoh if self._fresh(self._etoh, now_s, p.etoh_max_age_s) else None
        if self._started_s is None:
            self._started_s = now_s
        # Without any estimate yet, the timeout runs from the first decision.
        newest = max((s.stamp_s for s in (self._etoh, self._einh) if s is not None), default=self._started_s)
        lost = now_s - newest > p.no_target_timeout_s
        return Decision(self.mode, target, lost, reason, switched)


def select_etoh_cameras(latest: Mapping[str, Sighting], now_s: float, params: MasterParams,
                        cameras: Sequence[str]) -> tuple[str, ...]:
    """The Kinects that perceive the target well, for fusion: those with an estimate no older
    than ``etoh_max_age_s`` that lies within ``camera_agree_m`` (m) of the median of those
    estimates. All ``cameras`` when fewer than two qualify (fusion then uses what it has)."""
    fresh = {cam: s.position_world for cam, s in latest.items()
             if cam in cameras and now_s - s.stamp_s <= params.etoh_max_age_s}
    if len(fresh) < 2:
        return tuple(cameras)
    median = np.median(np.array(list(fresh.values())), axis=0)
    good = tuple(cam for cam in cameras if cam in fresh
                 and float(np.linalg.norm(fresh[cam] - median)) <= params.camera_agree_m)
    return good if len(good) >= 2 else tuple(cameras)
