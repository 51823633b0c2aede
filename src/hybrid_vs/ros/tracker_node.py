"""What the two tracker nodes share: their inputs, checked one by one as they arrive and paired
by stamp through message_filters, the camera_info, and diagnostics that judge the input.

Topic names are relative (the node's namespace; remaps in the launch files). A tracker
subscribes to a colour image and a second image of the same stamp (the Kinect's depth,
the stereo's disparity). Each message is checked on arrival (frame, stamp, encoding, size): a bad
one is refused with a log line naming its topic, and never reaches the pairing. Pairs are made by
message_filters' exact-time synchronizer (both drivers stamp a frame's images alike). A worker
thread processes the newest pair as it comes (a newer pair replaces one still waiting), at most
``~process_rate`` pairs per second of the pairs' stamps (the others are skipped), and then
publishes ``perception/processed`` (std_msgs/Header: the pair's stamp and optical frame), by
which the simulator's clock waits for it (hybrid_vs.sim.pacing). An error inside processing is
logged with its traceback and shuts the node down (the launch files respawn it).

Diagnostics: besides the node's own task, a ``<name> input`` task merges diagnostic_updater's
FrequencyStatus (ERROR at 0 Hz, WARN outside the band of config/diagnostics.yaml), its
TimeStampStatus (the pairs' age on arrival) and a STALE level once no pair came for
``stale_after_s``: a tracker whose camera stops goes ERROR, then STALE; it does not stay OK.
"""
from __future__ import annotations

import threading
import time
import traceback
from typing import Callable, Optional

import message_filters
import rospy
from diagnostic_msgs.msg import DiagnosticStatus
from diagnostic_updater import (
    CompositeDiagnosticTask,
    FrequencyStatus,
    FrequencyStatusParam,
    FunctionDiagnosticTask,
    TimeStampStatus,
    TimeStampStatusParam,
    Updater,
)
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from hybrid_vs.config import as_float, load_config
from hybrid_vs.ros import conversions as conv
from hybrid_vs.ros.common import InputRefusals, NodeStatus, TfLookup

Check = Callable[[object], None]   # raises conv.MessageError for a bad message
SLOW_FRAME_S = 0.25   # wall s: a frame that takes longer to process is logged


class CheckedInput(message_filters.SimpleFilter):
    """A message_filters source that passes on only the messages that ``check`` accepts, and
    refuses the others through ``refusals`` (naming ``topic``)."""

    def __init__(self, topic: str, msg_class: type, check: Check, refusals: InputRefusals) -> None:
        super().__init__()
        self.topic, self.check, self.refusals = rospy.resolve_name(topic), check, refusals
        self.sub = message_filters.Subscriber(topic, msg_class, queue_size=2, buff_size=2 ** 24)
        self.sub.registerCallback(self._on_message)

    def _on_message(self, msg) -> None:
        try:
            self.check(msg)
        except conv.MessageError as err:
            self.refusals.refuse(self.topic, err)
            return
        self.signalMessage(msg)


class InputJudge:
    """The ``<name> input`` diagnostics task: frequency, stamps and staleness of the pairs."""

    def __init__(self, name: str, sensor: str, spec: Optional[dict] = None) -> None:
        spec = load_config("diagnostics") if spec is None else spec
        band = spec["inputs"][sensor]
        lo = as_float(band["min_hz"], f"diagnostics.inputs.{sensor}.min_hz", 0.0)
        hi = as_float(band["max_hz"], f"diagnostics.inputs.{sensor}.max_hz", lo)
        self.stale_after_s = as_float(spec["stale_after_s"], "diagnostics.stale_after_s", 0.0)
        max_age = as_float(spec["max_age_s"], "diagnostics.max_age_s", 0.0)
        self.freq = FrequencyStatus(FrequencyStatusParam({"min": lo, "max": hi}, 0.1, int(spec["window_s"])))
        self.stamps = TimeStampStatus(TimeStampStatusParam(-conv.MAX_STAMP_AHEAD_S, max_age))
        self.task = CompositeDiagnosticTask(f"{name} input")
        self.task.addTask(self.freq)
        self.task.addTask(self.stamps)
        self.task.addTask(FunctionDiagnosticTask("staleness", self._staleness))
        self.last_s: Optional[float] = None
        self._lock = threading.Lock()

    def tick(self, stamp: rospy.Time) -> None:
        """One input pair, stamped ``stamp``, has arrived."""
        self.freq.tick()
        self.stamps.tick(stamp)
        with self._lock:
            self.last_s = rospy.get_time()

    def _staleness(self, stat):
        with self._lock:
            last = self.last_s
        quiet = rospy.get_time() - (last if last is not None else 0.0)
        if last is None or quiet > self.stale_after_s:
            stat.summary(DiagnosticStatus.STALE, f"no input for {quiet:.1f} s" if last is not None else "no input yet")
        else:
            stat.summary(DiagnosticStatus.OK, "")
        return stat


