"""The scripted demonstrator: moves the current target through waypoints at a speed, pausing at
each, as the person in the paper's experiments does."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np


def min_jerk(s: float) -> float:
    """Minimum-jerk progress (0..1) at normalised time s in [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@dataclass
class Demonstrator:
    """Target position over time (s): start at ``waypoints[0]``, pause ``pause_s`` there, then move
    to each next waypoint with a minimum-jerk profile whose mean speed is ``speed_mps`` and pause
    again. With ``loop`` it goes back to the first waypoint and starts over; otherwise it stays at
    the last one."""

    waypoints: np.ndarray
    speed_mps: float
    pause_s: float
    loop: bool = False
    _starts: np.ndarray = field(init=False, repr=False)
    _durations: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.waypoints = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        if self.waypoints.shape[1] != 3 or len(self.waypoints) == 0 or not np.all(np.isfinite(self.waypoints)):
            raise ValueError(f"waypoints: expected a non-empty list of finite [x, y, z], got {self.waypoints.tolist()}")
        if not self.speed_mps > 0.0 or self.pause_s < 0.0:
            raise ValueError(f"speed_mps must be > 0 and pause_s >= 0, got {self.speed_mps}, {self.pause_s}")
        legs = self._legs()
        self._durations = np.array([np.linalg.norm(b - a) / self.speed_mps for a, b in legs])
        # Each leg k: pause at its start for pause_s, then travel for durations[k].
        self._starts = np.concatenate([[0.0], np.cumsum(self.pause_s + self._durations)])

    def _legs(self) -> list[tuple[np.ndarray, np.ndarray]]:
        pts = list(self.waypoints)
        if self.loop and len(pts) > 1:
            pts.append(pts[0])
        return list(zip(pts[:-1], pts[1:]))

    @property
    def cycle_s(self) -> float:
        """Time (s) to visit every waypoint once (and return when looping), pauses included."""
        return float(self._starts[-1]) + (0.0 if self.loop else self.pause_s)

    def waypoint_index(self, t: float) -> int:
        """Index of the waypoint the demonstrator is at or moving to at time t (s)."""
        legs = len(self._durations)
        if legs == 0:
            return 0
        t = self._wrap(t)
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        if k >= legs:
            return len(self.waypoints) - 1
        in_pause = t - self._starts[k] < self.pause_s
        return (k if in_pause else k + 1) % len(self.waypoints)

    def pause_window(self, visit: int) -> tuple[float, float]:
        """(start, end) in s of the ``visit``-th pause (0: at the first waypoint; with ``loop``
        counting on through the next cycles). IndexError past the last pause without ``loop``."""
        n = len(self.waypoints)
        if visit < 0 or (not self.loop and visit >= n):
            raise IndexError(f"pause_window: no pause {visit} ({n} waypoints, loop {self.loop})")
        cycle, j = divmod(visit, n) if self.loop and n > 1 else (0, visit)
        start = cycle * float(self._starts[-1]) + float(self._starts[j])
        return start, start + self.pause_s

    def _wrap(self, t: float) -> float:
        if self.loop and self._starts[-1] > 0.0:
            return float(t % self._starts[-1])
        return float(t)

    def position(self, t: float) -> np.ndarray:
        """Target position (m, world) at time t (s)."""
        legs = self._legs()
        if not legs:
            return self.waypoints[0].copy()
        t = self._wrap(max(0.0, t))
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        if k >= len(legs):
            return legs[-1][1].copy()
        a, b = legs[k]
        moving = t - self._starts[k] - self.pause_s
        if moving <= 0.0:
            return a.copy()
        return a + (b - a) * min_jerk(moving / self._durations[k]) if self._durations[k] > 0 else b.copy()


def demonstrator_from_config(spec: dict, waypoints: Sequence[Sequence[float]] | None = None) -> Demonstrator:
    """A Demonstrator from a scenario's ``demonstrator`` section (``waypoints`` overrides its own)."""
    pts = spec["waypoints"] if waypoints is None else waypoints
    return Demonstrator(np.asarray(pts, dtype=float), float(spec["speed"]), float(spec["pause"]),
                        bool(spec.get("loop", False)))


@dataclass
class GatedDemonstrator:
    """The experiments' demonstrator: holds the target at a waypoint until :meth:`release`
    (servoing converged, or the runner's timeout), then carries it to the next waypoint with a
    minimum-jerk profile at a mean speed of ``speed_mps``, and holds it there. After the last
    waypoint it goes back to the first with ``loop``, else it stays there."""

    waypoints: np.ndarray
    speed_mps: float
    loop: bool = False
    index: int = 0
    _leg_start_s: float = field(init=False, default=0.0)
    _from: np.ndarray = field(init=False, repr=False)
    _duration_s: float = field(init=False, default=0.0)

    def __post_init__(self) -> None:
        self.waypoints = np.atleast_2d(np.asarray(self.waypoints, dtype=float))
        if self.waypoints.shape[1] != 3 or len(self.waypoints) == 0 or not np.all(np.isfinite(self.waypoints)):
            raise ValueError(f"waypoints: expected a non-empty list of finite [x, y, z], got {self.waypoints.tolist()}")
        if not self.speed_mps > 0.0:
            raise ValueError(f"speed_mps must be > 0, got {self.speed_mps}")
        self._from = self.waypoints[self.index].copy()

    def release(self, t: float, index: Optional[int] = None, from_offset: Optional[np.ndarray] = None) -> bool:
        """Start the leg to waypoint ``index`` (default: the next) at time t (s); False when at
        the last one (and not looping). ``from_offset`` (m, world): where the target really is,
        off :meth:`position` (a held ball the tip pushed aside): the leg starts there."""
        if index is None and self.index + 1 >= len(self.waypoints) and not self.loop:
            return False
        self._from = self.position(t)
        if from_offset is not None:
            self._from = self._from + np.asarray(from_offset, dtype=float)
        self.index = (self.index + 1) % len(self.waypoints) if index is None else int(index) % len(self.waypoints)
        self._leg_start_s = t
        self._duration_s = float(np.linalg.norm(self.waypoints[self.index] - self._from)) / self.speed_mps
        return True

    def jump_to(self, index: int) -> None:
        """Hold the target at waypoint ``index`` at once (a resumed experiment starts there)."""
        self.index = int(index) % len(self.waypoints)
        self._from = self.waypoints[self.index].copy()
        self._leg_start_s, self._duration_s = 0.0, 0.0

    def arrived(self, t: float) -> bool:
        """True once the target rests at the current waypoint."""
        return t >= self._leg_start_s + self._duration_s

    def arrival_time(self) -> float:
        """When the current leg ends (s)."""
        return self._leg_start_s + self._duration_s

    def waypoint_index(self, t: float) -> int:
        return self.index

    def position(self, t: float) -> np.ndarray:
        """Target position (m, world) at time t (s)."""
        goal = self.waypoints[self.index]
        if self._duration_s <= 0.0 or self.arrived(t):
            return goal.copy()
        return self._from + (goal - self._from) * min_jerk((t - self._leg_start_s) / self._duration_s)


@dataclass
class HandTremor:
    """The offset (m, world) of a hand held still: physiological tremor (a sinusoid of
    ``tremor_amplitude_m`` at ``tremor_hz`` per axis, random phases) plus postural drift (three
    sinusoids per axis with periods ``drift_period_s`` x (1, 1.7, 2.9), random phases, std
    ``drift_sigma_m`` per axis in all). Deterministic for its generator."""

    tremor_amplitude_m: float
    tremor_hz: float
    drift_sigma_m: float
    drift_period_s: float
    phases: np.ndarray   # (4, 3): tremor, then the three drift components, per axis (rad)

    @classmethod
    def from_params(cls, params: dict, rng: np.random.Generator) -> "HandTremor":
        return cls(float(params["tremor_amplitude_m"]), float(params["tremor_hz"]),
                   float(params["drift_sigma_m"]), float(params["drift_period_s"]),
                   rng.uniform(0.0, 2.0 * np.pi, (4, 3)))

    def offset(self, t: float) -> np.ndarray:
        """The hand's offset from where it is held at time ``t`` (s)."""
        out = self.tremor_amplitude_m * np.sin(2.0 * np.pi * self.tremor_hz * t + self.phases[0])
        # three unit sinusoids have a variance of 3/2 together: scale to drift_sigma_m
        amp = self.drift_sigma_m / np.sqrt(1.5)
        for k, factor in enumerate((1.0, 1.7, 2.9)):
            out = out + amp * np.sin(2.0 * np.pi * t / (self.drift_period_s * factor) + self.phases[k + 1])
        return out


PATH_KINDS = ("circle", "figure_eight")
_PATH_SAMPLES = 2048   # points of the arc-length table of a closed path


def _path_points(kind: str, centre: np.ndarray, width_m: float, height_m: float, u: np.ndarray) -> np.ndarray:
    """Points (N, 3) of a closed path in the vertical plane x = centre x, at parameter u in [0, 2 pi):
    a circle (an ellipse of width x height) or a figure eight (Gerono's lemniscate) of that size."""
    if kind == "circle":
        dy, dz = 0.5 * width_m * np.sin(u), 0.5 * height_m * (1.0 - np.cos(u)) - 0.5 * height_m
    else:
        dy, dz = 0.5 * width_m * np.sin(u), 0.5 * height_m * np.sin(2.0 * u)
    return centre + np.stack([np.zeros_like(u), dy, dz], axis=1)


@dataclass
class PathDemonstrator:
    """The target carried without pause along a closed path at a constant speed ``speed_mps``
    (the follow experiment). From ``lead_from_s`` it is carried from ``from_position`` to the
    path's start over ``lead_in_s`` (minimum jerk) and held there; :meth:`start` sends it round
    and round the path from then on. ``waypoints`` is the path's start, as the plots expect of a
    demonstrator."""

    kind: str
    centre: np.ndarray
    width_m: float
    height_m: float
    speed_mps: float
    lead_from_s: float = 0.0
    from_position: Optional[np.ndarray] = None
    lead_in_s: float = 0.0
    start_s: Optional[float] = None   # when it leaves the path's start (None: held there)
    waypoints: np.ndarray = field(init=False)
    _s: np.ndarray = field(init=False, repr=False)
    _u: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in PATH_KINDS:
            raise ValueError(f"path kind {self.kind!r} is not one of {', '.join(PATH_KINDS)}")
        self.centre = np.asarray(self.centre, dtype=float)
        if self.centre.shape != (3,) or not (self.width_m > 0.0 and self.height_m > 0.0 and self.speed_mps > 0.0):
            raise ValueError("a path needs a centre [x, y, z] and a width, height and speed > 0")
        self._u = np.linspace(0.0, 2.0 * np.pi, _PATH_SAMPLES + 1)
        pts = _path_points(self.kind, self.centre, self.width_m, self.height_m, self._u)
        self._s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
        self.waypoints = pts[:1].copy()
        if self.from_position is None:
            self.from_position = pts[0].copy()
        self.from_position = np.asarray(self.from_position, dtype=float)

    @property
    def length_m(self) -> float:
        """One lap's length (m)."""
        return float(self._s[-1])

    @property
    def at_start_s(self) -> float:
        """When the lead-in brings the target to the path's start (s)."""
        return self.lead_from_s + self.lead_in_s

    def start(self, t: float) -> None:
        """Leave the path's start at time ``t`` (s; not before the lead-in is over)."""
        self.start_s = max(float(t), self.at_start_s)

    def position(self, t: float) -> np.ndarray:
        """Target position (m, world) at time t (s)."""
        if t < self.at_start_s:
            s = 1.0 if self.lead_in_s <= 0.0 else (t - self.lead_from_s) / self.lead_in_s
            return self.from_position + (self.waypoints[0] - self.from_position) * min_jerk(s)
        if self.start_s is None or t <= self.start_s:
            return self.waypoints[0].copy()
        arc = (self.speed_mps * (t - self.start_s)) % self.length_m
        u = float(np.interp(arc, self._s, self._u))
        return _path_points(self.kind, self.centre, self.width_m, self.height_m, np.array([u]))[0]
