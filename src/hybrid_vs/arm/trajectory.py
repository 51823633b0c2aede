"""The arm's controller model, shared by the simulated controller and the safety node: the
trajectory, the limits, the checks every command passes, the splice and the rest-to-rest segment.

Safety policy (the same for every command, whoever sent it): a command that breaks a limit is
**refused whole** and the arm carries on with what it was doing. Checked: joint names and sizes,
finite values, increasing times, joint position limits, joint velocity limits (given and implied
by the points), joint acceleration limits (given, and implied by the spline between points), the
TCP speed limit, and the tip path against the workcell bounds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional, Sequence

import numpy as np

from hybrid_vs.config import as_float, load_config
from hybrid_vs.kinematics import URModel, load_ur_model
from hybrid_vs.types import Rows, Vector

TipFunction = Callable[[np.ndarray], np.ndarray]  # q (6,) -> tip position in world (3,), m
TipsFunction = Callable[[np.ndarray], np.ndarray]  # qs (N, 6) -> tip positions in world (N, 3), m


@dataclass(frozen=True)
class ArmLimits:
    """Joint limits (rad, rad/s, rad/s^2), the tip's bounds in world (m) and the TCP speed limit."""

    joint_names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    bounds_lower: np.ndarray
    bounds_upper: np.ndarray
    tcp_speed_limit: float  # m/s

    @classmethod
    def from_config(cls, tcp_speed_limit: Optional[float] = None, ur_model: Optional[URModel] = None,
                    bounds: Optional[dict] = None) -> "ArmLimits":
        """The UR10's limits (config/ur10.yaml, or ``ur_model``), the workcell bounds
        (config/workcell.yaml, or ``bounds``) and ``tcp_speed_limit`` (m/s; default
        :func:`default_tcp_speed_limit`)."""
        if tcp_speed_limit is None:
            tcp_speed_limit = default_tcp_speed_limit()
        ur = load_ur_model() if ur_model is None else ur_model
        bounds = load_config("workcell")["bounds"] if bounds is None else bounds
        return cls(joint_names=tuple(ur.joint_names), lower=np.asarray(ur.lower), upper=np.asarray(ur.upper),
                   velocity=np.asarray(ur.velocity_limit), acceleration=np.asarray(ur.acceleration_limit),
                   bounds_lower=np.asarray(bounds["lower"], dtype=float),
                   bounds_upper=np.asarray(bounds["upper"], dtype=float), tcp_speed_limit=float(tcp_speed_limit))

    def within_bounds(self, tip_world: np.ndarray, margin: float = 0.0) -> bool:
        """True when the tip position (m) is inside the workcell bounds (less ``margin``)."""
        return bool(np.all(tip_world >= self.bounds_lower + margin) and np.all(tip_world <= self.bounds_upper - margin))


def default_tcp_speed_limit() -> float:
    """The cell's TCP speed limit (m/s), config/workcell.yaml ``tcp_speed_limit_mps``."""
    return as_float(load_config("workcell")["tcp_speed_limit_mps"], "workcell.tcp_speed_limit_mps", 0.01, 2.0)


@dataclass(frozen=True)
class ValidationTolerances:
    """Slack of the checks: numbers of the UR driver's order, not of the limits themselves."""

    position_rad: float = 1e-6        # beyond a position limit
    rate_fraction: float = 0.02       # beyond a velocity/acceleration/TCP limit (2 %)
    start_jump_rad: float = 0.01      # first point at t=0 away from the current position
    path_sample_s: float = 0.02       # the tip path is checked every 20 ms
    bounds_m: float = 1e-3            # the tip may touch the bounds by 1 mm


