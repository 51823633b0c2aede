"""Fault injection for the in-process runner (``--fault NAME``; the numbers are in
config/faults.yaml): faults of the sensors and of the target, applied to the simulator's frames
before the perception pipeline sees them, or to the simulated world.

- ``kinect_down``: a Kinect's tracker is down (killed, then respawned) part of the time: no
  frames from it meanwhile; fusion must go on with the others.
- ``drop_half``: every frame is lost with probability p.
- ``freeze``: a Kinect freezes: its last frame again and again, with its old stamp, which
  fusion's age limit must ignore.
- ``depth_holes``: rectangles of invalid depth (0 mm) and disparity (NaN) in every image.
- ``stereo_lost``: the stereo sensor goes dark on the final approach: the Master must go back to
  EtoH and the arm carry on within its limits.
- ``target_gone``: the target leaves the cell for longer than the Master's no-target timeout: the
  arm stops and waits, and servoing resumes when it is back.
- ``unreachable``: some waypoints are out of the arm's reach: the arm holds there, the replanner
  says why, and the next reachable waypoint is servoed to.
- ``occlusion``: a person's body passes between the target and the Kinect nearest to it.

ROS-free. Faults that live in ROS itself (a node killed, stale tf) are tested by rostests.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional

import numpy as np

from hybrid_vs.config import ConfigError, load_config
from hybrid_vs.master import EINH
from hybrid_vs.sim.rendering import Frame
from hybrid_vs.sim.world import quat_of
from hybrid_vs.transforms import rot_z


class Fault:
    """No fault: the base of the others. ``prepare`` once before the trials, ``before_step``
    before each simulator step, ``frames`` on each step's frames (returns what the trackers get)."""

    name = "none"
    scenarios: tuple = ()  # the scenarios it applies to (empty: all)
    props: tuple = ()      # props the simulation needs for it (Simulation(extra_props=...))

    def __init__(self, spec: dict, seed: int) -> None:
        self.spec = spec
        self.rng = np.random.default_rng([seed, 0xFA17])
        self.events = 0  # how often the fault acted (frames dropped or altered, windows opened)

    def prepare(self, sim) -> None:
        """Change the simulation before the trials (its waypoints)."""

    def before_step(self, loop) -> None:
        """Act on the world before the next step (hide the target)."""

    def frames(self, frames: list, now_s: float, loop) -> list:
        return frames


class KinectDown(Fault):
    name = "kinect_down"

    def frames(self, frames, now_s, loop):
        down = (now_s % float(self.spec["period_s"])) < float(self.spec["down_s"])
        kept = [f for f in frames if not (down and f.camera == self.spec["camera"])]
        self.events += len(frames) - len(kept)
        return kept


class DropFrames(Fault):
    name = "drop_half"

    def frames(self, frames, now_s, loop):
        kept = [f for f in frames if self.rng.random() >= float(self.spec["p"])]
        self.events += len(frames) - len(kept)
        return kept


class Freeze(Fault):
    name = "freeze"

    def __init__(self, spec, seed):
        super().__init__(spec, seed)
        self.frozen: Optional[Frame] = None

    def frames(self, frames, now_s, loop):
        out = []
        for f in frames:
            if f.camera == self.spec["camera"] and now_s >= float(self.spec["after_s"]):
                if self.frozen is None:
                    self.frozen = f
                f = replace(self.frozen)  # the same image, the same (ever older) stamp
                self.events += 1
            out.append(f)
        return out


class DepthHoles(Fault):
    name = "depth_holes"

    def _holes(self, image: np.ndarray, value) -> np.ndarray:
        image = image.copy()
        h, w = image.shape[:2]
        side = float(self.spec["max_side"])
        for _ in range(int(self.spec["holes"])):
            dh, dw = int(self.rng.uniform(0.05, side) * h), int(self.rng.uniform(0.05, side) * w)
            y, x = int(self.rng.integers(0, h - dh)), int(self.rng.integers(0, w - dw))
            image[y:y + dh, x:x + dw] = value
        return image

    def frames(self, frames, now_s, loop):
        out = []
        for f in frames:
            if f.depth_mm is not None:
                f = replace(f, depth_mm=self._holes(f.depth_mm, 0))
            if f.disparity is not None:
                f = replace(f, disparity=self._holes(f.disparity, np.nan))
            self.events += 1
            out.append(f)
        return out