class TrackerNodeBase:
    """Colour + ``second`` (depth or disparity) paired by stamp, the camera_info kept, the newest
    pair handed to :meth:`process` as it comes, ``rate_hz`` at most. Subclasses set the checks and
    process."""

    def __init__(self, name: str, hardware_id: str, sensor: str, frame_id: str, rate_hz: float,
                 color_topic: str, second_topic: str, second_class: type, info_topic: str) -> None:
        self.name, self.frame_id = name, frame_id
        self.lock = threading.Lock()
        self._arrived = threading.Condition(self.lock)
        self.info: Optional[CameraInfo] = None
        self.pending = None            # the newest (colour, second) pair not yet processed
        self.min_period_s = 1.0 / rate_hz
        self._last_stamp_s: Optional[float] = None   # the stamp of the last pair processed (sim s)
        self.status = NodeStatus(rated=("frames", "detections"))
        self.refusals = InputRefusals(name, self.status)
        self.tf = TfLookup()
        self.info_topic = rospy.resolve_name(info_topic)
        self.judge = InputJudge(name, sensor)
        color = CheckedInput(color_topic, Image, self.check_color, self.refusals)
        second = CheckedInput(second_topic, second_class, self.check_second, self.refusals)
        self.sync = message_filters.TimeSynchronizer([color, second], queue_size=5)
        self.sync.registerCallback(self._on_pair)
        rospy.Subscriber(info_topic, CameraInfo, self._on_info, queue_size=5)
        self.processed_pub = rospy.Publisher("perception/processed", Header, queue_size=10)
        self.updater = Updater()
        self.updater.setHardwareID(hardware_id)
        self.updater.add(name, self._diagnose)
        self.updater.add(self.judge.task)
        threading.Thread(target=self._work, name=f"{name} worker", daemon=True).start()
        # the updater publishes once a second (its own period); polled twice as often so that no
        # second is skipped when the timer fires a little early
        rospy.Timer(rospy.Duration(0.5), lambda _e: self.updater.update())

    # --- inputs -----------------------------------------------------------------------------------
    def check_header(self, msg) -> None:
        conv.check_frame(msg.header, self.frame_id, "image")
        conv.check_stamp(msg.header, rospy.get_time(), "image")

    def check_color(self, msg) -> None:
        self.check_header(msg)
        conv.check_image_size(conv.image_from_msg(msg, ["bgr8"]), self.info)

    def check_second(self, msg) -> None:
        raise NotImplementedError

    def _on_info(self, msg: CameraInfo) -> None:
        try:
            conv.check_camera_info(msg, self.frame_id, self.info)
        except conv.MessageError as err:
            self.refusals.refuse(self.info_topic, err)
            return
        with self.lock:
            self.info = msg

    def _on_pair(self, color_msg, second_msg) -> None:
        self.judge.tick(color_msg.header.stamp)
        with self._arrived:
            if self.pending is not None:
                self.status.count("frames_replaced")
            self.pending = (color_msg, second_msg)
            self._arrived.notify()

    def _work(self) -> None:
        """The worker thread: each pair as it comes (wall waits, so that shutdown is noticed)."""
        while not rospy.is_shutdown():
            with self._arrived:
                if self.pending is None:
                    self._arrived.wait(0.5)
                pair, info, self.pending = self.pending, self.info, None
            if pair is None:
                continue
            try:
                self._handle(pair, info)
            except Exception:  # noqa: BLE001 - not hidden: logged whole, and the node stops
                rospy.logfatal("%s: processing a frame failed; shutting down:\n%s", self.name, traceback.format_exc())
                rospy.signal_shutdown(f"{self.name}: processing failed")
                return

    def _handle(self, pair, info: Optional[CameraInfo]) -> None:
        color_msg = pair[0]
        stamp_s = color_msg.header.stamp.to_sec()
        try:
            if self._last_stamp_s is not None and 0.0 <= stamp_s - self._last_stamp_s < self.min_period_s - 1e-6:
                self.status.count("frames_skipped_rate")   # above ~process_rate
                return
            self._last_stamp_s = stamp_s
            self.status.count("frames")
            if info is None:  # the images came first (start-up): wait for the camera_info
                self.status.count("waiting_for_camera_info")
                return
            wall0 = time.monotonic()
            self.process(pair[0], pair[1], info)
            took = time.monotonic() - wall0
            if took > SLOW_FRAME_S:
                rospy.logwarn_throttle(5.0, f"{self.name}: the frame of {stamp_s:.3f} s took {took:.2f} s (wall) "
                                            "to process")
        finally:
            self.processed_pub.publish(Header(stamp=color_msg.header.stamp, frame_id=color_msg.header.frame_id))

    def process(self, color_msg, second_msg, info: CameraInfo) -> None:
        raise NotImplementedError

    # --- outcomes ---------------------------------------------------------------------------------
    def detected(self, stamp: rospy.Time) -> None:
        self.status.count("detections")
        self.status.latency(max(0.0, (rospy.Time.now() - stamp).to_sec()))
        self.status.set_problem("")

    def no_detection(self, reason: str, detail: str, log: bool = True) -> None:
        self.status.count(f"no_detection_{reason}")
        self.status.set_problem(f"{reason}: {detail}")
        if log:
            rospy.logwarn_throttle(5.0, f"{self.name}: no target ({reason}: {detail})")

    def _diagnose(self, stat):
        stat.add("profile", self.profile)
        return self.status.fill(stat, f"tracking {self.profile}")

    profile = ""
