"""The sensors' extrinsic calibration as a YAML file (config/calibration.yaml): each Kinect's
``kinect{i}_ir_optical_frame`` in ``world`` (the frame of kinect2_bridge's sd topics) and the
stereo sensor's ``stereo_optical_frame`` in ``tool0``, as the launch files publish them on
/tf_static (with ``kinect{i}_rgb_optical_frame`` under each IR frame: :func:`kinect_frame_links`).

Until ``scripts/calibrate`` has been run, the shipped file holds the design poses of the URDF
(``source: nominal``); the real mounts differ from those by an unknown error.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from hybrid_vs.config import ConfigError, as_float, as_vector, config_path, load_config, load_yaml, require_keys
from hybrid_vs.description import KINECT_NAMES, workcell_urdf
from hybrid_vs.perception.depth_correction import NO_CORRECTION, DepthCorrection
from hybrid_vs.transforms import make_transform, matrix_from_quaternion, quaternion_from_matrix
from hybrid_vs.urdf_chain import UrdfModel, chain_fixed_transform

CALIBRATION_FILE = config_path("calibration")
# the shipped build calibrated in the ideal world (the simulator's world without the real cell's
# error sources: hybrid_vs.sim.errors), for runs in that world
CALIBRATION_FILE_IDEAL = config_path("calibration_ideal")


def shipped_calibration_file(world: str | None = None) -> Path:
    """The shipped build's calibration for runs in ``world`` (default: config/sim.yaml's)."""
    world = world or str(load_config("sim").get("world", "paper"))
    return CALIBRATION_FILE_IDEAL if world == "ideal" else CALIBRATION_FILE


@dataclass(frozen=True)
class CalibratedFrame:
    """``parent_T_child`` (4x4) of one calibrated sensor frame, with its residual (m) if known."""

    parent: str
    child: str
    parent_T_child: np.ndarray
    residual_m: float | None = None


@dataclass
class Calibration:
    """All calibrated sensor frames, and where they came from."""

    source: str
    frames: list[CalibratedFrame] = field(default_factory=list)
    # measured visible-surface -> centre offsets (m) of the trackers: {sensor: {profile: m}}
    center_offsets_m: dict = field(default_factory=dict)
    # measured depth scale factors of the sensors: {sensor: s}, the factor that brings the driver's
    # points onto the true ones (a stereo whose factory baseline is off by 1 - 1/s); 1 where absent
    depth_scales: dict = field(default_factory=dict)
    # measured depth corrections of the Kinects: {kinect: DepthCorrection}; none where absent
    depth_corrections: dict = field(default_factory=dict)

    def depth_correction(self, sensor: str) -> DepthCorrection:
        """The depth correction measured for ``sensor`` ('kinect1'...), the identity if none was."""
        return self.depth_corrections.get(sensor, NO_CORRECTION)

    def depth_scale(self, sensor: str) -> float:
        """The depth scale factor measured for ``sensor`` ('stereo'), 1.0 if none was."""
        return float(self.depth_scales.get(sensor, 1.0))

    def center_offset(self, sensor: str, profile: str) -> float | None:
        """The offset measured for ``profile`` seen by ``sensor`` ('kinect' or 'stereo'), or None."""
        value = self.center_offsets_m.get(sensor, {}).get(profile)
        return None if value is None else float(value)

    def frame(self, child: str) -> CalibratedFrame:
        for f in self.frames:
            if f.child == child:
                return f
        raise KeyError(child)

    def to_dict(self) -> dict:
        out: dict = {"source": self.source, "frames": {}}
        for f in self.frames:
            entry: dict = {"parent": f.parent,
                     "xyz": [float(v) for v in f.parent_T_child[:3, 3]],
                     "quat_xyzw": [float(v) for v in quaternion_from_matrix(f.parent_T_child[:3, :3])]}
            if f.residual_m is not None:
                entry["residual_m"] = float(f.residual_m)
            out["frames"][f.child] = entry
        if self.center_offsets_m:
            out["center_offsets_m"] = {k: {n: float(v) for n, v in d.items()} for k, d in self.center_offsets_m.items()}
        if self.depth_scales:
            out["depth_scales"] = {k: float(v) for k, v in self.depth_scales.items()}
        if self.depth_corrections:
            out["depth_corrections"] = {k: v.to_dict() for k, v in self.depth_corrections.items()}
        return out

    @classmethod
    def from_dict(cls, data: dict, where: str = "calibration") -> "Calibration":
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping")
        require_keys(data, ("source", "frames"), where)
        frames = []
        for child, entry in data["frames"].items():
            name = f"{where}.frames.{child}"
            child = FORMER_NAMES.get(str(child), child)
            require_keys(entry, ("parent", "xyz", "quat_xyzw"), name)
            xyz = as_vector(entry["xyz"], f"{name}.xyz", 3)
            quat = as_vector(entry["quat_xyzw"], f"{name}.quat_xyzw", 4)
            try:
                rot = matrix_from_quaternion(quat)
            except ValueError as err:
                raise ConfigError(f"{name}.quat_xyzw: {err}") from None
            frames.append(CalibratedFrame(str(entry["parent"]), str(child), make_transform(rot, xyz),
                                          entry.get("residual_m")))
        offsets = data.get("center_offsets_m") or {}
        if not isinstance(offsets, dict) or not all(isinstance(d, dict) for d in offsets.values()):
            raise ConfigError(f"{where}.center_offsets_m: expected {{sensor: {{profile: metres}}}}")
        checked = {str(k): {str(n): as_float(v, f"{where}.center_offsets_m.{k}.{n}", -0.5, 0.5) for n, v in d.items()}
                   for k, d in offsets.items()}
        scales = data.get("depth_scales") or {}
        if not isinstance(scales, dict):
            raise ConfigError(f"{where}.depth_scales: expected {{sensor: factor}}")
        depth_scales = {str(k): as_float(v, f"{where}.depth_scales.{k}", DEPTH_SCALE_RANGE[0], DEPTH_SCALE_RANGE[1])
                        for k, v in scales.items()}
        corrections = data.get("depth_corrections") or {}
        if not isinstance(corrections, dict):
            raise ConfigError(f"{where}.depth_corrections: expected {{kinect: {{scale: s, radial: k}}}}")
        depth_corrections = {str(k): DepthCorrection.from_dict(v, f"{where}.depth_corrections.{k}")
                             for k, v in corrections.items()}
        return cls(str(data["source"]), frames, checked, depth_scales, depth_corrections)


DEPTH_SCALE_RANGE = (0.8, 1.25)   # a measured depth scale factor outside this is an error, not a sensor's


# The Kinect's calibrated camera is the one of kinect2_bridge's sd topics: colour registered to
# depth, in the IR camera's geometry and frame. Files written before the frames were named as the
# driver names them called it kinect{i}_rgb_optical_frame; they are read as the IR frame.
FORMER_NAMES = {f"{k}_rgb_optical_frame": f"{k}_ir_optical_frame" for k in KINECT_NAMES}


def kinect_frame_links(calibration: "Calibration") -> list[CalibratedFrame]:
    """kinect{i}_ir_optical_frame -> kinect{i}_rgb_optical_frame for each calibrated Kinect: the
    identity, since the sd colour image is registered to the IR camera (kinect2_bridge
    publishes no tf by default, its ``publish_tf`` false; the hd colour camera is not used)."""
    children = {f.child for f in calibration.frames}
    return [CalibratedFrame(f"{k}_ir_optical_frame", f"{k}_rgb_optical_frame", np.eye(4))
            for k in KINECT_NAMES if f"{k}_ir_optical_frame" in children]


def expected_frames() -> list[str]:
    """The frames every calibration file must hold."""
    return [f"{k}_ir_optical_frame" for k in KINECT_NAMES] + ["stereo_optical_frame"]


def load_calibration(path: Path | str = CALIBRATION_FILE) -> Calibration:
    """Read and check a calibration file (ConfigError naming what is wrong)."""
    cal = Calibration.from_dict(load_yaml(path), where=str(path))
    missing = [f for f in expected_frames() if f not in {fr.child for fr in cal.frames}]
    if missing:
        raise ConfigError(f"{path}: missing frames {missing}")
    return cal


def save_calibration(cal: Calibration, path: Path | str = CALIBRATION_FILE, header: str = "") -> None:
    """Write ``cal`` atomically (a temporary file renamed over the target), making its folder."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    text = header + yaml.safe_dump(cal.to_dict(), sort_keys=False, default_flow_style=None)
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(path)