@dataclass
class Trajectory:
    """A joint trajectory in the arm's joint order: times (N,) s from ``start_time``, positions
    (N, 6) rad, optional velocities (N, 6) rad/s and accelerations (N, 6) rad/s^2."""

    times: np.ndarray
    positions: np.ndarray
    velocities: Optional[np.ndarray] = None
    accelerations: Optional[np.ndarray] = None
    start_time: float = 0.0

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def sample(self, t_rel: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) at ``t_rel`` s after the start: quintic with accelerations, cubic with velocities,
        linear with positions only; held at the ends."""
        times = self.times
        if t_rel <= times[0]:
            return self.positions[0].copy(), np.zeros_like(self.positions[0]) if self.velocities is None \
                else self.velocities[0].copy()
        if t_rel >= times[-1]:
            end_v = np.zeros_like(self.positions[-1])
            return self.positions[-1].copy(), end_v
        i = int(np.searchsorted(times, t_rel, side="right")) - 1
        t0, t1 = times[i], times[i + 1]
        h = t1 - t0
        s = (t_rel - t0) / h
        p0, p1 = self.positions[i], self.positions[i + 1]
        if self.velocities is None:
            return p0 + s * (p1 - p0), (p1 - p0) / h
        v0, v1 = self.velocities[i] * h, self.velocities[i + 1] * h
        if self.accelerations is None:
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
            q = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
            qd = (d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1) / h
            return q, qd
        a0, a1 = self.accelerations[i] * h * h, self.accelerations[i + 1] * h * h
        coeffs = _quintic_coefficients(p0, v0, a0, p1, v1, a1)
        powers = np.array([1.0, s, s**2, s**3, s**4, s**5])
        dpowers = np.array([0.0, 1.0, 2 * s, 3 * s**2, 4 * s**3, 5 * s**4])
        return powers @ coeffs, (dpowers @ coeffs) / h

    def sample_many(self, ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(qs (M, 6), qds (M, 6)) at each of ``ts`` (M,) s after the start, in one pass: the same
        values as :meth:`sample` at each time."""
        ts = np.asarray(ts, dtype=float)
        times, pos = self.times, self.positions
        n_joints = pos.shape[1]
        qs = np.empty((len(ts), n_joints))
        qds = np.zeros((len(ts), n_joints))
        before, after = ts <= times[0], ts >= times[-1]
        inside = ~(before | after)
        qs[before] = pos[0]
        if self.velocities is not None:
            qds[before] = self.velocities[0]
        qs[after] = pos[-1]
        if not np.any(inside):
            return qs, qds
        t = ts[inside]
        i = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 2)
        h = (times[i + 1] - times[i])[:, None]
        s = (t - times[i])[:, None] / h
        p0, p1 = pos[i], pos[i + 1]
        if self.velocities is None:
            qs[inside], qds[inside] = p0 + s * (p1 - p0), (p1 - p0) / h
            return qs, qds
        v0, v1 = self.velocities[i] * h, self.velocities[i + 1] * h
        if self.accelerations is None:
            h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
            d00, d10, d01, d11 = 6 * s**2 - 6 * s, 3 * s**2 - 4 * s + 1, -6 * s**2 + 6 * s, 3 * s**2 - 2 * s
            qs[inside] = h00 * p0 + h10 * v0 + h01 * p1 + h11 * v1
            qds[inside] = (d00 * p0 + d10 * v0 + d01 * p1 + d11 * v1) / h
            return qs, qds
        a0, a1 = self.accelerations[i] * h * h, self.accelerations[i + 1] * h * h
        c = _quintic_coefficients(p0, v0, a0, p1, v1, a1)          # (6, M, n_joints)
        qs[inside] = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
        qds[inside] = (c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))) / h
        return qs, qds


def _quintic_coefficients(p0, v0, a0, p1, v1, a1) -> np.ndarray:
    """(6, ...) coefficients of the quintic on s in [0, 1] with the given end states (scaled by
    h); the end states are (n,) arrays, or (M, n) for M segments at once."""
    c0, c1, c2 = p0, v0, a0 / 2.0
    c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
    c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
    c5 = 6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
    return np.stack([c0, c1, c2, c3, c4, c5])


def rest_to_rest(q_start: np.ndarray, q_goal: np.ndarray, limits: ArmLimits, tip_of: TipFunction,
                 fraction: float, max_tip_speed: Optional[float] = None, samples: int = 41) -> Trajectory:
    """A cubic joint trajectory from rest at ``q_start`` to rest at ``q_goal`` (rad), as short as
    keeps its peaks within ``fraction`` of the joint velocity and acceleration limits and of the
    TCP speed limit (and under ``max_tip_speed``, m/s, if given).

    A rest-to-rest cubic peaks at 1.5 dq/T in velocity and 6 dq/T^2 in acceleration; the tip's
    peak speed is sampled along the path and scales as 1/T."""
    q_start = np.asarray(q_start, dtype=float)
    q_goal = np.asarray(q_goal, dtype=float)
    dq = np.abs(q_goal - q_start)
    duration = max(0.2, float(np.max(1.5 * dq / (fraction * limits.velocity))),
                   float(np.sqrt(np.max(6.0 * dq / (fraction * limits.acceleration)))))
    traj = Trajectory(np.array([0.0, duration]), np.vstack([q_start, q_goal]), velocities=np.zeros((2, len(dq))))
    ts = np.linspace(0.0, duration, samples)
    tips = np.array([tip_of(traj.sample(t)[0]) for t in ts])
    peak = float(np.max(np.linalg.norm(np.diff(tips, axis=0), axis=1))) / (ts[1] - ts[0])
    tip_limit = fraction * limits.tcp_speed_limit
    if max_tip_speed is not None:
        tip_limit = min(tip_limit, max_tip_speed)
    if peak > tip_limit:
        traj.times = np.array([0.0, duration * peak / tip_limit])
    return traj


