"""Target prediction: a Kalman filter per source, to aim where the target is now.

An estimate is stamped when its frame was captured and reaches the servo a latency later (the
stereo's ~0.1 s, the Kinects' and the fusion's); a target that moves has gone on meanwhile. The
filter keeps position and velocity (m, m/s, world) from the stamped estimates of one source
(``etoh`` or ``einh``) and predicts the position at any later time, so the latency it
compensates is what each estimate's stamp says, measured, not a set figure.

The motion model (``model``) is one of:

- ``constant_velocity``: position and velocity, a white-noise acceleration of ``accel_std_mps2``
  (the issue's filter);
- ``constant_acceleration``: position, velocity and acceleration, a white-noise jerk of
  ``jerk_std_mps3``, the acceleration starting at 0 with a spread of ``accel_std_mps2``. A
  target that turns (a hand carrying it round a bend) keeps accelerating toward the bend's centre;
  a constant velocity then runs outward of it by the acceleration times the time since the
  estimate (the velocity, ~0.15-0.25 s old by the time it is used) and the prediction by half
  the acceleration times its square. The velocity and the position are both predicted for the
  time asked (:meth:`TargetFilter.moving_velocity`, :meth:`TargetFilter.predict`).

The measurement noise is ``measurement_std_m`` per axis. An estimate farther than
``gate_sigma`` standard deviations from the prediction is an outlier and left out (the
stereo's false matches on a glossy highlight), unless ``max_rejections`` in a row were: then the
target has moved, and the filter restarts at the estimate (at rest), as it does after a gap of
``reset_after_s`` or for an estimate stamped before the last one. Predictions are made at most
``max_horizon_s`` ahead of the last estimate.

Whether the target moves is judged apart, on a line fitted to the estimates of the last
``rest_window_s``: the filter's own velocity is too noisy for it (at 10 Hz and 4 mm of scatter,
a few cm/s), and a servo that takes noise for motion chases it. Slower than ``rest_speed_mps``
on that line, the target rests (:meth:`TargetFilter.moving_velocity`), and the
prediction is the mean of that window's estimates.

ROS-free. Units: m, s.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import numpy as np

from hybrid_vs.config import ConfigError, checked_fields, choice_of, float_in, load_config


def _count(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= 100:
        raise ConfigError(f"{name}: expected an integer in [0, 100], got {value!r}")
    return value


MODELS = ("constant_velocity", "constant_acceleration")


@dataclass(frozen=True)
class PredictorParams:
    """config/velocity_servo.yaml ``prediction`` (see the module docstring)."""

    model: str = "constant_velocity"
    accel_std_mps2: float = 1.0
    jerk_std_mps3: float = 1.0
    measurement_std_m: float = 0.004
    gate_sigma: float = 6.0
    reset_after_s: float = 0.5
    max_horizon_s: float = 0.3
    rest_speed_mps: float = 0.03
    rest_window_s: float = 0.6
    max_rejections: int = 3

    @classmethod
    def from_dict(cls, spec: Mapping[str, Any], where: str = "velocity_servo.prediction") -> "PredictorParams":
        """From a mapping; ConfigError naming a bad value."""
        return cls(**checked_fields(spec, {
            "model": choice_of(MODELS), "accel_std_mps2": float_in(1e-4, 100.0),
            "jerk_std_mps3": float_in(1e-4, 1e3), "measurement_std_m": float_in(1e-5, 1.0),
            "gate_sigma": float_in(1.0, 1e3), "reset_after_s": float_in(1e-3, 60.0),
            "max_horizon_s": float_in(0.0, 5.0), "rest_speed_mps": float_in(0.0, 10.0),
            "rest_window_s": float_in(0.05, 10.0),
            "max_rejections": _count}, where))


def prediction_params() -> PredictorParams:
    """config/velocity_servo.yaml ``prediction`` (ConfigError naming a bad value)."""
    return PredictorParams.from_dict(load_config("velocity_servo").get("prediction", {}))


class TargetFilter:
    """One source's filter (see the module docstring). State: position (m), velocity (m/s) and,
    for ``constant_acceleration``, acceleration (m/s^2), each [x, y, z] in world."""

    def __init__(self, params: PredictorParams) -> None:
        self.params = params
        self._order = 3 if params.model == "constant_acceleration" else 2   # state blocks of 3
        self.x: Optional[np.ndarray] = None      # state
        self.P = np.zeros((3 * self._order,) * 2)
        self.stamp_s = -math.inf                 # of the last estimate taken (s)
        self.restarts = 0                        # how often it restarted (diagnostics)
        self.rejected = 0                        # outliers left out (diagnostics)
        self._rejections_in_row = 0
        self._recent: deque = deque()           # (stamp s, position m) of the last rest_window_s

    def _restart(self, stamp_s: float, position: np.ndarray) -> None:
        p = self.params
        self.x = np.concatenate([position, np.zeros(3 * (self._order - 1))])
        spreads = [p.measurement_std_m, 0.5, p.accel_std_mps2][:self._order]
        self.P = np.diag(np.repeat(np.square(spreads), 3))
        self.stamp_s = stamp_s
        self.restarts += 1
        self._rejections_in_row = 0
        self._recent.clear()
        self._recent.append((stamp_s, position.copy()))

    def _propagated(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The state and its covariance ``dt`` (s) after the last estimate: F and Q of a white
        acceleration (constant velocity) or a white jerk (constant acceleration), per axis."""
        assert self.x is not None
        if self._order == 2:
            f = np.array([[1.0, dt], [0.0, 1.0]])
            q = self.params.accel_std_mps2 ** 2 * np.array([[dt ** 4 / 4.0, dt ** 3 / 2.0],
                                                             [dt ** 3 / 2.0, dt ** 2]])
        else:
            f = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
            q = self.params.jerk_std_mps3 ** 2 * np.array([[dt ** 5 / 20.0, dt ** 4 / 8.0, dt ** 3 / 6.0],
                                                            [dt ** 4 / 8.0, dt ** 3 / 3.0, dt ** 2 / 2.0],
                                                            [dt ** 3 / 6.0, dt ** 2 / 2.0, dt]])
        F, Q = np.kron(f, np.eye(3)), np.kron(q, np.eye(3))
        return F @ self.x, F @ self.P @ F.T + Q

    def update(self, stamp_s: float, position_world: np.ndarray) -> str:
        """Take an estimate (m, world) stamped ``stamp_s`` (s); what became of it: 'fused',
        'rejected' (an outlier) or 'restarted' (the filter starts again from it)."""
        z = np.asarray(position_world, dtype=float)
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise ValueError(f"TargetFilter.update: expected 3 finite numbers, got {z!r}")
        dt = float(stamp_s) - self.stamp_s
        if self.x is None or dt < 0.0 or dt > self.params.reset_after_s:
            self._restart(float(stamp_s), z)
            return "restarted"
        x, P = self._propagated(dt)
        S = P[:3, :3] + self.params.measurement_std_m ** 2 * np.eye(3)
        innovation = z - x[:3]
        if float(innovation @ np.linalg.solve(S, innovation)) > self.params.gate_sigma ** 2:
            if self._rejections_in_row >= self.params.max_rejections:
                self._restart(float(stamp_s), z)
                return "restarted"
            self._rejections_in_row += 1
            self.rejected += 1
            return "rejected"
        K = P[:, :3] @ np.linalg.inv(S)
        self.x = x + K @ innovation
        self.P = P - K @ P[:3, :]
        self.stamp_s = float(stamp_s)
        self._rejections_in_row = 0
        self._recent.append((self.stamp_s, z.copy()))
        while self._recent and self._recent[0][0] < self.stamp_s - self.params.rest_window_s:
            self._recent.popleft()
        return "fused"

    @property
    def velocity(self) -> np.ndarray:
        """The estimated velocity (m/s, world) at the last estimate; zeros before the first."""
        return np.zeros(3) if self.x is None else self.x[3:6].copy()

    def _horizon(self, t_s: Optional[float]) -> float:
        """How far (s) past the last estimate ``t_s`` is, in [0, ``max_horizon_s``] (0 for None)."""
        if t_s is None:
            return 0.0
        return min(max(0.0, float(t_s) - self.stamp_s), self.params.max_horizon_s)

    def moving_velocity(self, t_s: Optional[float] = None) -> Optional[np.ndarray]:
        """The filter's velocity (m/s, world) at ``t_s`` (s; None: at the last estimate; the
        constant-acceleration model's changes by its acceleration meanwhile, as :meth:`predict`)
        when the target moves: faster than ``rest_speed_mps`` on the line through the last
        ``rest_window_s`` of estimates; else None (at rest, too few estimates, or none yet)."""
        if self.x is None or len(self._recent) < 3:
            return None
        t = np.array([r[0] for r in self._recent])
        z = np.array([r[1] for r in self._recent])
        dt = t - t.mean()
        slope = (dt @ (z - z.mean(axis=0))) / float(dt @ dt)
        if float(np.linalg.norm(slope)) <= self.params.rest_speed_mps:
            return None
        velocity = self.x[3:6].copy()
        if self._order == 3:
            velocity += self._horizon(t_s) * self.x[6:9]
        return velocity

    @property
    def last_estimate(self) -> Optional[np.ndarray]:
        """The last estimate taken (m, world), as measured, not propagated; None before one."""
        return self._recent[-1][1].copy() if self._recent else None

    def rest_position(self) -> Optional[np.ndarray]:
        """For a target at rest (see :meth:`moving_velocity`), the mean (m, world) of the last
        ``rest_window_s`` of estimates; None when it moves, or before the first estimate."""
        if self.x is None or not self._recent or self.moving_velocity() is not None:
            return None
        return np.mean([r[1] for r in self._recent], axis=0)

    def predict(self, t_s: float) -> Optional[np.ndarray]:
        """The position (m, world) at ``t_s`` (s), at most ``max_horizon_s`` past the last
        estimate, for a target that moves; for one at rest, the mean of the last
        ``rest_window_s`` of estimates; None before the first estimate."""
        if self.x is None:
            return None
        velocity = self.moving_velocity()
        if velocity is None:
            # at rest: the mean of the window, smoother than the filter, whose process noise is a
            # moving hand's; and extrapolating the velocity's noise would only add to it
            return np.mean([r[1] for r in self._recent], axis=0) if self._recent else self.x[:3].copy()
        dt = self._horizon(t_s)
        position = self.x[:3] + dt * velocity
        if self._order == 3:
            position += 0.5 * dt * dt * self.x[6:9]
        return position
