"""Frames through shared memory: what the worker writes is what the simulation reads."""
import pickle
import subprocess
import sys

import numpy as np
import pytest

from hybrid_vs.sim.frame_slots import FrameSlots

WRITER = """
import pickle, sys
import numpy as np
from hybrid_vs.sim.frame_slots import FrameSlots
slots = FrameSlots(slot_bytes=4096, count=2, name=sys.argv[1])
rng = np.random.default_rng(0)
bgr = rng.integers(0, 256, (8, 10, 3), dtype=np.uint8)
depth = rng.integers(0, 5000, (8, 10), dtype=np.uint16)
headers = [slots.write("kinect1", 1.25, 0.01, {"bgr": bgr, "depth_mm": depth})]
headers += [slots.write("kinect1", 1.5 + 0.25 * k, 0.0, {"bgr": bgr * 0}) for k in range(2)]
slots.close()
sys.stdout.buffer.write(pickle.dumps(headers))
"""


def test_arrays_written_by_another_process_are_read_back():
    owner = FrameSlots(slot_bytes=4096, count=2)
    try:
        done = subprocess.run([sys.executable, "-c", WRITER, owner.name], capture_output=True, timeout=60, check=True)
        first, second, third = pickle.loads(done.stdout)
        rng = np.random.default_rng(0)
        bgr = rng.integers(0, 256, (8, 10, 3), dtype=np.uint8)
        depth = rng.integers(0, 5000, (8, 10), dtype=np.uint16)
        assert (first.slot, second.slot, third.slot) == (0, 1, 0)      # slots go round
        got = owner.read(second)
        np.testing.assert_array_equal(got["bgr"], 0 * bgr)
        assert second.camera == "kinect1" and second.capture_time == 1.5
        # the first frame's slot was reused by the third: only a copy taken in time keeps it
        assert not owner.read(first)["bgr"].any()
        assert owner.read(first)["depth_mm"].dtype == np.uint16
        np.testing.assert_array_equal(owner.read(first)["depth_mm"], depth)  # beyond the third's bytes
    finally:
        owner.close()


def test_a_frame_larger_than_a_slot_is_refused():
    slots = FrameSlots(slot_bytes=100, count=2)
    try:
        with pytest.raises(ValueError, match="more than 100 bytes"):
            slots.write("stereo", 0.0, 0.0, {"disparity": np.zeros((10, 10), np.float32)})
    finally:
        slots.close()
