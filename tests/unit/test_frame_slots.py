"""Frames through shared memory: what the worker writes is what the simulation reads."""
import numpy as np
import pytest

from hybrid_vs.sim.frame_slots import FrameSlots


def test_arrays_round_trip_through_a_second_attachment():
    owner = FrameSlots(slot_bytes=4096, count=2)
    other = FrameSlots(slot_bytes=4096, count=2, name=owner.name)
    try:
        rng = np.random.default_rng(0)
        bgr = rng.integers(0, 256, (8, 10, 3), dtype=np.uint8)
        depth = rng.integers(0, 5000, (8, 10), dtype=np.uint16)
        header = other.write("kinect1", 1.25, 0.01, {"bgr": bgr, "depth_mm": depth})
        got = owner.read(header)
        assert header.camera == "kinect1" and header.capture_time == 1.25
        np.testing.assert_array_equal(got["bgr"], bgr)
        np.testing.assert_array_equal(got["depth_mm"], depth)
        assert got["depth_mm"].dtype == np.uint16
        # the copy outlives the slot's reuse
        other.write("kinect1", 1.5, 0.0, {"bgr": np.zeros_like(bgr)})
        other.write("kinect1", 1.75, 0.0, {"bgr": np.zeros_like(bgr)})
        np.testing.assert_array_equal(got["bgr"], bgr)
        assert other.write("kinect1", 2.0, 0.0, {"bgr": bgr}).slot == 1   # slots go round
    finally:
        other.close()
        owner.close()


def test_a_frame_larger_than_a_slot_is_refused():
    slots = FrameSlots(slot_bytes=100, count=2)
    try:
        with pytest.raises(ValueError, match="more than 100 bytes"):
            slots.write("stereo", 0.0, 0.0, {"disparity": np.zeros((10, 10), np.float32)})
    finally:
        slots.close()
