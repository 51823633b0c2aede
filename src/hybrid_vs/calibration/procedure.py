"""The sensors' extrinsic calibration as the paper does it, on any cell (simulated or real).

1. Kinects (eye-to-hand): the arm is stowed out of view, the spherical marker is placed at
   locations spread across the workspace; at each, every Kinect's colour image is segmented
   (the ``marker`` Lab profile), the marker's depth pixels are back-projected with the camera's
   intrinsics and a sphere of the known radius is fitted (centre on the colour blob's ray, see
   MarkerFitParams); Procrustes between corresponding centres gives each Kinect in the reference
   Kinect's frame, and the AprilGrid on the table, detected in the reference Kinect's colour
   image, gives the reference Kinect in ``world`` (the paper's method, ``registration='rigid'``).
   By default (``'bundle'``) that is the start of one fit of every Kinect's pose and depth
   correction over every marker sighting, the AprilGrid in each Kinect as the scale
   (:mod:`hybrid_vs.calibration.bundle`).
2. Stereo (eye-in-hand): with the marker still in front of the arm, the arm visits poses that
   keep it in the stereo sensor's range; the marker's centre from the disparity image and the
   arm's forward kinematics (joint states through the URDF) give ``tool0_T_optical``
   (:func:`hybrid_vs.calibration.solve.hand_eye`).

Only what a real cell gives is used: camera images, the cameras' intrinsics (camera_info), the
stereo driver's f, T and disparity range, joint states and the URDF; the simulator's true sensor
poses are never read. What limits the rigid result is each sensor's depth scale error (the
Kinects' systematic distortion, the stereo's factory baseline): a rigid registration absorbs it
into a shift along the optical axis; the bundle fit measures the Kinects' (their depth
corrections) and the scaled hand-eye the stereo's. The report gives each and, for the Kinects,
a check against the AprilGrid where they see it.

    python -m hybrid_vs.sim.calibration_cell --output config/calibration.yaml --seed 7 --report
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

import cv2
import numpy as np
from scipy.stats import qmc

from hybrid_vs.arm.trajectory import CommandRefused, rest_to_rest
from hybrid_vs.calibration.bundle import BundleParams, fit_kinects
from hybrid_vs.calibration.cell import CalibrationError, Cell, CellFrame, DisparityGeometry
from hybrid_vs.calibration.io import CalibratedFrame, Calibration, save_calibration
from hybrid_vs.calibration.solve import (
    AprilGrid,
    AprilGridDetection,
    HandEyeFit,
    SphereFit,
    fit_sphere,
    fit_sphere_on_ray,
    hand_eye,
    procrustes,
    similarity_scale,
)
from hybrid_vs.config import load_config
from hybrid_vs.description import KINECT_NAMES
from hybrid_vs.kinematics import IKSolver, pose_error
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.depth_correction import NO_CORRECTION, DepthCorrection
from hybrid_vs.perception.points import points_from_depth, points_from_disparity
from hybrid_vs.perception.segmentation import LabProfile, Segmentation, load_profiles, segment
from hybrid_vs.perception.trackers import Detection, StereoTracker, TrackerParams
from hybrid_vs.transforms import invert, make_transform, rot_y, rot_z
from hybrid_vs.types import Vector
from hybrid_vs.urdf_chain import chain_fixed_transform

__all__ = [
    "CalibrationError",
    "MarkerFitParams",
    "KinectCalibrationParams",
    "StereoCalibrationParams",
    "CalibrationParams",
    "KinectResult",
    "StereoResult",
    "CalibrationResult",
    "marker_locations",
    "stereo_views",
    "marker_in_kinect",
    "marker_in_stereo",
    "robust_marker_fit",
    "move_arm",
    "calibrate",
    "board_pose",
    "residual_table",
    "write_result",
]

REFERENCE_KINECT = "kinect1"
# how the Kinects are registered: the paper's rigid registration, or the bundle fit with depth
# corrections (hybrid_vs.calibration.bundle)
REGISTRATIONS = ("rigid", "bundle")
STEREO = "stereo"
# glossy targets whose stereo centre offset calibration measures, and their radii (m, as made)
GLOSSY_PROFILES = ("ball",)
MARKER_RADIUS_M = 0.05   # the spherical marker's radius as made (m); the simulator builds it so
# The arm folded up under the gantry (tip at about (-0.09, 0.15, 1.05) m in world), out of the
# Kinects' views of the workspace (rad).
STOW_Q = (-0.98, 1.06, -2.52, -0.17, 0.73, -1.15)


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class MarkerFitParams:
    """How the marker's centre is measured in one image (segmentation, points, robust fit).

    method: 'ray' puts the centre on the ray through the colour blob's centroid and fits only
        its range to the points (known radius); 'sphere' fits the centre freely (known radius).
        On the Kinects' ~20 px blobs the depth near the blob's rim is smeared (over-smoothing,
        lateral jitter), which moves a free fit sideways by 1-40 mm, while the blob's centroid
        is good to ~1 mm: 'ray' there. The stereo sensor sees the marker large but partly behind
        the tool tip, which biases the centroid: 'sphere' there.
    erode_px: the mask is eroded by this (px) before its points are taken (rim pixels mix the
        marker's depth with the background's). min_points: fewer points rejects the view.
    max_rms_m: a fit whose rms distance from the sphere exceeds this (m) is rejected.
    outlier_sigmas / outlier_floor_m: points farther from the fitted surface than
        max(outlier_sigmas * robust sigma, outlier_floor_m) (m) are dropped and the fit
        repeated, at most ``iterations`` times.
    min_area_ratio / max_area_ratio ('ray' only): the blob's area over the area of the whole
        marker at the fitted range; outside, the marker is partly hidden (or merged with
        something orange) and its centroid is off: rejected.
    border_px: a blob within this of the image border is cut off: rejected.
    """

    method: str = "ray"
    erode_px: int = 1
    min_points: int = 15
    max_rms_m: float = 0.015
    outlier_sigmas: float = 3.0
    outlier_floor_m: float = 0.004
    iterations: int = 6
    min_area_ratio: float = 0.88
    max_area_ratio: float = 1.25
    border_px: int = 2

    def __post_init__(self) -> None:
        if self.method not in ("ray", "sphere"):
            raise ValueError(f"MarkerFitParams.method: {self.method!r} is not 'ray' or 'sphere'")


@dataclass(frozen=True)
class KinectCalibrationParams:
    """The Kinects' part: marker locations and what a registration needs.

    n_locations: marker locations (a scrambled Halton pattern from ``pattern_seed`` in the box
    ``x_range_m`` x ``y_range_m`` x ``z_range_m``, world, m). frames_per_location: frames per
    Kinect at each location (centres averaged). min_common_locations: fewest locations seen by a
    Kinect and the reference for its registration. max_pair_residual_m: after a first
    registration, pairs farther apart than this (m) are dropped one by one (gross errors).
    board_frames: frames of each Kinect averaged before the AprilGrid is detected in it.
    frame_timeout_s: simulated time to wait for the frames of one location (s). settle_s: only
    frames stamped at least this long after the marker was placed are used (s): a driver's stamp
    is off the exposure by some milliseconds, so a frame stamped just after the placement may
    show the marker where it was. registration: 'rigid', the paper's method (each Kinect
    registered rigidly onto the reference's centres), or 'bundle' (every Kinect's pose and depth
    correction in one fit, :mod:`hybrid_vs.calibration.bundle`, with ``bundle``'s weights; the
    rigid registration is its start). stow_q: joint
    positions (rad) the arm is moved to for this part, folded up under the gantry out of the
    Kinects' views (at home it hides 12 of 48 locations from kinect2, 6 from kinect3); None
    leaves it where it is.
    """

    reference: str = REFERENCE_KINECT
    n_locations: int = 24
    x_range_m: tuple[float, float] = (-0.5, 0.6)
    y_range_m: tuple[float, float] = (-0.6, 0.6)
    z_range_m: tuple[float, float] = (0.25, 0.95)
    pattern_seed: int = 0
    frames_per_location: int = 1
    min_common_locations: int = 5
    max_pair_residual_m: float = 0.06
    board_frames: int = 1
    frame_timeout_s: float = 2.0
    settle_s: float = 0.1
    stow_q: Optional[tuple[float, ...]] = STOW_Q
    fit: MarkerFitParams = field(default_factory=MarkerFitParams)
    registration: str = "bundle"
    bundle: BundleParams = field(default_factory=BundleParams)

    def __post_init__(self) -> None:
        if self.registration not in REGISTRATIONS:
            raise ValueError(f"KinectCalibrationParams.registration: {self.registration!r} is not one of "
                             f"{list(REGISTRATIONS)}")


# The stereo views: (yaw about world z, pitch about world y, roll about the optical axis) of the
# sensor relative to its home orientation (deg), the marker's direction off the optical axis
# (horizontal, vertical; deg) and the sensor-to-centre distance (m). Rotations about three axes
# and the marker at different places in the image (see hand_eye); consecutive views are close.
STEREO_VIEWS: tuple[tuple[float, float, float, float, float, float], ...] = (
    (0.0, 0.0, 0.0, -9.0, -3.0, 0.365),
    (20.0, 0.0, 20.0, 9.0, -3.5, 0.345),
    (10.0, 15.0, -25.0, -9.0, 3.5, 0.385),
    (-15.0, 12.0, 30.0, 9.0, 3.0, 0.35),
    (-22.0, -5.0, -15.0, -9.0, -3.0, 0.38),
    (-8.0, -15.0, 35.0, 9.0, 3.0, 0.365),
    (15.0, -12.0, -35.0, -9.0, -3.5, 0.345),
    (22.0, 8.0, 0.0, 0.0, 3.5, 0.385),
    (0.0, 18.0, 10.0, 9.0, -3.5, 0.35),
    (-20.0, 15.0, -30.0, -9.0, 0.0, 0.38),
    (0.0, -18.0, -10.0, 0.0, 3.5, 0.36),
    (12.0, 0.0, 40.0, 9.0, 0.0, 0.345),
)
# Their spread matters: the mount's rotation is found from how the marker's position in the
# sensor varies (here +/- 6 cm across, 4 cm in depth), its translation from the arm's rotations.
# The marker (8 deg in radius at 0.35 m) stays 2 deg inside the 45 x 31 deg view despite a mount
# error of ~1 deg; the nearest surface stays ~1.5 cm beyond the touch tip.


@dataclass(frozen=True)
class StereoCalibrationParams:
    """The stereo sensor's part (hand-eye).

    marker_world: where the marker is held still (world, m), in front of the arm's home pose.
    n_poses: arm poses, the first of :data:`STEREO_VIEWS` (at most its length). min_poses: fewest
    usable poses. use_depth_scale: the hand-eye is always solved twice, rigid and with a depth
    scale factor of the sensor (a wrong factory baseline); True (the default) writes the mount
    of the fit with the scale (nearer the true mount) and the scale with it (calibration.yaml's
    ``depth_scales``, which the stereo tracker applies); False writes the rigid mount, which
    absorbs a scale error into its translation and so is right only near the calibration
    distance (the hand-eye views are 0.345-0.385 m from the marker).
    frames_per_pose: frames at each pose whose marker centres are averaged (the arm is still, so
    they differ by the sensor's noise only). fit: the marker fit ('sphere': the tool tip hides
    part of the marker, see MarkerFitParams; far more points than a Kinect gets).
    frame_timeout_s: simulated time to wait for a fresh frame or the end of a move (s).
    settle_s: only frames stamped at least this long after the arm came to rest (or the target
    was placed) are used (s), as for the Kinects.
    """

    marker_world: tuple[float, float, float] = (0.0, 0.0, 0.60)
    n_poses: int = 10
    min_poses: int = 4
    use_depth_scale: bool = True
    frames_per_pose: int = 1
    frame_timeout_s: float = 2.0
    settle_s: float = 0.1
    offset_frames: int = 8         # frames per pose averaged to measure a glossy target's centre offset
    fit: MarkerFitParams = field(default_factory=lambda: MarkerFitParams(method="sphere", erode_px=2, min_points=200,
                                                                        max_rms_m=0.006, outlier_floor_m=0.006))

    def __post_init__(self) -> None:
        if not 1 <= self.n_poses <= len(STEREO_VIEWS):
            raise ValueError(f"StereoCalibrationParams.n_poses: {self.n_poses} is not in [1, {len(STEREO_VIEWS)}]")


@dataclass(frozen=True)
class CalibrationParams:
    """The whole procedure: marker radius (m), the AprilGrid and where it lies on the table
    (centre xy in world, m; yaw about z, rad), the Lab profile name, how the arm moves, and both
    parts.

    motion: 'trajectory' (joint trajectories through the controller and its checks, as the
    driver would take them) or 'jump' (the arm is set at each goal: quicker, for tests).
    speed_fraction: the fraction of the joint velocity / acceleration and TCP speed limits a
    move's peak uses. move_timeout_s: simulated time a move may take beyond its planned
    duration (s).
    """

    marker_radius_m: float = MARKER_RADIUS_M
    grid: AprilGrid = field(default_factory=AprilGrid)
    board_xy_m: tuple[float, float] = (0.0, 0.0)
    board_yaw_rad: float = 0.0
    profile: str = "marker"
    motion: str = "trajectory"
    speed_fraction: float = 0.9
    move_timeout_s: float = 5.0
    kinect: KinectCalibrationParams = field(default_factory=KinectCalibrationParams)
    stereo: StereoCalibrationParams = field(default_factory=StereoCalibrationParams)

    def __post_init__(self) -> None:
        if self.motion not in ("trajectory", "jump"):
            raise ValueError(f"CalibrationParams.motion: {self.motion!r} is not 'trajectory' or 'jump'")
        if not 0.0 < self.speed_fraction <= 1.0:
            raise ValueError(f"CalibrationParams.speed_fraction: {self.speed_fraction} is not in (0, 1]")


def calibration_params(locations: int = KinectCalibrationParams.n_locations,
                       poses: int = StereoCalibrationParams.n_poses,
                       pattern_seed: int = KinectCalibrationParams.pattern_seed,
                       motion: str = CalibrationParams.motion,
                       use_depth_scale: bool = StereoCalibrationParams.use_depth_scale,
                       frames_per_location: int = KinectCalibrationParams.frames_per_location,
                       frames_per_pose: int = StereoCalibrationParams.frames_per_pose,
                       registration: str = KinectCalibrationParams.registration) -> CalibrationParams:
    """The procedure's parameters with the numbers a user sets (the command line's, the
    calibrate.launch node's): marker locations, stereo poses, the location pattern's seed, how
    the arm moves, which stereo mount is written, the frames averaged at each marker
    location and each stereo pose, and how the Kinects are registered. ValueError on a bad one."""
    for name, count in (("locations", locations), ("frames_per_location", frames_per_location),
                        ("frames_per_pose", frames_per_pose)):
        if count < 1:
            raise ValueError(f"{name}: {count} is not a positive count")
    return CalibrationParams(
        motion=motion,
        kinect=KinectCalibrationParams(n_locations=locations, pattern_seed=pattern_seed,
                                       frames_per_location=frames_per_location, registration=registration),
        stereo=StereoCalibrationParams(n_poses=poses, use_depth_scale=use_depth_scale,
                                       frames_per_pose=frames_per_pose))


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------

@dataclass
class KinectResult:
    """One Kinect: ``world_T_optical`` (4x4), the rms residual of its registration (m; for the
    reference, over every registration's pairs), the locations used and the per-pair residuals
    (m). ``board_check``: where a Kinect other than the reference sees the AprilGrid too, the
    difference (m, rad) between its registered pose and the pose the board gives it, an
    independent check of the registration (the board's pose is good to ~1 mm, 1 mrad).
    ``relative_scale``: the scale of the best similarity from the reference's centres onto its
    own (its depth scale over the reference's, 1 when they agree): a rigid registration absorbs a depth scale
    difference d into a shift of about d times the range along the optical axis, the main error
    of this method (the paper's ~3 cm). ``depth_correction``: the bundle fit's (the identity
    for the rigid registration)."""

    name: str
    world_T_optical: np.ndarray
    residual_m: float
    n_locations: int
    pair_residuals_m: list[float]
    board_check: Optional[tuple[float, float]] = None
    relative_scale: Optional[float] = None
    depth_correction: DepthCorrection = NO_CORRECTION


@dataclass
class StereoResult:
    """The stereo sensor: the hand-eye fit written (``fit``), the rigid one and the one with a
    depth scale factor (``scaled_fit.scale``: the factor that brings the sensor's points to the
    arm's kinematics, i.e. 1 / (its depth over the truth)), and the poses used (joint
    positions, rad)."""

    fit: HandEyeFit
    rigid_fit: HandEyeFit
    scaled_fit: HandEyeFit
    n_poses: int
    joint_positions: list[list[float]]


@dataclass
class CalibrationResult:
    """What the procedure found, and what it saw along the way: the simulator's seed, the
    reference Kinect, each sensor's result, the reference's board detection and pose, the marker
    locations (world, m) and which each Kinect measured, rejections by reason, simulated time (s)."""

    seed: Optional[int]
    reference: str
    kinects: dict[str, KinectResult]
    stereo: StereoResult
    board: AprilGridDetection
    world_T_reference: np.ndarray
    locations: np.ndarray
    seen: dict[str, list[bool]]
    rejected: dict[str, dict[str, int]]
    sim_time_s: float
    # measured visible-surface -> centre offsets (m): {sensor: {profile: m}}; per view, below
    center_offsets_m: dict = field(default_factory=dict)
    center_offset_views_m: dict = field(default_factory=dict)

    def calibration(self) -> Calibration:
        """The result as calibration_io frames (source 'calibrated', residuals in m)."""
        frames = [CalibratedFrame("world", f"{k}_ir_optical_frame", r.world_T_optical, float(r.residual_m))
                  for k, r in self.kinects.items()]
        frames.append(CalibratedFrame("tool0", "stereo_optical_frame", self.stereo.fit.tool0_T_optical,
                                      float(self.stereo.fit.rms_m)))
        scaled = self.stereo.fit is self.stereo.scaled_fit
        scales = {"stereo": float(self.stereo.scaled_fit.scale)} if scaled else {}
        corrections = {k: r.depth_correction for k, r in self.kinects.items() if not r.depth_correction.is_identity}
        return Calibration("calibrated", frames, dict(self.center_offsets_m), scales, corrections)

    def report(self) -> dict:
        """A JSON-able summary: residuals (m), counts, the board detection, the hand-eye fit."""
        cov = self.stereo.fit.covariance
        return {
            "kinects": {k: {"residual_m": r.residual_m, "n_locations": r.n_locations,
                            "max_pair_residual_m": max(r.pair_residuals_m) if r.pair_residuals_m else None,
                            "board_check_m": None if r.board_check is None else r.board_check[0],
                            "board_check_rad": None if r.board_check is None else r.board_check[1],
                            "relative_depth_scale": r.relative_scale,
                            "depth_correction": r.depth_correction.to_dict()}
                        for k, r in self.kinects.items()},
            "stereo": {"residual_m": self.stereo.fit.rms_m, "n_poses": self.stereo.n_poses,
                       "depth_scale": 1.0 / self.stereo.scaled_fit.scale,
                       "depth_scale_std": float(math.sqrt(self.stereo.scaled_fit.covariance[9, 9])),
                       "rigid_vs_scaled_mount_m": pose_error(self.stereo.rigid_fit.tool0_T_optical,
                                                             self.stereo.scaled_fit.tool0_T_optical)[0],
                       "written": "scaled" if self.stereo.fit is self.stereo.scaled_fit else "rigid",
                       "pose_residuals_m": [float(v) for v in self.stereo.fit.residuals_m],
                       "marker_world": [float(v) for v in self.stereo.fit.marker_world],
                       "std_rotation_rad": float(math.sqrt(np.trace(cov[:3, :3]))),
                       "std_translation_m": float(math.sqrt(np.trace(cov[3:6, 3:6]))),
                       "condition": self.stereo.fit.condition},
            "board": {"n_tags": self.board.n_tags, "n_corners": self.board.n_corners,
                      "reprojection_rms_px": self.board.reprojection_rms_px},
            "marker_locations": len(self.locations),
            "seen": {k: int(sum(v)) for k, v in self.seen.items()},
            "rejected": self.rejected,
            "sim_time_s": self.sim_time_s,
            "center_offsets_m": self.center_offsets_m,
            "center_offset_views_m": self.center_offset_views_m,
            "seed": self.seed,
        }


# ----------------------------------------------------------------------------------------------
# Geometry of the procedure
# ----------------------------------------------------------------------------------------------

def marker_locations(params: KinectCalibrationParams) -> np.ndarray:
    """(n_locations, 3) marker locations (world, m): a scrambled Halton sequence from
    ``pattern_seed`` scaled into the box, evenly spread and the same for a seed."""
    if params.n_locations < 3:
        raise ValueError(f"n_locations: need at least 3, got {params.n_locations}")
    unit = qmc.Halton(d=3, scramble=True, seed=params.pattern_seed).random(params.n_locations)
    lo = np.array([params.x_range_m[0], params.y_range_m[0], params.z_range_m[0]])
    hi = np.array([params.x_range_m[1], params.y_range_m[1], params.z_range_m[1]])
    return lo + unit * (hi - lo)


def stereo_views(marker_world: Vector, home_world_T_optical: np.ndarray,
                 n: int) -> list[np.ndarray]:
    """The first ``n`` of :data:`STEREO_VIEWS` as planned ``world_T_optical`` poses (4x4) of the
    stereo sensor that see the marker at ``marker_world`` (m); orientations relative to the
    sensor's home orientation ``home_world_T_optical`` turned to face the marker."""
    m = np.asarray(marker_world, dtype=float)
    home = np.asarray(home_world_T_optical, dtype=float)
    # Turn the home orientation so that its optical axis points at the marker.
    z0 = home[:3, 2]
    z1 = m - home[:3, 3]
    z1 /= np.linalg.norm(z1)
    axis = np.cross(z0, z1)
    angle = math.atan2(np.linalg.norm(axis), float(z0 @ z1))
    turn = np.eye(3) if np.linalg.norm(axis) < 1e-12 else cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)[0]
    base = turn @ home[:3, :3]
    poses = []
    for yaw, pitch, roll, off_u, off_v, dist in STEREO_VIEWS[:n]:
        rot = rot_z(math.radians(yaw)) @ rot_y(math.radians(pitch)) @ base @ rot_z(math.radians(roll))
        direction = np.array([math.tan(math.radians(off_u)), math.tan(math.radians(off_v)), 1.0])
        direction /= np.linalg.norm(direction)
        poses.append(make_transform(rot, m - rot @ (dist * direction)))
    return poses


# ----------------------------------------------------------------------------------------------
# Measuring the marker in one frame
# ----------------------------------------------------------------------------------------------

def _eroded(mask: np.ndarray, erode_px: int) -> np.ndarray:
    if erode_px <= 0:
        return mask
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * erode_px + 1, 2 * erode_px + 1))
    return cv2.erode(mask, kernel)


def robust_marker_fit(points: np.ndarray, radius_m: float, params: MarkerFitParams,
                      ray: Optional[np.ndarray] = None) -> tuple[Optional[SphereFit], str]:
    """The marker's centre from its points (m, optical frame): points farther than a radius
    from the median depth are dropped, then a known-radius sphere is fitted (on ``ray`` from the
    optical centre when given, else free on the far side from the camera) and points off its
    surface are trimmed until none is. Returns (fit, '') or (None, why it was rejected:
    'few_points', 'degenerate', 'rms')."""
    if len(points) < params.min_points:
        return None, "few_points"
    pts = points[np.abs(points[:, 2] - np.median(points[:, 2])) <= radius_m]
    fit = None
    for _ in range(max(1, params.iterations)):
        if len(pts) < params.min_points:
            return None, "few_points"
        try:
            fit = (fit_sphere_on_ray(pts, radius_m, ray) if ray is not None
                   else fit_sphere(pts, radius_m, viewpoint=np.zeros(3)))
        except ValueError:
            return None, "degenerate"
        res = np.linalg.norm(pts - fit.centre, axis=1) - radius_m
        sigma = 1.4826 * float(np.median(np.abs(res - np.median(res))))
        keep = np.abs(res) <= max(params.outlier_sigmas * sigma, params.outlier_floor_m)
        if keep.all():
            break
        pts = pts[keep]
    if fit is None or fit.n < params.min_points:
        return None, "few_points"
    if fit.rms_m > params.max_rms_m:
        return None, "rms"
    return fit, ""


def _measure(seg: Optional[Segmentation], points_of: Callable[[np.ndarray], np.ndarray], intr: PinholeIntrinsics,
             radius_m: float, params: MarkerFitParams) -> tuple[Optional[SphereFit], str]:
    if seg is None:
        return None, "not_seen"
    x, y, w, h = cv2.boundingRect(seg.mask)
    b = params.border_px
    if x <= b or y <= b or x + w >= intr.width - b or y + h >= intr.height - b:
        return None, "border"
    points = points_of(_eroded(seg.mask, params.erode_px))
    ray = None
    if params.method == "ray":
        ray = intr.backproject(seg.centroid_px[0], seg.centroid_px[1], 1.0)
    fit, why = robust_marker_fit(points, radius_m, params, ray)
    if fit is not None and params.method == "ray":
        z = float(fit.centre[2])
        expected = math.pi * intr.fx * intr.fy * radius_m ** 2 / max(z * z - radius_m ** 2, 1e-12)
        ratio = seg.area_px / expected
        if not params.min_area_ratio <= ratio <= params.max_area_ratio:
            return None, "occluded"
    return fit, why


def marker_in_kinect(frame: CellFrame, intr: PinholeIntrinsics, profile: LabProfile, radius_m: float,
                     params: MarkerFitParams) -> tuple[Optional[SphereFit], str]:
    """The marker's centre (m, the Kinect's optical frame) in one Kinect frame: the colour image
    segmented with ``profile``, its depth pixels (depth_mm > 0 under the eroded mask)
    back-projected with ``intr``, then :func:`robust_marker_fit`. (fit, '') or (None, why)."""
    depth_mm = frame.depth_mm
    if depth_mm is None:
        return None, "no_depth"
    return _measure(segment(frame.bgr, profile), lambda mask: points_from_depth(depth_mm, mask, intr),
                    intr, radius_m, params)


def marker_in_stereo(frame: CellFrame, intr: PinholeIntrinsics, model: DisparityGeometry, profile: LabProfile,
                     radius_m: float, params: MarkerFitParams) -> tuple[Optional[SphereFit], str]:
    """The marker's centre (m, the left optical frame) in one stereo frame: the left image
    segmented, its disparities back-projected (z = f T / d for d in [min_disparity,
    max_disparity], 0 invalid; f, T from ``model``, cx, cy from ``intr``), then the fit."""
    disparity = frame.disparity
    if disparity is None:
        return None, "no_disparity"

    def points_of(mask: np.ndarray) -> np.ndarray:
        return points_from_disparity(disparity, mask, model.f_px, model.baseline_m, intr.cx, intr.cy,
                                     model.min_disparity, model.max_disparity)
    return _measure(segment(frame.bgr, profile), points_of, intr, radius_m, params)


def board_pose(params: CalibrationParams) -> np.ndarray:
    """world_T_board: the AprilGrid on the table top (z = 0), raised by its thickness."""
    x, y = params.board_xy_m
    return make_transform(rot_z(params.board_yaw_rad), (x, y, params.grid.thickness_m))


def _glossy_offsets(cell: Cell, params: CalibrationParams, stereo: StereoResult,
                    tracked: Sequence[str] = GLOSSY_PROFILES) -> tuple[dict, dict]:
    """The stereo tracker's centre offset for each glossy target in ``tracked`` (the ball), as a
    user measures it on the cell: the target sits on the marker's stand in place of the marker
    (its centre lower by the difference of the radii), the arm shows it to the sensor from the
    hand-eye poses, and for each view the offset is the known centre's distance beyond the
    visible surface's centroid along the viewing ray (the calibrated mount, the arm's nominal
    kinematics), averaged over ``offset_frames`` frames (a glossy surface's bias comes and goes).
    Returns ({'stereo': {profile: median m}}, {profile: [m per view]}); a profile whose
    prop the cell lacks, or that fewer than ``min_poses`` views saw, is left out."""
    sp = params.stereo
    tool0_solver = IKSolver(cell.urdf, "world", "tool0", calibrated=True)   # the arm as the cell models it
    model = cell.stereo_geometry()
    intr = cell.intrinsics[STEREO]
    profiles = load_profiles()
    trackers_cfg = load_config("targets").get("trackers", {})
    offsets: dict = {}
    views: dict = {}
    for name in tracked:
        if not cell.has_target(name):
            continue
        radius = glossy_radius_m(name)
        centre_world = np.asarray(stereo.fit.marker_world, dtype=float) - [0.0, 0.0, params.marker_radius_m - radius]
        cell.place_target(name, np.asarray(sp.marker_world, dtype=float) - [0.0, 0.0, params.marker_radius_m - radius])
        tracker_params = dataclasses.replace(TrackerParams.from_dict(trackers_cfg.get(name, {})).for_sensor(STEREO),
                                             center_offset_m=0.0)
        tracker = StereoTracker(profiles[name], tracker_params, stereo.fit.scale)   # 1.0 for the rigid fit
        found = []
        for q_goal in stereo.joint_positions:
            move_arm(cell, q_goal, params)
            per_frame = []
            frames = cell.frames_after([STEREO], cell.time + sp.settle_s, sp.offset_frames,
                                       sp.settle_s + sp.frame_timeout_s * sp.offset_frames)
            for frame in frames[STEREO]:
                if frame.disparity is None:
                    continue
                q = cell.joint_state_at(frame.capture_time)
                world_T_optical = tool0_solver.fk(q) @ stereo.fit.tool0_T_optical
                det = tracker.process(frame.bgr, frame.disparity, model.f_px, model.baseline_m, intr.cx, intr.cy,
                                      model.min_disparity, model.max_disparity, world_T_optical)
                if not isinstance(det, Detection):
                    continue
                seen = np.asarray(det.position_optical, dtype=float)
                known = (invert(world_T_optical) @ np.append(centre_world, 1.0))[:3]
                per_frame.append(float(np.dot(known - seen, seen / np.linalg.norm(seen))))
            if per_frame:
                found.append(float(np.mean(per_frame)))   # the pose's mean over its frames
        cell.remove_target(name)
        views[name] = found
        if len(found) >= sp.min_poses:
            offsets.setdefault("stereo", {})[name] = float(np.median(found))
    return offsets, views


def _board_views(cell: Cell, params: CalibrationParams,
                 cameras: Sequence[str]) -> dict[str, Optional[AprilGridDetection]]:
    """The AprilGrid in each Kinect's colour image (``board_frames`` frames averaged), or None."""
    n = max(1, params.kinect.board_frames)
    frames = cell.frames_after(cameras, cell.time + params.kinect.settle_s, n,
                               params.kinect.settle_s + params.kinect.frame_timeout_s)
    out: dict[str, Optional[AprilGridDetection]] = {}
    for name in cameras:
        image = np.mean([f.bgr.astype(np.float32) for f in frames[name]], axis=0)
        bgr = np.clip(np.rint(image), 0, 255).astype(np.uint8)
        out[name] = params.grid.detect_full(bgr, cell.intrinsics[name].K)
    return out


def _register(src: np.ndarray, dst: np.ndarray, min_pairs: int,
              max_residual_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Procrustes dst_T_src, dropping the worst pair while one exceeds ``max_residual_m``.
    Returns (dst_T_src, residuals (M,), kept index (M,))."""
    keep = np.arange(len(src))
    while True:
        fit = procrustes(src[keep], dst[keep])
        worst = int(np.argmax(fit.residuals_m))
        if fit.residuals_m[worst] <= max_residual_m or len(keep) <= min_pairs:
            return fit.dst_T_src, fit.residuals_m, keep
        keep = np.delete(keep, worst)


@dataclass
class KinectObservations:
    """What the Kinects' part measured: each Kinect's AprilGrid detection (or None), the marker
    locations asked for (world, m), each Kinect's marker centre at each (optical frame, m; NaN
    where not measured) and its rejections by reason."""

    boards: dict[str, Optional[AprilGridDetection]]
    locations: np.ndarray
    centres: dict[str, np.ndarray]
    rejected: dict[str, dict[str, int]]

    @property
    def seen(self) -> dict[str, list[bool]]:
        return {n: [bool(v) for v in np.all(np.isfinite(c), axis=1)] for n, c in self.centres.items()}


def measure_kinects(cell: Cell, params: CalibrationParams, profile: LabProfile) -> KinectObservations:
    """Detect the AprilGrid in every Kinect, then place the marker at each location and fit its
    centre in every Kinect's frames (averaged over ``frames_per_location``)."""
    kp = params.kinect
    names = list(KINECT_NAMES)
    cell.remove_target("marker")
    boards = _board_views(cell, params, names)
    locations = marker_locations(kp)
    centres = {n: np.full((len(locations), 3), np.nan) for n in names}
    rejected: dict[str, dict[str, int]] = {n: {} for n in names}
    for k, loc in enumerate(locations):
        cell.place_target("marker", loc)
        frames = cell.frames_after(names, cell.time + kp.settle_s, kp.frames_per_location,
                                   kp.settle_s + kp.frame_timeout_s)
        for name in names:
            fits = []
            for frame in frames[name]:
                fit, why = marker_in_kinect(frame, cell.intrinsics[name], profile, params.marker_radius_m, kp.fit)
                if fit is None:
                    rejected[name][why] = rejected[name].get(why, 0) + 1
                else:
                    fits.append(fit.centre)
            if fits:
                centres[name][k] = np.mean(fits, axis=0)
    cell.remove_target("marker")
    return KinectObservations(boards, locations, centres, rejected)


def _calibrate_kinects(cell: Cell, params: CalibrationParams, profile: LabProfile
                       ) -> tuple[dict[str, KinectResult], AprilGridDetection, np.ndarray, np.ndarray,
                                  dict[str, list[bool]], dict[str, dict[str, int]]]:
    if params.kinect.reference not in KINECT_NAMES:
        raise ValueError(f"reference: {params.kinect.reference!r} is not one of {list(KINECT_NAMES)}")
    obs = measure_kinects(cell, params, profile)
    results, board, world_T_ref = solve_kinects(obs, params)
    return results, board, world_T_ref, obs.locations, obs.seen, obs.rejected


def solve_kinects(obs: KinectObservations, params: CalibrationParams
                  ) -> tuple[dict[str, KinectResult], AprilGridDetection, np.ndarray]:
    """Each Kinect's pose from the observations: the reference's from its AprilGrid detection,
    the others' registered onto the reference's marker centres; with ``registration`` 'bundle'
    that is the start of the bundle fit, whose poses and corrections replace it. Returns (results
    by Kinect, the reference's board detection, world_T_reference as the board gives it)."""
    kp = params.kinect
    names = list(KINECT_NAMES)
    board = obs.boards[kp.reference]
    if board is None:
        raise CalibrationError(f"the AprilGrid is not seen by {kp.reference}")
    world_T_board = board_pose(params)
    world_T_ref = world_T_board @ invert(board.camera_T_board)
    centres, seen = obs.centres, obs.seen

    results: dict[str, KinectResult] = {}
    pooled: list[float] = []
    ref_seen = np.array(seen[kp.reference])
    for name in names:
        if name == kp.reference:
            continue
        common = np.flatnonzero(ref_seen & np.array(seen[name]))
        if len(common) < kp.min_common_locations:
            raise CalibrationError(f"{name}: only {len(common)} marker locations seen by it and {kp.reference} "
                                   f"(need {kp.min_common_locations})")
        src, dst = centres[name][common], centres[kp.reference][common]
        ref_T_cam, residuals, kept = _register(src, dst, kp.min_common_locations, kp.max_pair_residual_m)
        rms = float(np.sqrt(np.mean(residuals ** 2)))
        pooled.extend(float(r) for r in residuals)
        results[name] = KinectResult(name, world_T_ref @ ref_T_cam, rms, len(kept), [float(r) for r in residuals],
                                     relative_scale=similarity_scale(dst[kept], src[kept]))
    pooled_arr = np.asarray(pooled)
    results[kp.reference] = KinectResult(kp.reference, world_T_ref, float(np.sqrt(np.mean(pooled_arr ** 2))),
                                         int(ref_seen.sum()), [])
    if kp.registration == "bundle":
        _bundle(results, obs, params, world_T_board)
    for name, det in obs.boards.items():  # a check that needs no truth: the board seen by the others
        if det is not None and name != kp.reference:
            results[name].board_check = pose_error(results[name].world_T_optical,
                                                   world_T_board @ invert(det.camera_T_board))
    return {n: results[n] for n in names}, board, world_T_ref


def _bundle(results: dict[str, KinectResult], obs: KinectObservations, params: CalibrationParams,
            world_T_board: np.ndarray) -> None:
    """Replace the rigid registration's poses in ``results`` by the bundle fit's, with its
    depth corrections and residuals."""
    boards = {n: (None if det is None else det.camera_T_board) for n, det in obs.boards.items()}
    try:
        fit = fit_kinects(obs.centres, {n: r.world_T_optical for n, r in results.items()}, boards, world_T_board,
                          params.marker_radius_m, params.kinect.bundle)
    except ValueError as err:
        raise CalibrationError(f"the Kinects' bundle fit: {err}") from None
    for name, r in results.items():
        res = fit.residuals_m[name]
        used = res[np.isfinite(res)]
        r.world_T_optical = fit.world_T_optical[name]
        r.residual_m = fit.rms_m(name)
        r.n_locations = int(used.size)
        r.pair_residuals_m = [float(v) for v in used]
        r.depth_correction = fit.corrections[name]


def move_arm(cell: Cell, q_goal: Vector, params: CalibrationParams) -> None:
    """Bring the arm to rest at ``q_goal`` (rad): a rest-to-rest cubic joint trajectory whose
    duration keeps its peaks within ``speed_fraction`` of the limits (longer when the
    controller refuses it), or, with motion 'jump', set there."""
    q_goal = np.asarray(q_goal, dtype=float)
    if params.motion == "jump":
        cell.jump_arm(q_goal)
        return
    traj = rest_to_rest(cell.joint_positions(), q_goal, cell.limits, cell.tip_position, params.speed_fraction)
    for _ in range(4):
        try:
            cell.command_trajectory(traj)
            break
        except CommandRefused as err:
            refusal = err
            traj.times = traj.times * 1.5
    else:
        raise refusal
    duration = traj.duration
    cell.wait_until_still(duration + params.move_timeout_s)


def _calibrate_stereo(cell: Cell, params: CalibrationParams, profile: LabProfile,
                      q_home: np.ndarray) -> tuple[StereoResult, dict[str, int]]:
    sp = params.stereo
    tool0_T_design = chain_fixed_transform(cell.urdf, "tool0", "stereo_nominal_optical_frame")
    tool0_solver = IKSolver(cell.urdf, "world", "tool0", calibrated=True)   # the arm as the cell models it
    model = cell.stereo_geometry()
    intr = cell.intrinsics[STEREO]
    home_view = tool0_solver.fk(q_home) @ tool0_T_design
    cell.place_target("marker", sp.marker_world)
    move_arm(cell, q_home, params)
    rejected: dict[str, int] = {}
    poses, points, joints = [], [], []
    seed = q_home
    for view in stereo_views(sp.marker_world, home_view, sp.n_poses):
        q_goal = tool0_solver.solve(view @ invert(tool0_T_design), seed)
        if q_goal is None:
            rejected["unreachable"] = rejected.get("unreachable", 0) + 1
            continue
        try:
            move_arm(cell, q_goal, params)
        except CommandRefused:
            rejected["refused"] = rejected.get("refused", 0) + 1
            continue
        seed = q_goal
        frames = cell.frames_after([STEREO], cell.time + sp.settle_s, sp.frames_per_pose,
                                   sp.settle_s + sp.frame_timeout_s * sp.frames_per_pose)[STEREO]
        centres = []
        for frame in frames:
            fit, why = marker_in_stereo(frame, intr, model, profile, params.marker_radius_m, sp.fit)
            if fit is None:
                rejected[why] = rejected.get(why, 0) + 1
            else:
                centres.append(fit.centre)
        if not centres:
            continue
        q = cell.joint_state_at(frames[0].capture_time)
        poses.append(tool0_solver.fk(q))
        points.append(np.mean(centres, axis=0))
        joints.append([float(v) for v in q])
    if len(poses) < max(3, sp.min_poses):
        raise CalibrationError(f"stereo: only {len(poses)} usable arm poses (need {max(3, sp.min_poses)})")
    rigid = hand_eye(poses, points, tool0_T_design)
    scaled = hand_eye(poses, points, tool0_T_design, estimate_scale=True)
    cell.remove_target("marker")
    return StereoResult(scaled if sp.use_depth_scale else rigid, rigid, scaled, len(poses), joints), rejected


def calibrate(cell: Cell, params: CalibrationParams = CalibrationParams(),
              profile: Optional[LabProfile] = None) -> CalibrationResult:
    """Run the whole procedure on ``cell``, made ready for it (the AprilGrid on the table at
    :func:`board_pose`, the marker at hand, nothing else in view), and return the result. The
    arm starts at its home pose (the stereo views are planned from it), is stowed for the
    Kinects, and ends at the last stereo pose. ``profile`` defaults to ``params.profile`` of
    config/targets.yaml."""
    profile = profile if profile is not None else load_profiles()[params.profile]
    q_home = cell.joint_positions().copy()
    if params.kinect.stow_q is not None:
        move_arm(cell, params.kinect.stow_q, params)
    kinects, board, world_T_ref, locations, seen, rejected = _calibrate_kinects(cell, params, profile)
    stereo, stereo_rejected = _calibrate_stereo(cell, params, profile, q_home)
    rejected[STEREO] = stereo_rejected
    offsets, offset_views = _glossy_offsets(cell, params, stereo)
    return CalibrationResult(cell.seed, params.kinect.reference, kinects, stereo, board, world_T_ref, locations,
                             seen, rejected, cell.time, offsets, offset_views)


def glossy_radius_m(name: str) -> float:
    """The radius (m) of the glossy target ``name``, as config/replanner.yaml's goals give it."""
    return float(load_config("replanner")["goals"][name]["radius_m"])


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------

def residual_table(result: CalibrationResult) -> str:
    """A per-sensor table of the residuals (mm) and how much data each used."""
    lines = [f"{'frame':<28} {'parent':<6} {'residual':>9}  {'board check':>17}  {'scale':>7}  used"]
    for name, r in result.kinects.items():
        check = "reference" if name == result.reference else "-"
        if r.board_check is not None:
            check = f"{r.board_check[0] * 1000:5.1f}mm {math.degrees(r.board_check[1]):5.2f}deg"
        scale = "-" if r.relative_scale is None else f"{(r.relative_scale - 1.0) * 100:+5.2f}%"
        lines.append(f"{name + '_ir_optical_frame':<28} {'world':<6} {r.residual_m * 1000:7.1f}mm  {check:>17}  "
                     f"{scale:>7}  {r.n_locations} marker locations")
    st = result.stereo
    depth = f"{(1.0 / st.scaled_fit.scale - 1.0) * 100:+5.2f}%"
    lines.append(f"{'stereo_optical_frame':<28} {'tool0':<6} {st.fit.rms_m * 1000:7.1f}mm  {'-':>17}  {depth:>7}  "
                 f"{st.n_poses} arm poses")
    lines.append("residual: rms distance of corresponding marker centres after registration (reference: all "
                 "pairs; stereo: of the marker's world position over the arm poses); board check: registered "
                 "pose vs the AprilGrid seen by that Kinect; scale: its depth scale relative to the reference "
                 "(stereo: relative to the arm's kinematics)")
    lines.append(f"AprilGrid: {result.board.n_tags} tags, reprojection rms {result.board.reprojection_rms_px:.2f} px")
    return "\n".join(lines)


def write_result(result: CalibrationResult, params: CalibrationParams, output: Path,
                 report: Optional[str] = None) -> None:
    """Write the calibration to ``output``, print its residual table and, when ``report`` is not
    None, a JSON report (to ``report``, or next to ``output`` when it is '')."""
    save_calibration(result.calibration(), output,
                     header="# Sensor extrinsics published on /tf_static. source: calibrated = measured by\n"
                            "# scripts/calibrate (marker + AprilGrid + hand-eye); residual_m per frame.\n")
    print(residual_table(result))
    print(f"wrote {output}")
    if report is not None:
        report_path = Path(report) if report else output.with_suffix(".json")
        report_path.parent.mkdir(parents=True, exist_ok=True)
        data = result.report()
        data["params"] = _jsonable(asdict(params))
        report_path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {report_path}")


def _jsonable(value: object) -> object:
    """``value`` with numpy scalars turned into Python ones and tuples into lists (for JSON)."""
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return value

