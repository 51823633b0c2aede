"""The Kinects' extrinsics refined online from the eye-in-hand sensor.

While the Master is in EinH the stereo sees the target several times more accurately than the
Kinects do. :class:`KinectRefiner` pairs each Kinect's sighting (its optical frame, depth
corrected) with the stereo's estimate interpolated at the sighting's stamp, and every
``update_period_s`` moves each Kinect's ``world_T_optical`` toward the pose that brings its
sightings onto the stereo's:

- a pair is dropped while the target moves faster than ``max_speed_mps`` (stamp errors), when
  the stereo has no estimate on both sides of its stamp within ``max_stereo_gap_s``, and when
  the two disagree by more than ``max_disagreement_m`` (a wrong blob);
- the step is a robust (Huber) least-squares fit of a small rotation about the pairs' centroid
  and a translation, with the calibration's pose as its prior (``prior_*``: the calibration's
  uncertainty), so that a right pose stays where it is and noise does not add up;
- no frame moves by more than ``max_*_per_min`` per minute of stamps (where its pairs are, and
  in rotation).

It never writes a file by itself; :meth:`KinectRefiner.refined` gives the calibration with the
refined frames, for a node's service or a runner to write. ROS-free. Units: m, rad, s.
"""
from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np
from scipy.spatial.transform import Rotation

from hybrid_vs.calibration.io import CalibratedFrame, Calibration
from hybrid_vs.config import ConfigError, as_bool, checked_fields, float_in, load_config

__all__ = ["RefinerParams", "KinectRefiner", "KinectRefinement", "REJECTIONS"]

REJECTIONS = ("no_stereo", "fast", "disagree")
HUBER_SIGMAS = 2.0       # residuals beyond this many sigma_pair_m get Huber weights
IRLS_ITERATIONS = 3


def _count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"{name}: expected a positive integer, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class RefinerParams:
    """config/refinement.yaml (its comments say what each is)."""

    enabled: bool = False
    max_stereo_gap_s: float = 0.1
    max_speed_mps: float = 0.05
    max_disagreement_m: float = 0.05
    min_pairs: int = 50
    window_pairs: int = 400
    update_period_s: float = 5.0
    sigma_pair_m: float = 0.005
    prior_translation_m: float = 0.01
    prior_rotation_rad: float = 0.005
    max_translation_m_per_min: float = 0.006
    max_rotation_rad_per_min: float = 0.003

    @classmethod
    def from_dict(cls, spec: Optional[Mapping[str, Any]], where: str = "refinement") -> "RefinerParams":
        positive = float_in(1e-9, math.inf)
        params = cls(**checked_fields(spec or {}, {
            "enabled": as_bool, "max_stereo_gap_s": positive, "max_speed_mps": positive,
            "max_disagreement_m": positive, "min_pairs": _count, "window_pairs": _count,
            "update_period_s": positive, "sigma_pair_m": positive, "prior_translation_m": positive,
            "prior_rotation_rad": positive, "max_translation_m_per_min": float_in(0.0, math.inf),
            "max_rotation_rad_per_min": float_in(0.0, math.inf)}, where))
        if params.window_pairs < params.min_pairs:
            raise ConfigError(f"{where}.window_pairs: {params.window_pairs} < min_pairs {params.min_pairs}")
        return params

    @classmethod
    def from_config(cls) -> "RefinerParams":
        return cls.from_dict(load_config("refinement"), "config/refinement.yaml")