class CommandRefused(ValueError):
    """A command was refused whole; the message says why."""


def trajectory_from_points(joint_names: Sequence[str], point_names: Sequence[str],
                           positions: Rows, times: Vector,
                           velocities: Rows | None = None,
                           accelerations: Rows | None = None) -> Trajectory:
    """Reorder a trajectory given in ``point_names`` order into ``joint_names`` order.

    Raises CommandRefused for unknown, missing or repeated names, ragged points, non-finite
    values and times that do not increase.
    """
    names = list(point_names)
    if len(set(names)) != len(names):
        raise CommandRefused(f"repeated joint names {names}")
    unknown = sorted(set(names) - set(joint_names))
    missing = sorted(set(joint_names) - set(names))
    if unknown or missing:
        raise CommandRefused(f"joint names: unknown {unknown}, missing {missing}")
    order = [names.index(n) for n in joint_names]
    if len(positions) == 0:
        raise CommandRefused("trajectory has no points")
    if len(times) != len(positions):
        raise CommandRefused(f"{len(times)} times for {len(positions)} points")

    def table(rows, what: str) -> np.ndarray | None:
        if rows is None:
            return None
        if len(rows) != len(positions):
            raise CommandRefused(f"{what}: {len(rows)} rows for {len(positions)} points")
        for k, row in enumerate(rows):
            if len(row) != len(names):
                raise CommandRefused(f"point {k}: {len(row)} {what} for {len(names)} joints")
        arr = np.asarray(rows, dtype=float)[:, order]
        if not np.all(np.isfinite(arr)):
            raise CommandRefused(f"{what}: non-finite value")
        return arr

    pos = table(positions, "positions")
    vel = table(velocities, "velocities")
    acc = table(accelerations, "accelerations")
    if acc is not None and vel is None:
        raise CommandRefused("accelerations given without velocities")
    t = np.asarray(times, dtype=float)
    if not np.all(np.isfinite(t)) or t[0] < 0.0 or np.any(np.diff(t) <= 0.0):
        raise CommandRefused(f"time_from_start must be finite, >= 0 and strictly increasing, got {t.tolist()}")
    assert pos is not None   # positions are always given
    return Trajectory(times=t, positions=pos, velocities=vel, accelerations=acc)


def splice(traj: Trajectory, q_now: np.ndarray, qd_now: np.ndarray, tol: ValidationTolerances) -> Trajectory:
    """Start ``traj`` at the current state: prepend (q_now, qd_now) at t = 0 unless its first
    point is already there (CommandRefused if a first point at t = 0 is elsewhere)."""
    if traj.times[0] <= 0.0:
        jump = float(np.max(np.abs(traj.positions[0] - q_now)))
        if jump > tol.start_jump_rad:
            raise CommandRefused(f"first point at t=0 is {jump:.4f} rad from the current position")
        return traj
    times = np.concatenate([[0.0], traj.times])
    pos = np.vstack([q_now, traj.positions])
    vel = None if traj.velocities is None else np.vstack([qd_now, traj.velocities])
    acc = None if traj.accelerations is None else np.vstack([np.zeros_like(q_now), traj.accelerations])
    return Trajectory(times=times, positions=pos, velocities=vel, accelerations=acc, start_time=traj.start_time)


