"""Frames from a render worker to the simulation through shared memory, not through the socket.

A frame is about 1 MB (a Kinect's colour and depth) to 2.4 MB (the stereo's colour and
disparity). Pickled through the worker's socket it is copied five times and read in 64 KB pieces,
which cost the simulation's own process a tenth of a core at the cameras' rates. Instead the
simulation creates one :class:`FrameSlots` per worker (it owns and unlinks it); the worker
attaches to it by name, writes each frame's arrays into the next of ``count`` slots and sends only
a small header; the simulation copies the arrays out when the header arrives. A slot is reused
after ``count`` more frames, so ``count`` must exceed the frames a worker can have sent that the
simulation has not read yet (at most the frames in flight, a few).
"""
from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import resource_tracker, shared_memory
from typing import Optional

import numpy as np

SLOTS = 8


@dataclass(frozen=True)
class FrameHeader:
    """What the socket carries for one frame: where its arrays are and its scalars."""

    slot: int
    camera: str
    capture_time: float
    render_s: float
    arrays: tuple[tuple[str, str, tuple[int, ...]], ...]   # (field, dtype, shape), in slot order


class FrameSlots:
    """``count`` slots of ``slot_bytes`` in one shared-memory block."""

    def __init__(self, slot_bytes: int, count: int = SLOTS, name: Optional[str] = None) -> None:
        """Create the block (``name`` None) or attach to the block ``name`` made by another process."""
        self.slot_bytes, self.count = int(slot_bytes), int(count)
        self._owner = name is None
        if self._owner:
            self.shm = shared_memory.SharedMemory(create=True, size=self.slot_bytes * self.count)
        else:
            self.shm = shared_memory.SharedMemory(name=name)
            # the creator unlinks it; Python 3.11 would also have this process's tracker do so
            resource_tracker.unregister(self.shm._name, "shared_memory")  # type: ignore[attr-defined]
        self._next = 0

    @property
    def name(self) -> str:
        return self.shm.name

    def write(self, camera: str, capture_time: float, render_s: float, arrays: dict[str, np.ndarray]) -> FrameHeader:
        """Copy ``arrays`` (field -> array, None left out) into the next slot; its header."""
        slot = self._next % self.count
        self._next += 1
        offset = slot * self.slot_bytes
        layout = []
        for field, array in arrays.items():
            a = np.ascontiguousarray(array)
            if offset + a.nbytes > (slot + 1) * self.slot_bytes:
                raise ValueError(f"FrameSlots: {camera}'s frame needs more than {self.slot_bytes} bytes")
            np.frombuffer(self.shm.buf, dtype=a.dtype, count=a.size, offset=offset)[:] = a.reshape(-1)
            offset += a.nbytes
            layout.append((field, a.dtype.str, a.shape))
        return FrameHeader(slot, camera, capture_time, render_s, tuple(layout))

    def read(self, header: FrameHeader) -> dict[str, np.ndarray]:
        """Copies of the arrays of ``header``'s slot (field -> array)."""
        offset = header.slot * self.slot_bytes
        out = {}
        for field, dtype, shape in header.arrays:
            count = int(np.prod(shape))
            view = np.frombuffer(self.shm.buf, dtype=np.dtype(dtype), count=count, offset=offset)
            out[field] = view.reshape(shape).copy()
            offset += view.nbytes
        return out

    def close(self) -> None:
        """Detach (and, in the creating process, unlink the block)."""
        self.shm.close()
        if self._owner:
            try:
                self.shm.unlink()
            except FileNotFoundError:
                pass