@dataclass
class KinectRefinement:
    """What the refiner did to one Kinect: pairs held, refinements applied, the optical centre's
    move and the rotation since the start (m, rad), the last step (m at the pairs' centroid, rad),
    its pairs' rms before / after that step (m) and the pairs dropped by reason."""

    pairs: int = 0
    updates: int = 0
    moved_m: float = 0.0
    turned_rad: float = 0.0
    last_step_m: float = 0.0
    last_step_rad: float = 0.0
    rms_before_m: float = float("nan")
    rms_after_m: float = float("nan")
    rejected: dict = field(default_factory=lambda: {r: 0 for r in REJECTIONS})


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class KinectRefiner:
    """Refine each Kinect's ``world_T_optical`` from pairs with the stereo (see the module)."""

    def __init__(self, world_T_optical: Mapping[str, np.ndarray], params: RefinerParams = RefinerParams()) -> None:
        self.params = params
        self.world_T_optical = {n: np.array(T, dtype=np.float64) for n, T in world_T_optical.items()}
        self._initial = {n: T.copy() for n, T in self.world_T_optical.items()}
        self._stereo: deque[tuple[float, np.ndarray]] = deque(maxlen=64)
        self._waiting: deque[tuple[str, float, np.ndarray]] = deque(maxlen=256)
        self._pairs: dict[str, deque[tuple[np.ndarray, np.ndarray]]] = {
            n: deque(maxlen=params.window_pairs) for n in self.world_T_optical}
        self.state = {n: KinectRefinement() for n in self.world_T_optical}
        self._last_update: Optional[float] = None

    # -- input ------------------------------------------------------------------------------
    def stereo(self, stamp_s: float, position_world: np.ndarray) -> None:
        """An EinH estimate (world, m) taken while the Master is in EinH."""
        if self._stereo and stamp_s <= self._stereo[-1][0]:
            return
        self._stereo.append((float(stamp_s), np.asarray(position_world, dtype=np.float64).reshape(3)))
        still: deque[tuple[str, float, np.ndarray]] = deque(maxlen=self._waiting.maxlen)
        for item in self._waiting:
            if item[1] <= stamp_s:
                self._pair(*item)
            elif stamp_s - item[1] < self.params.max_stereo_gap_s:
                still.append(item)
        self._waiting = still

    def kinect(self, name: str, stamp_s: float, position_optical: np.ndarray) -> None:
        """A Kinect's sighting in its optical frame (m, depth corrected) at ``stamp_s``."""
        if name not in self._pairs:
            raise KeyError(f"KinectRefiner: unknown camera {name!r} (known: {', '.join(self._pairs)})")
        item = (name, float(stamp_s), np.asarray(position_optical, dtype=np.float64).reshape(3))
        if self._stereo and self._stereo[-1][0] >= stamp_s:
            self._pair(*item)
        elif self._stereo:
            self._waiting.append(item)

    def _pair(self, name: str, stamp: float, p_opt: np.ndarray) -> None:
        p = self.params
        rejected = self.state[name].rejected
        stamps = np.array([s for s, _ in self._stereo])
        k = int(np.searchsorted(stamps, stamp))
        if k == 0 or k >= len(stamps) or stamps[k] - stamps[k - 1] > p.max_stereo_gap_s:
            rejected["no_stereo"] += 1
            return
        (t0, a), (t1, b) = self._stereo[k - 1], self._stereo[k]
        if float(np.linalg.norm(b - a)) / (t1 - t0) > p.max_speed_mps:
            rejected["fast"] += 1
            return
        s_world = a + (b - a) * (stamp - t0) / (t1 - t0)
        T = self.world_T_optical[name]
        if float(np.linalg.norm(T[:3, :3] @ p_opt + T[:3, 3] - s_world)) > p.max_disagreement_m:
            rejected["disagree"] += 1
            return
        self._pairs[name].append((p_opt, s_world))
        self.state[name].pairs = len(self._pairs[name])

    # -- refinement ----------------------------------------------------------------------------
    def update(self, now_s: float) -> list[str]:
        """Refine every Kinect with enough pairs, at most every ``update_period_s``; returns the
        names whose pose changed."""
        if self._last_update is None:
            self._last_update = now_s
            return []
        elapsed = now_s - self._last_update
        if elapsed < self.params.update_period_s:
            return []
        self._last_update = now_s
        changed = []
        for name, pairs in self._pairs.items():
            if len(pairs) >= self.params.min_pairs and self._refine(name, elapsed):
                changed.append(name)
        return changed

    def _refine(self, name: str, elapsed_s: float) -> bool:
        p = self.params
        T = self.world_T_optical[name]
        opt = np.array([a for a, _ in self._pairs[name]])
        target = np.array([b for _, b in self._pairs[name]])
        q = opt @ T[:3, :3].T + T[:3, 3]
        centre = q.mean(axis=0)
        r0 = q - target
        # r(x) ~ r0 + omega x (q - c) + t = r0 - [q - c]x omega + t, for x = (omega, t)
        jac = np.zeros((len(q), 3, 6))
        jac[:, :, :3] = -np.array([_skew(v) for v in q - centre])
        jac[:, :, 3:] = np.eye(3)
        # the prior holds the pose near the calibration's (not the last step's, so that noise does
        # not accumulate): x0 is the step that would take it back there
        back = self._initial[name] @ np.linalg.inv(T)
        x0 = np.concatenate([Rotation.from_matrix(back[:3, :3]).as_rotvec(),
                             back[:3, 3] - centre + back[:3, :3] @ centre])
        prior = np.diag([1.0 / p.prior_rotation_rad ** 2] * 3 + [1.0 / p.prior_translation_m ** 2] * 3)
        x = np.zeros(6)
        for _ in range(IRLS_ITERATIONS):
            r = r0 + np.einsum("nij,j->ni", jac, x)
            norm = np.linalg.norm(r, axis=1)
            limit = HUBER_SIGMAS * p.sigma_pair_m
            w = np.where(norm <= limit, 1.0, limit / np.maximum(norm, 1e-12)) / p.sigma_pair_m ** 2
            a = np.einsum("n,nij,nik->jk", w, jac, jac) + prior
            g = np.einsum("n,nij,ni->j", w, jac, r0)
            x = np.linalg.solve(a, prior @ x0 - g)
        # the rate limits, per minute of stamps
        max_rot = p.max_rotation_rad_per_min * elapsed_s / 60.0
        max_trans = p.max_translation_m_per_min * elapsed_s / 60.0
        rot, trans = x[:3], x[3:]
        scale = min(1.0, max_rot / max(float(np.linalg.norm(rot)), 1e-15),
                    max_trans / max(float(np.linalg.norm(trans)), 1e-15))
        rot, trans = rot * scale, trans * scale
        if not (np.linalg.norm(rot) > 0.0 or np.linalg.norm(trans) > 0.0):
            return False
        delta = np.eye(4)
        delta[:3, :3] = Rotation.from_rotvec(rot).as_matrix()
        delta[:3, 3] = centre - delta[:3, :3] @ centre + trans
        self.world_T_optical[name] = delta @ T
        new_q = opt @ self.world_T_optical[name][:3, :3].T + self.world_T_optical[name][:3, 3]
        st = self.state[name]
        st.updates += 1
        st.last_step_m = float(np.linalg.norm(trans))   # at the pairs' centroid
        st.last_step_rad = float(np.linalg.norm(rot))
        st.rms_before_m = float(np.sqrt(np.mean(np.sum(r0 * r0, axis=1))))
        st.rms_after_m = float(np.sqrt(np.mean(np.sum((new_q - target) ** 2, axis=1))))
        initial = self._initial[name]
        st.moved_m = float(np.linalg.norm(self.world_T_optical[name][:3, 3] - initial[:3, 3]))
        st.turned_rad = float(Rotation.from_matrix(initial[:3, :3].T @ self.world_T_optical[name][:3, :3])
                              .magnitude())
        return True

    # -- output -----------------------------------------------------------------------------
    def refined(self, calibration: Calibration, frame_of: Mapping[str, str]) -> Calibration:
        """``calibration`` with each Kinect's frame (``frame_of[name]``, its child frame in
        world) replaced by the refined pose; source 'refined online'."""
        frames = []
        for f in calibration.frames:
            name = next((n for n, child in frame_of.items() if child == f.child), None)
            if name is None or name not in self.world_T_optical or f.parent != "world":
                frames.append(f)
            else:
                frames.append(CalibratedFrame(f.parent, f.child, self.world_T_optical[name].copy(), f.residual_m))
        return dataclasses.replace(calibration, source=f"{calibration.source}, refined online", frames=frames)