class StereoLost(Fault):
    name = "stereo_lost"

    def __init__(self, spec, seed):
        super().__init__(spec, seed)
        self.dark_until = -np.inf

    def frames(self, frames, now_s, loop):
        d = loop.decision
        if now_s >= self.dark_until and loop.mode == EINH and d is not None and d.target is not None:
            tip = loop.sim.tip_position(loop.sim.controller.q)
            if np.linalg.norm(d.target.position_world - tip) < float(self.spec["near_m"]):
                self.dark_until = now_s + float(self.spec["lost_s"])
                self.events += 1
        if now_s < self.dark_until:
            return [f for f in frames if f.disparity is None]
        return frames


class TargetGone(Fault):
    name = "target_gone"
    scenarios = ("ball", "hand")  # a target that the demonstrator holds

    def __init__(self, spec, seed):
        super().__init__(spec, seed)
        self.next_s = float(spec["first_s"])

    def before_step(self, loop):
        sim = loop.sim
        if sim.time >= self.next_s:
            sim.target_hidden_until = sim.time + float(self.spec["gone_s"])
            self.next_s += float(self.spec["period_s"])
            self.events += 1


class Unreachable(Fault):
    name = "unreachable"
    scenarios = ("ball", "hand")  # a target carried through waypoints

    def prepare(self, sim):
        waypoints = np.array(sim.demonstrator.waypoints, dtype=float)
        every = int(self.spec["every"])
        waypoints[every - 1::every] = np.asarray(self.spec["waypoint"], dtype=float)
        sim.demonstrator.waypoints = waypoints
        self.events = len(waypoints[every - 1::every])


class Occlusion(Fault):
    """A person's body passes between the target and the Kinect nearest to it (the one fusion
    would pick first): a torso-sized box, ``fraction`` of the way from the target to that
    camera, for ``on_s`` of every ``period_s``."""

    name = "occlusion"
    scenarios = ("ball", "hand")
    props = ("occluder",)

    def __init__(self, spec, seed):
        super().__init__(spec, seed)
        self.placed = False

    def before_step(self, loop):
        sim = loop.sim
        t = sim.time - float(self.spec["first_s"])
        on = t >= 0.0 and (t % float(self.spec["period_s"])) < float(self.spec["on_s"])
        if on:
            target = sim.world.prop_pose(sim.target)[:3, 3]
            cameras = [sim.world.kinect_pose(c.name)[:3, 3] for c in sim.cameras if c.kind == "kinect"]
            nearest = min(cameras, key=lambda c: float(np.linalg.norm(c - target)))
            where = target + float(self.spec["fraction"]) * (nearest - target)
            yaw = float(np.arctan2(nearest[1] - target[1], nearest[0] - target[0]))
            sim.world.place("occluder", where, quat_of(rot_z(yaw)))
            self.events += int(not self.placed)
            self.placed = True
        elif self.placed:
            sim.world.park("occluder")
            self.placed = False


FAULTS = {cls.name: cls for cls in (KinectDown, DropFrames, Freeze, DepthHoles, StereoLost, TargetGone, Unreachable,
                                    Occlusion)}


def make_fault(name: str, seed: int, spec: Optional[dict] = None) -> Fault:
    """The fault ``name`` (a key of FAULTS, or "none") with its config/faults.yaml numbers."""
    if name == "none":
        return Fault({}, seed)
    if name not in FAULTS:
        raise ConfigError(f"--fault: {name!r} is not one of none, {', '.join(FAULTS)}")
    spec = load_config("faults")[name] if spec is None else spec
    return FAULTS[name](spec, seed)
