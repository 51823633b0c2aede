"""The clock paced by perception (hybrid_vs.sim.pacing): the bridge's loop waits for the trackers."""
import threading
import time

import pytest

from hybrid_vs.sim.pacing import PerceptionPacer

STEREO = "stereo_optical_frame"


def test_a_camera_is_not_waited_for_before_its_tracker_answers():
    pacer = PerceptionPacer(timeout_s=5.0)
    pacer.published("kinect1_ir_optical_frame", 1.0, now_s=1.1)
    t0 = time.monotonic()
    assert pacer.wait(now_s=1.1) == []
    assert time.monotonic() - t0 < 0.5
    assert pacer.stats.waits == 0


def test_the_loop_waits_until_the_frame_is_processed():
    pacer = PerceptionPacer(timeout_s=5.0)
    assert pacer.processed(STEREO, 0.9)      # joins
    assert not pacer.processed(STEREO, 0.9)  # already in
    pacer.published(STEREO, 1.0, now_s=1.1)
    answered = threading.Timer(0.3, pacer.processed, args=(STEREO, 1.0))
    answered.start()
    t0 = time.monotonic()
    assert pacer.wait(now_s=1.1) == []
    waited = time.monotonic() - t0
    answered.join()
    assert 0.25 <= waited < 4.0
    assert pacer.stats.waits == 1 and pacer.stats.waited_s >= 0.25
    # processed: the next wait returns at once
    t0 = time.monotonic()
    assert pacer.wait(now_s=1.104) == []
    assert time.monotonic() - t0 < 0.1


def test_the_clock_waits_only_once_the_processing_time_has_passed():
    pacer = PerceptionPacer(timeout_s=0.3, processing_s=0.03)
    pacer.processed(STEREO, 0.0)
    pacer.published(STEREO, 1.0, now_s=1.1)
    t0 = time.monotonic()
    assert pacer.wait(now_s=1.12) == []        # within the tracker's 30 ms: the clock runs on
    assert time.monotonic() - t0 < 0.1 and pacer.stats.waits == 0
    assert pacer.wait(now_s=1.13) == [STEREO]  # due, and never answered: waited for, then given up
    assert pacer.stats.waits == 1


def test_a_newer_stamp_processed_covers_older_frames():
    pacer = PerceptionPacer(timeout_s=5.0)
    pacer.processed("kinect2_ir_optical_frame", 0.0)
    pacer.published("kinect2_ir_optical_frame", 1.0, now_s=1.1)
    pacer.published("kinect2_ir_optical_frame", 1.2, now_s=1.3)
    pacer.processed("kinect2_ir_optical_frame", 1.0)
    assert pacer._behind(1.3) == ["kinect2_ir_optical_frame"]   # 1.2 is still out
    pacer.processed("kinect2_ir_optical_frame", 1.2)
    assert pacer.wait(now_s=1.3) == []


def test_a_silent_tracker_is_given_up_on_once_and_rejoins_when_it_answers():
    pacer = PerceptionPacer(timeout_s=0.2)
    pacer.processed("kinect3_ir_optical_frame", 0.0)
    pacer.processed(STEREO, 0.0)
    pacer.published("kinect3_ir_optical_frame", 0.2, now_s=0.3)
    pacer.published(STEREO, 0.2, now_s=0.3)
    pacer.processed(STEREO, 0.2)
    t0 = time.monotonic()
    assert pacer.wait(now_s=0.3) == ["kinect3_ir_optical_frame"]
    assert 0.15 <= time.monotonic() - t0 < 2.0
    assert pacer.live() == [STEREO]
    assert pacer.stats.timeouts == {"kinect3_ir_optical_frame": 1}
    pacer.published("kinect3_ir_optical_frame", 0.4, now_s=0.5)          # still silent: not waited for
    t0 = time.monotonic()
    assert pacer.wait(now_s=0.5) == []
    assert time.monotonic() - t0 < 0.1
    assert pacer.processed("kinect3_ir_optical_frame", 0.4)   # answers again: waited for again
    assert pacer.live() == ["kinect3_ir_optical_frame", STEREO]


def test_shutdown_ends_a_wait_without_giving_up_on_the_camera():
    pacer = PerceptionPacer(timeout_s=30.0)
    pacer.processed(STEREO, 0.0)
    pacer.published(STEREO, 0.1, now_s=0.2)
    stop = threading.Event()
    threading.Timer(0.2, stop.set).start()
    t0 = time.monotonic()
    assert pacer.wait(0.2, stop.is_set) == []
    assert time.monotonic() - t0 < 5.0
    assert pacer.live() == [STEREO]


@pytest.mark.parametrize("kwargs, match", [({"timeout_s": 0.0}, "timeout_s"),
                                           ({"timeout_s": 1.0, "processing_s": -0.01}, "processing_s")])
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PerceptionPacer(**kwargs)
