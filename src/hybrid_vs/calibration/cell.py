"""What the calibration procedure needs of a cell, simulated or real (:class:`Cell`).

The procedure (``hybrid_vs.calibration.procedure``) drives the cell through this interface only:
it reads camera frames, joint states and the sensors' driver-given geometry, moves the arm, and
asks for the calibration targets to be placed or taken away (by the simulator, or on a real cell
by the operator). ``hybrid_vs.sim.calibration_cell.SimCell`` is the simulated side.
"""
from __future__ import annotations

from typing import Mapping, Optional, Protocol, Sequence

import numpy as np

from hybrid_vs.arm.trajectory import ArmLimits, Trajectory
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.types import Vector
from hybrid_vs.urdf_chain import UrdfModel


class CalibrationError(RuntimeError):
    """The procedure cannot go on: a target unseen, too few views, no frames in time."""


class CellFrame(Protocol):
    """One camera frame: colour, and depth (Kinects, mm) or disparity (stereo, px)."""

    camera: str
    capture_time: float        # s, the cell's clock
    bgr: np.ndarray            # (H, W, 3) uint8
    depth_mm: Optional[np.ndarray]
    disparity: Optional[np.ndarray]


class DisparityGeometry(Protocol):
    """The stereo driver's DisparityImage fields: f (px), T (m) and the disparity range (px)."""

    f_px: float
    baseline_m: float
    min_disparity: float
    max_disparity: float


class Cell(Protocol):
    """A workcell as the calibration uses it. Times are the cell's clock (s); positions in
    ``world`` (m); joint positions in the arm's joint order (rad)."""

    intrinsics: Mapping[str, PinholeIntrinsics]   # camera name -> its camera_info's intrinsics
    urdf: UrdfModel                                # the robot description (nominal kinematics)
    limits: ArmLimits
    seed: Optional[int]                            # the simulator's seed (None on a real cell)

    @property
    def time(self) -> float: ...

    def stereo_geometry(self) -> DisparityGeometry: ...

    def frames_after(self, cameras: Sequence[str], since: float, count: int,
                     timeout_s: float) -> dict[str, list[CellFrame]]:
        """``count`` frames of each camera captured after ``since``; CalibrationError after
        ``timeout_s`` of the cell's time."""

    def joint_state_at(self, stamp: float) -> np.ndarray:
        """The latest joint positions at or before ``stamp``; CalibrationError if none."""

    def joint_positions(self) -> np.ndarray:
        """The arm's joint positions now."""

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        """The tool tip in world for joint positions ``q`` (the nominal kinematics)."""

    def command_trajectory(self, traj: Trajectory) -> None:
        """Send a joint trajectory; CommandRefused when the controller refuses it."""

    def wait_until_still(self, timeout_s: float) -> None:
        """Return when the arm has come to rest; CalibrationError after ``timeout_s``."""

    def jump_arm(self, q: np.ndarray) -> None:
        """Set the arm at ``q`` at once (a simulator only; a real cell raises CalibrationError)."""

    def has_target(self, name: str) -> bool:
        """Whether the cell has the calibration target ``name`` ('marker', 'ball', ...)."""

    def place_target(self, name: str, position_world: Vector) -> None:
        """Put the target ``name`` with its centre at ``position_world``."""

    def remove_target(self, name: str) -> None:
        """Take the target ``name`` out of every camera's view."""
