"""The tool's tip as the wrist stereo sees it: a TCP measured by the sensor that guides it.

The eye-in-hand servo compares two points in ``world``: the target, seen by the stereo and put
there through the arm's model and the hand-eye (``FK(q) @ tool0_T_optical``), and the tip, put
there through the arm's model and the URDF's tool (``FK(q) @ tool0_T_tip``). The hand-eye is a
fit on the arm's model (nominal kinematics, say), so it absorbs part of the model's error, and the
stereo's own errors at that range (its depth scale, its planes) are in every point it gives; the
URDF's tool takes neither. Where the tip touches what the stereo sees, their difference is the
error of the touch.

Measuring the tip with the stereo puts both points through the same chain: with the tool mounted
and the arm at rest, the operator holds the calibration marker against the tool's tip, on its
axis (the marker's surface touching the tip); the stereo fits the marker's centre (m, optical
frame, the calibrated depth scale applied) in a few frames at each of a few turns of a wrist
joint (the operator holds the marker on the tip again after each; it moves with the tool, so it
stays put in the sensor's frame while the background changes, and a marker that was not held
on the tip moves in it); the tip is that centre less one marker radius along the tool axis (the
URDF's, through the hand-eye). The TCP is the tip in tool0 through the calibrated hand-eye,
``tool0_p_tip = tool0_T_optical @ optical_p_tip``, which :func:`apply_tcp` writes into the
planner's URDF in place of the tool's design tip. Nothing of the simulator's truth is read: the
cell places the marker (the simulator, or the operator on a real cell).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Protocol

import numpy as np
import yaml

from hybrid_vs.calibration.cell import CalibrationError, Cell, DisparityGeometry
from hybrid_vs.calibration.io import Calibration
from hybrid_vs.calibration.procedure import (
    STEREO,
    CalibrationParams,
    MarkerFitParams,
    StereoCalibrationParams,
    marker_in_stereo,
    move_arm,
)
from hybrid_vs.config import ConfigError, as_vector
from hybrid_vs.perception.segmentation import LabProfile
from hybrid_vs.urdf_chain import UrdfModel, chain_fixed_transform

STEREO_FRAME = "stereo_optical_frame"


class TipCell(Cell, Protocol):
    """A cell whose operator can hold a calibration target against the tool's tip."""

    def hold_on_tip(self, name: str, offset_m: float) -> None:
        """Hold the target ``name`` with its centre ``offset_m`` (m) past the tool's tip along the
        tool's axis, as it is now (it stays there until placed again or removed)."""


@dataclass(frozen=True)
class TcpParams:
    """The TCP measurement.

    wrist_turns_rad: turns of joint ``turn_joint`` (index in the arm's joint order; 4, wrist 2,
    swings the tip across the cell, where a turn of wrist 3 would only spin it on its axis) from
    the arm's pose (rad); at each the marker is held again and ``frames_per_turn`` stereo frames
    are fitted. max_spread_m: the largest distance
    of one turn's centre from the mean of all (m) that is accepted (more: the marker was not held
    still on the tip, or the fit is unsound). settle_s, frame_timeout_s: as the hand-eye's.
    """

    wrist_turns_rad: tuple[float, ...] = (0.0, -0.25, 0.25)
    turn_joint: int = 4
    frames_per_turn: int = 4
    max_spread_m: float = 0.003
    settle_s: float = StereoCalibrationParams.settle_s
    frame_timeout_s: float = StereoCalibrationParams.frame_timeout_s
    fit: MarkerFitParams = field(default_factory=lambda: StereoCalibrationParams().fit)

    def __post_init__(self) -> None:
        if not self.wrist_turns_rad or any(abs(t) > math.pi for t in self.wrist_turns_rad):
            raise ValueError(f"TcpParams.wrist_turns_rad: {self.wrist_turns_rad} must be turns within +-pi")
        if not 0 <= self.turn_joint <= 5:
            raise ValueError(f"TcpParams.turn_joint: {self.turn_joint} is not a joint index in [0, 5]")
        if self.frames_per_turn < 1:
            raise ValueError(f"TcpParams.frames_per_turn: {self.frames_per_turn} is not a positive count")
        if not self.max_spread_m > 0.0:
            raise ValueError(f"TcpParams.max_spread_m: {self.max_spread_m} is not positive")


