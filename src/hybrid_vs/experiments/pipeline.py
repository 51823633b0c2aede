"""The perception chain in-process: the same tracker and fusion cores as the ROS nodes, fed by
the simulator's frames, with the calibrated extrinsics (never the simulator's truth).

- Kinect i: KinectTracker on (bgr, depth_mm), world_T_optical from the calibration file.
- Stereo: StereoTracker on (bgr, disparity), world_T_optical = FK(q at capture) composed with the
  calibrated tool0_T_stereo, as tf would give it at the image's stamp.
- EtoH: EtohFusion of the Kinect detections, as etoh_fusion.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hybrid_vs.calibration.io import Calibration, load_calibration, shipped_calibration_file
from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.perception.fusion import EtohFusion
from hybrid_vs.perception.segmentation import load_profiles
from hybrid_vs.perception.self_filter import wrist_self_filter
from hybrid_vs.perception.trackers import Detection, KinectTracker, StereoTracker, TrackerParams, with_measured_offset
from hybrid_vs.sim.simulation import Simulation, StepOutput


@dataclass
class Estimate:
    """A target estimate (m, world) from ``source`` (kinect{i}, etoh or einh), stamped (sim s)."""

    source: str
    stamp: float
    position_world: np.ndarray
    position_optical: Optional[np.ndarray] = None
    cameras: list = field(default_factory=list)


JOINT_HISTORY_S = 5.0  # s of joint states kept to pose the stereo sensor at a capture time


class TimeSeries:
    """Vectors over sim time (joint positions, the target's truth), linearly interpolated at a
    stamp; None outside the span kept (the last ``keep_s`` seconds, all when None)."""

    def __init__(self, keep_s: Optional[float] = None) -> None:
        self.times: list[float] = []
        self.values: list[np.ndarray] = []
        self.keep_s = keep_s

    def add(self, stamp: float, value: np.ndarray) -> None:
        self.times.append(stamp)
        self.values.append(np.asarray(value, dtype=float).copy())
        if self.keep_s is not None and self.times[0] < stamp - 2.0 * self.keep_s:
            first = bisect.bisect_left(self.times, stamp - self.keep_s)
            del self.times[:first], self.values[:first]

    def at(self, stamp: float) -> Optional[np.ndarray]:
        if not self.times or stamp < self.times[0] - 1e-9 or stamp > self.times[-1] + 1e-9:
            return None
        i = bisect.bisect_left(self.times, stamp)
        if i >= len(self.times):
            return self.values[-1]
        if i == 0 or abs(self.times[i] - stamp) < 1e-9:
            return self.values[i]
        t0, t1 = self.times[i - 1], self.times[i]
        w = (stamp - t0) / (t1 - t0)
        return (1.0 - w) * self.values[i - 1] + w * self.values[i]


class PerceptionPipeline:
    """Trackers and fusion on a Simulation's outputs. Call :meth:`feed` with each StepOutput."""

    def __init__(self, sim: Simulation, calibration: Optional[Calibration] = None,
                 fusion_max_age_s: Optional[float] = None) -> None:
        """``fusion_max_age_s``: default config/fusion.yaml ``max_age_s``."""
        if fusion_max_age_s is None:
            fusion_max_age_s = float(load_config("fusion")["max_age_s"])
        self.sim = sim
        self.calibration = calibration or load_calibration(shipped_calibration_file(sim.sim_cfg.get("world")))
        profiles = load_profiles()
        trackers_cfg = load_config("targets").get("trackers", {})
        etoh_name = sim.scenario["etoh_profile"]
        einh_name = sim.scenario["einh_profile"]
        self.kinect_tracker = KinectTracker(profiles[etoh_name],
                                            TrackerParams.from_dict(trackers_cfg.get(etoh_name, {})))
        self.tool0_T_stereo = self.calibration.frame("stereo_optical_frame").parent_T_child
        self.stereo_tracker = StereoTracker(profiles[einh_name], with_measured_offset(
            TrackerParams.from_dict(trackers_cfg.get(einh_name, {})), "stereo",
            self.calibration.center_offset("stereo", einh_name)), self.calibration.depth_scale("stereo"),
            wrist_self_filter(load_config("workcell"), sim.tool, self.tool0_T_stereo))
        self.world_T_kinect = {k: self.calibration.frame(f"{k}_ir_optical_frame").parent_T_child for k in KINECT_NAMES}
        self.tool0 = sim.model_solver("tool0")   # the planner's model of the arm, as tf has it
        self.fusion = EtohFusion({k: T[:3, 3] for k, T in self.world_T_kinect.items()}, fusion_max_age_s)
        self.joints = TimeSeries(keep_s=JOINT_HISTORY_S)
        self.specs = {c.name: c for c in sim.cameras}
        self.allowed_kinects: Optional[set] = None
        self.no_detection: dict[str, int] = {}

    def set_kinect_pose(self, name: str, world_T_optical: np.ndarray) -> None:
        """Use a new pose for Kinect ``name`` from now on (the online refinement's)."""
        self.world_T_kinect[name] = np.array(world_T_optical, dtype=np.float64)
        self.fusion.camera_positions_world[name] = self.world_T_kinect[name][:3, 3].copy()

    def feed(self, out: StepOutput) -> list[Estimate]:
        """Run the trackers on the frames that became due; returns the new estimates (per Kinect,
        fused EtoH, EinH)."""
        if out.joint_state is not None:
            self.joints.add(out.joint_state.stamp, out.joint_state.positions)
        estimates: list[Estimate] = []
        kinect_seen = False
        for frame in out.frames:
            spec = self.specs[frame.camera]
            if spec.kind == "kinect":
                result = self.kinect_tracker.process(frame.bgr, frame.depth_mm, spec.intrinsics,
                                                     self.world_T_kinect[frame.camera],
                                                     self.calibration.depth_correction(frame.camera))
                if isinstance(result, Detection):
                    self.fusion.update(frame.camera, frame.capture_time, result.position_world)
                    estimates.append(Estimate(frame.camera, frame.capture_time, result.position_world,
                                              result.position_optical))
                    kinect_seen = True
                else:
                    self.no_detection[frame.camera] = self.no_detection.get(frame.camera, 0) + 1
            else:
                q = self.joints.at(frame.capture_time)
                if q is None:
                    continue
                world_T_optical = self.tool0.fk(q) @ self.tool0_T_stereo
                model = self.sim.stereo_model()
                intr = spec.intrinsics
                result = self.stereo_tracker.process(frame.bgr, frame.disparity, model.f_px, model.baseline_m,
                                                     intr.cx, intr.cy, model.min_disparity, model.max_disparity,
                                                     world_T_optical, frame.capture_time)
                if isinstance(result, Detection):
                    estimates.append(Estimate("einh", frame.capture_time, result.position_world,
                                              result.position_optical))
                else:
                    self.no_detection["stereo"] = self.no_detection.get("stereo", 0) + 1
        if kinect_seen:
            fused = self.fusion.fuse_new(self.sim.time, allowed=self.allowed_kinects)
            if fused is not None:
                estimates.append(Estimate("etoh", fused.stamp_s, fused.position_world,
                                          cameras=list(fused.cameras_used)))
        return estimates
