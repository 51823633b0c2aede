"""The simulated clock paced by perception (the bridge's ``~lockstep``).

The simulator runs on its own clock. Left to run as fast as it can, it runs ahead of the
trackers on a loaded machine: a frame waits in a queue while sim time passes, reaches the
Master late and counts as lost, and the results depend on the CPU. In lockstep, a tracker has
``processing_s`` of sim time for each frame, as a real one takes some milliseconds; if it has
not said by then that it has processed the frame (``perception/processed``: std_msgs/Header,
the frame's stamp and optical frame), the bridge holds the clock until it does. With
``processing_s`` 0 the clock is held from the frame's publication, as the in-process runner's
pipeline processes each frame in the step that publishes it.

A camera is waited for only once its tracker has answered once (trackers start after the
bridge). One that does not answer within ``timeout_s`` (wall) is no longer waited for until it
answers again: a tracker that died or was stopped slows the clock once, not for ever.
ROS-free; the bridge calls it from its loop and from its subscriber's thread.
"""
from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field


@dataclass
class PacingStats:
    """What the pacer did: waits (count, wall s in all) and the cameras it gave up on."""

    waits: int = 0
    waited_s: float = 0.0
    timeouts: dict = field(default_factory=dict)   # frame id -> times it was given up on


class PerceptionPacer:
    """Holds the loop until every live camera's last published frame is processed."""

    def __init__(self, timeout_s: float, processing_s: float = 0.0) -> None:
        """``timeout_s``: wall s to wait for one camera's frame before leaving it out;
        ``processing_s``: sim s after a frame's publication before the clock waits for it."""
        if not timeout_s > 0.0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
        if not processing_s >= 0.0:
            raise ValueError(f"processing_s must be >= 0, got {processing_s!r}")
        self.timeout_s, self.processing_s = timeout_s, processing_s
        self._cond = threading.Condition()
        self._published: dict[str, float] = {}   # frame id -> the newest stamp published (s)
        self._due: dict[str, float] = {}         # frame id -> when the clock waits for it (sim s)
        self._processed: dict[str, float] = {}   # frame id -> the newest stamp processed (s)
        self._live: set[str] = set()
        self.stats = PacingStats()

    def published(self, frame_id: str, stamp_s: float, now_s: float) -> None:
        """The bridge published, at ``now_s``, a frame of ``frame_id`` captured at ``stamp_s`` (sim s)."""
        with self._cond:
            if stamp_s > self._published.get(frame_id, float("-inf")):
                self._published[frame_id] = stamp_s
                self._due[frame_id] = now_s + self.processing_s

    def processed(self, frame_id: str, stamp_s: float) -> bool:
        """A tracker processed ``frame_id``'s frame of ``stamp_s``; True when the camera (re)joins."""
        with self._cond:
            self._processed[frame_id] = max(stamp_s, self._processed.get(frame_id, stamp_s))
            joined = frame_id not in self._live
            self._live.add(frame_id)
            self._cond.notify_all()
            return joined

    def _behind(self, now_s: float) -> list[str]:
        return sorted(f for f in self._live
                      if self._published.get(f, float("-inf")) > self._processed.get(f, float("-inf")) + 1e-6
                      and self._due[f] <= now_s + 1e-9)

    def stamps(self, frame_id: str) -> tuple[float, float]:
        """(the newest stamp published, the newest processed) of ``frame_id`` (sim s; -inf: none)."""
        with self._cond:
            return self._published.get(frame_id, float("-inf")), self._processed.get(frame_id, float("-inf"))

    def live(self) -> list[str]:
        """The cameras the clock waits for."""
        with self._cond:
            return sorted(self._live)

    def wait(self, now_s: float, is_shutdown=lambda: False) -> list[str]:
        """At sim time ``now_s``: block (wall, ``timeout_s`` at most) until no live camera has a
        frame unprocessed that is due; the cameras given up on (left out until they answer again)."""
        with self._cond:
            behind = self._behind(now_s)
            if not behind:
                return []
            t0 = time.monotonic()
            deadline = t0 + self.timeout_s
            self.stats.waits += 1
            while behind and not is_shutdown():
                left = deadline - time.monotonic()
                if left <= 0.0:
                    break
                self._cond.wait(min(left, 0.1))
                behind = self._behind(now_s)
            self.stats.waited_s += time.monotonic() - t0
            if is_shutdown():
                return []
            for frame_id in behind:
                self._live.discard(frame_id)
                self.stats.timeouts[frame_id] = self.stats.timeouts.get(frame_id, 0) + 1
            return behind