@dataclass(frozen=True)
class TcpResult:
    """One tool's tip: ``optical_p_tip_m`` in the stereo's optical frame, ``tool0_p_tip_m`` in
    tool0 through the hand-eye, the URDF's design tip (``design_tool0_p_tip_m``), the frames
    fitted and the turns' spread (m)."""

    tool: str
    optical_p_tip_m: tuple[float, float, float]
    tool0_p_tip_m: tuple[float, float, float]
    design_tool0_p_tip_m: tuple[float, float, float]
    frames: int
    spread_m: float

    def to_dict(self) -> dict:
        return {"tool": self.tool, "optical_p_tip_m": list(self.optical_p_tip_m),
                "tool0_p_tip_m": list(self.tool0_p_tip_m), "design_tool0_p_tip_m": list(self.design_tool0_p_tip_m),
                "frames": self.frames, "spread_m": self.spread_m}

    @classmethod
    def from_dict(cls, data: object, where: str = "tcp") -> "TcpResult":
        if not isinstance(data, dict):
            raise ConfigError(f"{where}: expected a mapping")
        for key in ("tool", "optical_p_tip_m", "tool0_p_tip_m", "design_tool0_p_tip_m", "frames", "spread_m"):
            if key not in data:
                raise ConfigError(f"{where}: missing {key!r}")

        def vec(key: str) -> tuple[float, float, float]:
            v = np.asarray(as_vector(data[key], f"{where}.{key}", 3))
            if np.linalg.norm(v) > 2.0:
                raise ConfigError(f"{where}.{key}: {list(v)} is not a tip within 2 m of its frame")
            return (float(v[0]), float(v[1]), float(v[2]))
        return cls(str(data["tool"]), vec("optical_p_tip_m"), vec("tool0_p_tip_m"), vec("design_tool0_p_tip_m"),
                   int(data["frames"]), float(data["spread_m"]))


def save_tcp(result: TcpResult, path: Path | str, header: str = "") -> None:
    """Write ``result`` as YAML (its folder made if need be)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(header + yaml.safe_dump(result.to_dict(), sort_keys=False), encoding="utf-8")


def load_tcp(path: Path | str) -> TcpResult:
    """Read a TCP file; ConfigError naming what is wrong."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as err:
        raise ConfigError(f"tcp file {path}: {err}") from err
    return TcpResult.from_dict(data, f"tcp file {path}")


@dataclass
class _ScaledGeometry:
    """A DisparityGeometry (hybrid_vs.calibration.cell, whose fields are plain attributes) with
    its baseline scaled."""

    f_px: float
    baseline_m: float
    min_disparity: float
    max_disparity: float


def _scaled(model: DisparityGeometry, scale: float) -> _ScaledGeometry:
    """The DisparityImage geometry with its baseline times the calibrated depth scale (points
    are proportional to it), as the stereo tracker applies it."""
    return _ScaledGeometry(float(model.f_px), float(model.baseline_m) * scale, float(model.min_disparity),
                           float(model.max_disparity))


