"""Small pieces the nodes share: the scenario's target profiles, tf look-ups with a timeout, a
node status for diagnostics and the refusal of malformed input."""
from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Optional

import numpy as np
import rospy
import tf2_ros
from diagnostic_msgs.msg import DiagnosticStatus

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.ros import conversions as conv


def scenario_profile(scenario: str, key: str, override: str = "") -> str:
    """The tracker profile of a scenario (``etoh_profile`` or ``einh_profile``), or ``override``."""
    if override:
        return override
    scenarios = load_config("scenarios")["scenarios"]
    if scenario not in scenarios:
        raise ConfigError(f"~scenario: {scenario!r} is not one of {', '.join(scenarios)}")
    if key not in scenarios[scenario]:
        raise ConfigError(f"scenario {scenario!r} has no {key}")
    return scenarios[scenario][key]


TF_POLL_S = 0.002  # wall s between two looks while waiting for a transform


class TfLookup:
    """world_T_frame at a stamp from tf2, with a bounded wait; None (and a reason) if missing.

    The wait ends after ``timeout_s`` of ROS time or of wall time, whichever comes first: tf2's
    own wait sleeps on ROS time, and would not end while the simulator holds its clock (the
    bridge's lockstep waits for this very frame), though the transform is on its way."""

    def __init__(self, fixed_frame: str = "world") -> None:
        self.fixed_frame = fixed_frame
        self.buffer = tf2_ros.Buffer(cache_time=rospy.Duration(10.0))
        self.listener = tf2_ros.TransformListener(self.buffer)
        self.last_error = ""

    def world_T(self, frame: str, stamp: rospy.Time, timeout_s: float) -> Optional[np.ndarray]:
        ros_deadline, wall_deadline = rospy.get_time() + timeout_s, time.monotonic() + timeout_s
        while not self.buffer.can_transform_core(self.fixed_frame, frame, stamp)[0]:
            if rospy.get_time() >= ros_deadline or time.monotonic() >= wall_deadline or rospy.is_shutdown():
                break
            time.sleep(TF_POLL_S)
        try:
            msg = self.buffer.lookup_transform_core(self.fixed_frame, frame, stamp)
        except (tf2_ros.LookupException, tf2_ros.ConnectivityException, tf2_ros.ExtrapolationException) as err:
            self.last_error = f"{self.fixed_frame} -> {frame} at {stamp.to_sec():.3f}: {err}"
            return None
        return conv.matrix_from_transform(msg)


RATE_WINDOW_S = 5.0  # the rates in diagnostics are over this much (sim) time


@dataclass
class NodeStatus:
    """Counters, rates and the latest problem of a node, for its diagnostics task (thread-safe).
    The keys in ``rated`` also get ``<key>_hz``: how often they were counted over the last
    RATE_WINDOW_S of ROS time."""

    rated: tuple = ()
    counts: dict = field(default_factory=dict)
    problem: str = ""
    latencies_s: list = field(default_factory=list)
    _times: dict = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def count(self, key: str, n: int = 1) -> None:
        with self._lock:
            self.counts[key] = self.counts.get(key, 0) + n
            if key in self.rated:
                self._times.setdefault(key, deque(maxlen=2000)).append(rospy.get_time())

    def rates_hz(self) -> dict:
        """``<key>_hz`` for each rated key, over the last RATE_WINDOW_S (s) of ROS time."""
        now = rospy.get_time()
        with self._lock:
            return {f"{key}_hz": sum(1 for t in self._times.get(key, ()) if now - t <= RATE_WINDOW_S) / RATE_WINDOW_S
                    for key in self.rated}

    def set_problem(self, text: str) -> None:
        with self._lock:
            self.problem = text

    def latency(self, seconds: float, keep: int = 100) -> None:
        with self._lock:
            self.latencies_s.append(seconds)
            del self.latencies_s[:-keep]

    def fill(self, stat, ok_summary: str, warn_if: Optional[str] = None) -> None:
        """Fill a diagnostic_updater status: WARN with the latest problem if any."""
        with self._lock:
            counts, problem, lat = dict(self.counts), self.problem, list(self.latencies_s)
        if problem and (warn_if is None or counts.get(warn_if, 0)):
            stat.summary(DiagnosticStatus.WARN, problem)
        else:
            stat.summary(DiagnosticStatus.OK, ok_summary)
        for key in sorted(counts):
            stat.add(key, str(counts[key]))
        for key, hz in self.rates_hz().items():
            stat.add(key, "%.1f" % hz)
        if lat:
            stat.add("latency_median_ms", "%.1f" % (1000.0 * float(np.median(lat))))
        return stat


REFUSAL_LOG_PERIOD_S = 5.0  # wall s between two log lines about the same topic


class InputRefusals:
    """The refusal of malformed messages by a node. The first refusal on each topic is logged at
    once, then at most one line per topic every ``period_s`` (wall) with the number refused
    meanwhile, so that a flood of bad input is neither silent nor a log storm. Each refusal is
    counted in :attr:`total` and in ``status`` (if given) under ``counter`` (default
    ``refused_input``)."""

    def __init__(self, node: str, status: Optional[NodeStatus] = None,
                 period_s: float = REFUSAL_LOG_PERIOD_S) -> None:
        self.node = node
        self.status = status
        self.period_s = period_s
        self._logged: dict[str, tuple[float, int]] = {}  # topic -> (wall s of its last line, refused since)
        self._lock = threading.Lock()
        self.total = 0

    def refuse(self, topic: str, error: object, counter: str = "refused_input") -> None:
        """Log and count the refusal of a message on ``topic`` because of ``error``."""
        if self.status is not None:
            self.status.count(counter)
            self.status.set_problem(f"{topic}: {error}")
        now = time.monotonic()
        with self._lock:
            self.total += 1
            last, since = self._logged.get(topic, (-np.inf, 0))
            if now - last < self.period_s:
                self._logged[topic] = (last, since + 1)
                return
            self._logged[topic] = (now, 0)
        more = f" ({since} more refused on it in the last {now - last:.0f} s)" if since else ""
        rospy.logwarn(f"{self.node}: refused a message on {topic}: {error}{more}")