def check_trajectory(traj: Trajectory, limits: ArmLimits, tip_of: TipFunction,
                     tol: ValidationTolerances = ValidationTolerances(),
                     tips_of: Optional[TipsFunction] = None) -> None:
    """Raise CommandRefused naming the first limit ``traj`` breaks (see the module docstring).
    The path is sampled in one pass; ``tips_of``, when given, maps all its samples to tip
    positions at once (else ``tip_of`` is called per sample)."""
    pos = traj.positions
    low_bad = pos < limits.lower - tol.position_rad
    high_bad = pos > limits.upper + tol.position_rad
    if np.any(low_bad | high_bad):
        k, j = np.argwhere(low_bad | high_bad)[0]
        raise CommandRefused(f"point {k}: {limits.joint_names[j]} = {pos[k, j]:.4f} rad is beyond its limits "
                             f"[{limits.lower[j]:.4f}, {limits.upper[j]:.4f}]")
    vmax = limits.velocity * (1.0 + tol.rate_fraction)
    amax = limits.acceleration * (1.0 + tol.rate_fraction)
    if traj.velocities is not None:
        over = np.abs(traj.velocities) > vmax
        if np.any(over):
            k, j = np.argwhere(over)[0]
            raise CommandRefused(f"point {k}: {limits.joint_names[j]} velocity {traj.velocities[k, j]:.3f} rad/s "
                                 f"exceeds {limits.velocity[j]:.3f}")
    if traj.accelerations is not None:
        over = np.abs(traj.accelerations) > amax
        if np.any(over):
            k, j = np.argwhere(over)[0]
            raise CommandRefused(f"point {k}: {limits.joint_names[j]} acceleration {traj.accelerations[k, j]:.3f} "
                                 f"rad/s^2 exceeds {limits.acceleration[j]:.3f}")
    # Sample the trajectory as it will execute: velocities, accelerations, TCP speed and bounds.
    n = max(2, int(np.ceil(traj.duration / tol.path_sample_s)) + 1)
    ts = np.linspace(0.0, traj.duration, n)
    dt = ts[1] - ts[0] if n > 1 else 1.0
    qs, qds = traj.sample_many(ts)
    over = np.abs(qds) > vmax
    if np.any(over):
        k, j = np.argwhere(over)[0]
        raise CommandRefused(f"at t={ts[k]:.3f} s: {limits.joint_names[j]} moves at {qds[k, j]:.3f} rad/s, "
                             f"limit {limits.velocity[j]:.3f}")
    if traj.velocities is not None and n > 2:
        qdds = np.diff(qds, axis=0) / dt
        over = np.abs(qdds) > amax
        if np.any(over):
            k, j = np.argwhere(over)[0]
            raise CommandRefused(f"at t={ts[k]:.3f} s: {limits.joint_names[j]} accelerates at {qdds[k, j]:.3f} "
                                 f"rad/s^2, limit {limits.acceleration[j]:.3f}")
    tips = np.asarray(tips_of(qs)) if tips_of is not None else np.array([tip_of(q) for q in qs])
    outside = np.any((tips < limits.bounds_lower - tol.bounds_m) | (tips > limits.bounds_upper + tol.bounds_m), axis=1)
    if np.any(outside):
        k = int(np.argmax(outside))
        raise CommandRefused(f"at t={ts[k]:.3f} s the tip would be at {np.round(tips[k], 3).tolist()} m, "
                             f"outside the workcell bounds")
    if n > 1:
        speeds = np.linalg.norm(np.diff(tips, axis=0), axis=1) / dt
        k = int(np.argmax(speeds))
        if speeds[k] > limits.tcp_speed_limit * (1.0 + tol.rate_fraction) + 1e-9:
            raise CommandRefused(f"at t={ts[k]:.3f} s the tip would move at {speeds[k]:.3f} m/s, "
                                 f"TCP speed limit {limits.tcp_speed_limit:.3f}")


def check_velocity_command(velocities: Vector, limits: ArmLimits,
                           tol: ValidationTolerances = ValidationTolerances()) -> np.ndarray:
    """The command as an array, or CommandRefused for a wrong size, non-finite or over-limit value."""
    n = len(limits.joint_names)
    if len(velocities) != n:
        raise CommandRefused(f"velocity command has {len(velocities)} values for {n} joints")
    v = np.asarray(velocities, dtype=float)
    if not np.all(np.isfinite(v)):
        raise CommandRefused("velocity command has a non-finite value")
    over = np.abs(v) > limits.velocity * (1.0 + tol.rate_fraction)
    if np.any(over):
        j = int(np.argmax(over))
        raise CommandRefused(f"{limits.joint_names[j]} velocity {v[j]:.3f} rad/s exceeds {limits.velocity[j]:.3f}")
    return v