def resolve_calibration(path: Path | str = CALIBRATION_FILE, build: int = -1,
                        world: str | None = None, kinematics_file: Path | str = "") -> tuple[Calibration, Path]:
    """(the calibration, its file): ``path``, or with ``build`` >= 0 the simulated cell of that
    build (in ``world``, default config/sim.yaml's), calibrated first unless cached; there, with
    ``kinematics_file`` (the arm's factory calibration, ur_calibration's format) the build's
    calibration measured on that model of the arm. ConfigError for a bad kinematics file."""
    if build < 0:
        if Path(path).resolve() == CALIBRATION_FILE.resolve():   # the shipped file: the one of the world run
            path = shipped_calibration_file(world)
        return load_calibration(path), Path(path)
    from hybrid_vs.experiments.builds import calibration_for_build  # the simulator's builds
    from hybrid_vs.factory_kinematics import load_factory_kinematics
    from hybrid_vs.sim.errors import with_world
    kinematics = load_factory_kinematics(kinematics_file) if str(kinematics_file) else None
    return calibration_for_build(build, with_world(load_config("sim"), world), kinematics=kinematics)


def nominal_calibration() -> Calibration:
    """The design poses of the URDF, as a calibration (no residuals)."""
    model = UrdfModel.from_string(workcell_urdf("touch"))
    frames = [CalibratedFrame("world", f"{k}_ir_optical_frame",
                              chain_fixed_transform(model, "world", f"{k}_nominal_optical_frame"))
              for k in KINECT_NAMES]
    frames.append(CalibratedFrame("tool0", "stereo_optical_frame",
                                  chain_fixed_transform(model, "tool0", "stereo_nominal_optical_frame")))
    return Calibration("nominal", frames)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m hybrid_vs.calibration.io",
                                     description="Write the nominal (design-pose) calibration file.")
    parser.add_argument("--nominal", action="store_true", required=True,
                        help="write the URDF's design poses (no calibration measured)")
    parser.add_argument("--output", default=str(CALIBRATION_FILE), help="file to write (default: %(default)s)")
    args = parser.parse_args(argv)
    save_calibration(nominal_calibration(), args.output,
                     header="# Sensor extrinsics published on /tf_static. source: nominal = the URDF's design\n"
                            "# poses, not measured; scripts/calibrate replaces this file.\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