def measure_tcp(cell: TipCell, tool: str, calibration: Calibration, profile: LabProfile,
                radius_m: float, params: TcpParams = TcpParams(),
                motion: CalibrationParams = CalibrationParams()) -> TcpResult:
    """Measure ``tool``'s tip (mounted on ``cell``, whose ``urdf`` has it as ``tip``) with the
    stereo, on ``calibration``'s hand-eye and depth scale, the marker of ``radius_m`` (m) found by
    ``profile``; the arm turns a wrist joint from where it is (moves as ``motion`` says) and
    is left at the last turn. CalibrationError when a turn gives no fit or the turns disagree."""
    frame = calibration.frame(STEREO_FRAME)
    if frame.parent != "tool0":
        raise CalibrationError(f"tcp: the calibration's {STEREO_FRAME} is under {frame.parent!r}, not tool0")
    tool0_T_optical = frame.parent_T_child
    tool0_T_tip = chain_fixed_transform(cell.urdf, "tool0", "tip")
    axis_optical = tool0_T_optical[:3, :3].T @ tool0_T_tip[:3, 2]
    model = _scaled(cell.stereo_geometry(), calibration.depth_scale(STEREO))
    intr = cell.intrinsics[STEREO]
    q0 = np.asarray(cell.joint_positions(), dtype=float)
    centres: list[np.ndarray] = []
    rejected: dict[str, int] = {}
    frames_used = 0
    for turn in params.wrist_turns_rad:
        cell.remove_target("marker")
        q = q0.copy()
        q[params.turn_joint] += turn
        move_arm(cell, q, motion)
        cell.hold_on_tip("marker", radius_m)
        frames = cell.frames_after([STEREO], cell.time + params.settle_s, params.frames_per_turn,
                                   params.settle_s + params.frame_timeout_s * params.frames_per_turn)[STEREO]
        fits = []
        for f in frames:
            fit, why = marker_in_stereo(f, intr, model, profile, radius_m, params.fit)
            if fit is None:
                rejected[why] = rejected.get(why, 0) + 1
            else:
                fits.append(fit.centre)
        if not fits:
            cell.remove_target("marker")
            raise CalibrationError(f"tcp: no marker fit on the tip at wrist turn {turn:+.2f} rad "
                                   f"(rejected: {rejected})")
        frames_used += len(fits)
        centres.append(np.mean(fits, axis=0))
    cell.remove_target("marker")
    mean = np.mean(centres, axis=0)
    spread = float(max(np.linalg.norm(c - mean) for c in centres))
    if spread > params.max_spread_m:
        raise CalibrationError(f"tcp: the marker's centre moved {1e3 * spread:.1f} mm between wrist turns "
                               f"(at most {1e3 * params.max_spread_m:.1f} mm): not held on the tip")
    optical_p_tip = mean - radius_m * axis_optical
    tool0_p_tip = tool0_T_optical[:3, :3] @ optical_p_tip + tool0_T_optical[:3, 3]
    return TcpResult(tool, _triple(optical_p_tip), _triple(tool0_p_tip), _triple(tool0_T_tip[:3, 3]),
                     frames_used, spread)


def _triple(v: np.ndarray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def apply_tcp(urdf_xml: str, tool0_p_tip_m: Optional[np.ndarray]) -> str:
    """The URDF with its ``tip`` frame moved (orientation kept) so that it lies at
    ``tool0_p_tip_m`` (m, tool0): the ``tip_joint`` origin changed; None: the URDF as it is.
    ConfigError if the URDF has no fixed chain tool0 -> tip."""
    if tool0_p_tip_m is None:
        return urdf_xml
    p = np.asarray(tool0_p_tip_m, dtype=float).reshape(3)
    model = UrdfModel.from_string(urdf_xml)
    root = ET.fromstring(urdf_xml)
    joint = next((j for j in root.findall("joint") if j.get("name") == "tip_joint"), None)
    if joint is None:
        raise ConfigError("apply_tcp: the URDF has no tip_joint")
    parent_el = joint.find("parent")
    parent = parent_el.get("link") if parent_el is not None else None
    if parent is None:
        raise ConfigError("apply_tcp: the URDF's tip_joint has no parent link")
    try:
        tool0_T_parent = chain_fixed_transform(model, "tool0", parent)
    except (KeyError, ValueError) as err:
        raise ConfigError(f"apply_tcp: no fixed chain tool0 -> {parent}: {err}") from err
    xyz = tool0_T_parent[:3, :3].T @ (p - tool0_T_parent[:3, 3])
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin", {"rpy": "0 0 0"})
    origin.set("xyz", " ".join(repr(float(v)) for v in xyz))
    return "<?xml version=\"1.0\"?>\n" + ET.tostring(root, encoding="unicode") + "\n"
