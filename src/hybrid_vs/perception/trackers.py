"""ROS-free cores of the tracker nodes: colour segmentation -> 3D points -> one target position.

As in the paper (Sec. "Hybrid Object Tracking"): the target's pixels are found by Lab colour
thresholding, morphology and the largest blob (:mod:`hybrid_vs.perception.segmentation`); their
3D points (Kinect depth or wrist-stereo disparity) are averaged into a centre of mass, which is
moved along the viewing ray by ``center_offset_m`` (the visible surface of a solid lies in front of
its centre) and expressed in the world frame with the camera pose ``world_T_optical``.

A tracker never raises on what a frame contains: bad inputs and failures come back as a
:class:`NoDetection` with a reason from :data:`NO_DETECTION_REASONS`.

Also here: :class:`Frustum`, the view frustum of a camera, whose signed distance the Master uses
to switch between the eye-to-hand and eye-in-hand sensors.

Units: m, rad, px; stamps are not handled here.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional, Union

import cv2
import numpy as np

from hybrid_vs.config import ConfigError, as_float, load_config, reject_unknown
from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.perception.depth_correction import NO_CORRECTION, DepthCorrection
from hybrid_vs.perception.points import (
    CentroidParams,
    points_from_depth,
    points_from_disparity,
    target_points,
)
from hybrid_vs.perception.prediction import TargetFilter, prediction_params
from hybrid_vs.perception.segmentation import LabProfile, Segmentation, segment
from hybrid_vs.perception.self_filter import SelfFilter
from hybrid_vs.perception.surface import (
    SURFACE_MODELS,
    circle_centre,
    contour_rays,
    fit_plane,
    mask_rays,
    planar_centre,
    sphere_centre,
)

__all__ = [
    "NO_DETECTION_REASONS",
    "SENSOR_KINDS",
    "TrackerParams",
    "load_tracker_params",
    "Detection",
    "NoDetection",
    "TrackResult",
    "KinectTracker",
    "StereoTracker",
    "Frustum",
]

NO_DETECTION_REASONS = ("empty_mask", "no_valid_depth", "little_depth", "too_few_points", "bad_input")
"""Why a tracker found nothing: no blob of the colour; a blob but no valid depth in it; valid
depth on less of the blob than ``min_depth_fraction`` (mostly out of range); fewer valid points
than ``min_points`` (before or after outlier rejection); inputs that do not fit."""

SENSOR_KINDS = ("kinect", "stereo")
"""Sensor kinds that may override a target's tracker parameters in config/targets.yaml."""

_POSE_SHAPE = (4, 4)
_BGR_CHANNELS = 3


# ----------------------------------------------------------------------------------------------
# Parameters
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class TrackerParams:
    """Per-target parameters of a tracker (config/targets.yaml ``trackers:``).

    ``center_offset_m``: distance (m) from the centroid of the visible surface to the target's
    centre along the viewing ray, added away from the camera (for ``surface`` plane or circle:
    along the fitted plane's normal, from the plane of the visible surface to the target's
    reference; negative where that lies in front). For a sphere of radius r seen from
    one side the pixels' centroid lies about 2r/3 in front of its centre (0.0267 m for the
    0.04 m ball); 0 for flat targets.

    ``min_depth_fraction``: the fewest of the blob's pixels, as a fraction, that must have a
    valid depth (0: no such check). A target inside the sensor's range has depth over most of its
    blob; one mostly beyond it (the wrist stereo's 0.40 m) has depth only where something nearer
    bleeds into it, such as the tool in front of it, whose disparity block matching spreads over
    the target's pixels next to it: the 3D centre of those pixels is the tool's, fixed in the
    camera, and a servo that follows it never arrives.

    ``surface``: how the points become the centre, one of
    :data:`~hybrid_vs.perception.surface.SURFACE_MODELS`: ``points``, their (robust) centre of
    mass, the paper's; ``plane``, for a flat target, the area-weighted centre of the blob's pixels
    cast onto the plane fitted to the points (:mod:`hybrid_vs.perception.surface`), which the
    centre of mass misses toward the nearer side when the target is seen at an angle; ``circle``,
    for a flat circular target, the centre of the circle through the blob's outer contour on that
    plane, which also holds where part of the target is hidden (the tool in front of it);
    ``sphere``, for a sphere of ``radius_m``, the direction to its centre from the cone of its
    outer contour and the distance from its points, each on the sphere
    (:func:`~hybrid_vs.perception.surface.sphere_centre`), which also holds where the tool hides
    part of it or a highlight leaves part of it out of the colour profile; ``center_offset_m``
    then adds to the distance what a sensor's bias on the surface takes from it (0 by physics).

    ``self_filter``: the wrist stereo leaves the tool's own pixels, widened by the spread of its
    disparity, out of the blob (:mod:`hybrid_vs.perception.self_filter`; the StereoTracker is
    given the tool's silhouette). For a flat target that the tool touches (the mouth); not for a
    sphere's centre of mass (``points``), whose centre offset assumes its whole visible cap.

    ``rest_average``: the wrist stereo aims at a target at rest by the mean of its estimates over
    the target prediction's rest window (config/velocity_servo.yaml ``prediction``: the last
    0.6 s, slower than 3 cm/s), not by each, and at a moving one by each as it comes. For the
    ball, whose centre comes from a curved cap across many disparity planes, so that each frame's
    scatter (~2 mm along the axis) is noise that averages out; not for a flat target, which
    snaps to one or two planes whose error changes with the range as the tool comes in, so that
    a mean over the last 0.6 s only lags (the straw stopped short with it on dev build 3).

    ``kinect`` / ``stereo``: the parameters to use instead with that sensor kind (None: these),
    e.g. a centre offset that also takes out a sensor's depth bias on the target's material.
    In YAML they are mappings of overrides; :meth:`for_sensor` resolves them, and the trackers
    call it, so ``KinectTracker(profile, TrackerParams.from_dict(entry))`` uses the ``kinect``
    override of ``entry``.
    """

    min_points: int = 15            # fewest 3D points (after outlier rejection) for a detection
    robust: bool = True             # densest depth window (False: the paper's plain centre of mass)
    depth_window_m: float = 0.05    # width of that window (m): the target's depth extent
    center_offset_m: float = 0.0    # visible-surface centroid -> target centre along the ray (m)
    min_depth_fraction: float = 0.0  # fewest blob pixels with a valid depth, as a fraction (0: any)
    surface: str = "points"         # points (centre of mass), plane or circle (flat targets), sphere
    radius_m: float = 0.0           # the sphere's radius (m), for surface sphere (0: not a sphere)
    self_filter: bool = False       # the wrist stereo: leave out the tool's pixels (perception.self_filter)
    rest_average: bool = False      # the wrist stereo: a target at rest is the mean of its recent estimates
    kinect: Optional["TrackerParams"] = None   # resolved parameters for the Kinects
    stereo: Optional["TrackerParams"] = None   # resolved parameters for the wrist stereo

    def __post_init__(self) -> None:
        where = type(self).__name__
        if isinstance(self.min_points, bool) or not isinstance(self.min_points, int) or self.min_points < 1:
            raise ConfigError(f"{where}.min_points: {self.min_points!r} must be an integer >= 1")
        if not isinstance(self.robust, bool):
            raise ConfigError(f"{where}.robust: expected true/false, got {self.robust!r}")
        if as_float(self.depth_window_m, f"{where}.depth_window_m", 0.0) == 0.0:
            raise ConfigError(f"{where}.depth_window_m: {self.depth_window_m!r} must be > 0")
        as_float(self.center_offset_m, f"{where}.center_offset_m")
        as_float(self.min_depth_fraction, f"{where}.min_depth_fraction", 0.0, 1.0)
        if self.surface not in SURFACE_MODELS:
            raise ConfigError(f"{where}.surface: {self.surface!r} is not one of {', '.join(SURFACE_MODELS)}")
        if as_float(self.radius_m, f"{where}.radius_m", 0.0, 1.0) == 0.0 and self.surface == "sphere":
            raise ConfigError(f"{where}.radius_m: surface 'sphere' needs the sphere's radius (m), > 0")
        for kind in SENSOR_KINDS:
            sub = getattr(self, kind)
            if sub is not None and (not isinstance(sub, TrackerParams) or any(getattr(sub, k) is not None
                                                                                for k in SENSOR_KINDS)):
                raise ConfigError(f"{where}.{kind}: expected TrackerParams without overrides of its own")

    @classmethod
    def from_dict(cls, spec: Optional[Mapping[str, Any]], where: str = "TrackerParams") -> "TrackerParams":
        """Defaults overridden by ``spec`` (one ``trackers:`` entry); ``kinect`` / ``stereo``
        sub-mappings override keys for that sensor kind. An unknown key or a bad value raises
        ConfigError naming ``where`` and the key."""
        if spec is None:
            return cls()
        if not isinstance(spec, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(spec).__name__}")
        reject_unknown(spec, _SCALAR_FIELDS.keys() | set(SENSOR_KINDS), where)
        base = {k: v for k, v in spec.items() if k not in SENSOR_KINDS}
        kwargs = _scalar_kwargs(base, where)
        for kind in SENSOR_KINDS:
            override = spec.get(kind)
            if override is None:
                continue
            if not isinstance(override, Mapping):
                raise ConfigError(f"{where}.{kind}: expected a mapping, got {type(override).__name__}")
            reject_unknown(override, _SCALAR_FIELDS, f"{where}.{kind}")
            kwargs[kind] = cls(**_scalar_kwargs({**base, **override}, f"{where}.{kind}"))
        return cls(**kwargs)

    def for_sensor(self, sensor: str) -> "TrackerParams":
        """The parameters for sensor kind ``sensor`` ('kinect' or 'stereo'), without overrides."""
        if sensor not in SENSOR_KINDS:
            raise ValueError(f"TrackerParams.for_sensor: {sensor!r} is not one of {', '.join(SENSOR_KINDS)}")
        chosen = getattr(self, sensor)
        if chosen is not None:
            return chosen
        return dataclasses.replace(self, kinect=None, stereo=None)

    def centroid_params(self) -> CentroidParams:
        """The centroid part of these parameters."""
        return CentroidParams(self.min_points, self.robust, self.depth_window_m)


_SCALAR_FIELDS = {f.name: f.default for f in dataclasses.fields(TrackerParams) if f.name not in SENSOR_KINDS}


def _scalar_kwargs(spec: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Checked keyword arguments of TrackerParams' scalar fields from ``spec`` (ConfigError)."""
    kwargs: dict[str, Any] = {}
    for key, value in spec.items():
        default = _SCALAR_FIELDS[key]
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{where}.{key}: expected true/false, got {value!r}")
        elif isinstance(default, str):
            if not isinstance(value, str):
                raise ConfigError(f"{where}.{key}: expected a string, got {value!r}")
        elif isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ConfigError(f"{where}.{key}: expected an integer >= 1, got {value!r}")
            value = int(value)
        else:
            value = as_float(value, f"{where}.{key}")
        kwargs[key] = value
    return kwargs


def load_tracker_params(sensor: str, cfg: Optional[Mapping] = None) -> dict[str, TrackerParams]:
    """Tracker parameters of every profile, resolved for one sensor kind ('kinect' or 'stereo').

    ``cfg`` is config/targets.yaml (loaded when None). Its ``trackers:`` section must have one
    entry per profile (see :meth:`TrackerParams.from_dict`); a missing entry, an entry without a
    profile or an unknown key raise ConfigError.
    """
    if sensor not in SENSOR_KINDS:
        raise ConfigError(f"load_tracker_params: sensor {sensor!r} is not one of {', '.join(SENSOR_KINDS)}")
    cfg = load_config("targets") if cfg is None else cfg
    trackers = cfg.get("trackers")
    profiles = cfg.get("profiles") or {}
    if not isinstance(trackers, Mapping):
        raise ConfigError("targets.trackers: missing or not a mapping")
    for name in trackers:
        if name not in profiles:
            raise ConfigError(f"targets.trackers.{name}: no profile of that name")
    out: dict[str, TrackerParams] = {}
    for name in profiles:
        if name not in trackers:
            raise ConfigError(f"targets.trackers: missing '{name}' (one entry per profile)")
        out[name] = TrackerParams.from_dict(trackers[name], f"targets.trackers.{name}").for_sensor(sensor)
    return out


# ----------------------------------------------------------------------------------------------
# Results
# ----------------------------------------------------------------------------------------------

@dataclass
class Detection:
    """A target found in one frame.

    position_world (3,) and position_optical (3,): the target's centre (m) in the world and the
    camera's optical frame; n_points: 3D points averaged; area_px: the blob's area (px);
    centroid_px: the blob's image centroid (u, v) (px).
    """

    position_world: np.ndarray
    position_optical: np.ndarray
    n_points: int
    area_px: int
    centroid_px: tuple[float, float]


@dataclass
class NoDetection:
    """Nothing found: ``reason`` is one of :data:`NO_DETECTION_REASONS`, ``detail`` says more."""

    reason: str
    detail: str = ""

    def __post_init__(self) -> None:
        if self.reason not in NO_DETECTION_REASONS:
            raise ValueError(f"NoDetection.reason: {self.reason!r} is not one of {', '.join(NO_DETECTION_REASONS)}")


TrackResult = Union[Detection, NoDetection]


# ----------------------------------------------------------------------------------------------
# Input checks (each returns None or what is wrong)
# ----------------------------------------------------------------------------------------------

def _bgr_problem(bgr: Any) -> Optional[str]:
    if not isinstance(bgr, np.ndarray):
        return f"bgr: expected a numpy array, got {type(bgr).__name__}"
    if bgr.ndim != 3 or bgr.shape[2] != _BGR_CHANNELS or bgr.dtype != np.uint8:
        return f"bgr: expected a bgr8 image (H, W, 3) uint8, got {bgr.shape} {bgr.dtype}"
    if bgr.shape[0] == 0 or bgr.shape[1] == 0:
        return f"bgr: empty image {bgr.shape}"
    return None


def _image_problem(name: str, image: Any, shape: tuple[int, ...], dtypes: str) -> Optional[str]:
    if not isinstance(image, np.ndarray):
        return f"{name}: expected a numpy array, got {type(image).__name__}"
    if image.shape != shape:
        return f"{name}: shape {image.shape} != colour image {shape}"
    ok = (image.dtype == np.uint16 or np.issubdtype(image.dtype, np.floating)) if dtypes == "depth" \
        else np.issubdtype(image.dtype, np.floating)
    if not ok:
        return f"{name}: unsupported dtype {image.dtype}"
    return None


def _pose_problem(world_T_optical: Any) -> Optional[str]:
    try:
        pose = np.asarray(world_T_optical, dtype=np.float64)
    except (TypeError, ValueError) as err:
        return f"world_T_optical: not a numeric array ({err})"
    if pose.shape != _POSE_SHAPE:
        return f"world_T_optical: expected a 4x4 pose, got shape {pose.shape}"
    if not np.all(np.isfinite(pose)):
        return "world_T_optical: non-finite entries"
    return None


def _intrinsics_problem(intr: Any, shape: tuple[int, ...]) -> Optional[str]:
    try:
        size = (int(intr.width), int(intr.height))
        focal = (float(intr.fx), float(intr.fy), float(intr.cx), float(intr.cy))
    except (AttributeError, TypeError, ValueError) as err:
        return f"intr: not pinhole intrinsics ({err})"
    if size != (shape[1], shape[0]):
        return f"intr: size {size[0]}x{size[1]} != image {shape[1]}x{shape[0]}"
    if not (all(math.isfinite(v) for v in focal) and focal[0] > 0.0 and focal[1] > 0.0):
        return f"intr: bad focal lengths / principal point {focal}"
    return None


def _numbers_problem(**values: Any) -> Optional[str]:
    for name, value in values.items():
        if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
            return f"{name}: expected a number, got {value!r}"
        if not math.isfinite(float(value)):
            return f"{name}: {value!r} is not finite"
    return None


# ----------------------------------------------------------------------------------------------
# Segmentation on the target's region
# ----------------------------------------------------------------------------------------------

# ----------------------------------------------------------------------------------------------
# Trackers
# ----------------------------------------------------------------------------------------------

class _Tracker:
    """What the Kinect and stereo trackers share: segmentation and points -> a result."""

    sensor = ""   # the sensor kind whose overrides apply (set by the subclasses)

    def __init__(self, profile: LabProfile, params: Optional[TrackerParams] = None) -> None:
        """``profile``: the target's colour; ``params``: its tracker parameters (None: the
        defaults), resolved for this tracker's sensor kind (:meth:`TrackerParams.for_sensor`)."""
        self.profile = profile
        self.params = (params if params is not None else TrackerParams()).for_sensor(self.sensor)
        self._centroid_params = self.params.centroid_params()

    def _segment(self, bgr: np.ndarray) -> Union[Segmentation, NoDetection]:
        seg = segment(bgr, self.profile)
        if seg is None:
            return NoDetection("empty_mask", f"no '{self.profile.name}' blob of at least "
                                             f"{self.profile.min_area_px} px")
        return seg

    def _track(self, bgr: np.ndarray, points_of: Callable[[np.ndarray], np.ndarray], world_T_optical: np.ndarray,
               what: str, rays_of: Callable[[np.ndarray], np.ndarray],
               exclude: Optional[np.ndarray] = None) -> TrackResult:
        """Segment ``bgr``, take the blob's 3D points with ``points_of(mask)`` (optical frame, m)
        and finish; ``rays_of(mask)``: the rays (z = 1) that a flat target's surface model casts
        (:meth:`_rays`). ``exclude``: (H, W) bool, pixels left out of the blob (the tool's). A
        ValueError from either is a bad input."""
        seg = self._segment(bgr)
        if isinstance(seg, NoDetection):
            return seg
        if exclude is not None:
            seg = self._without(seg, exclude)
            if isinstance(seg, NoDetection):
                return seg
        try:
            points = points_of(seg.mask)
            rays = None if self.params.surface == "points" else rays_of(seg.mask)
        except ValueError as err:
            return NoDetection("bad_input", str(err))
        return self._finish(seg, points, world_T_optical, what, rays)

    def _without(self, seg: Segmentation, exclude: np.ndarray) -> Union[Segmentation, NoDetection]:
        """The blob less the pixels of ``exclude`` (its area and centroid again)."""
        mask = seg.mask.copy()
        mask[exclude] = 0
        moments = cv2.moments(mask, binaryImage=True)
        area = int(round(moments["m00"]))
        if area < self.profile.min_area_px:
            return NoDetection("empty_mask", f"the '{self.profile.name}' blob ({seg.area_px} px) has {area} px "
                                             f"outside the tool's pixels, under {self.profile.min_area_px}")
        return dataclasses.replace(seg, mask=mask, area_px=area,
                                   centroid_px=(moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]))

    def _finish(self, seg: Segmentation, points_optical: np.ndarray, world_T_optical: np.ndarray,
                what: str, rays: Optional[np.ndarray] = None) -> TrackResult:
        if points_optical.shape[0] == 0:
            return NoDetection("no_valid_depth", f"none of the blob's {seg.area_px} px has a valid {what}")
        if points_optical.shape[0] < self.params.min_depth_fraction * seg.area_px:
            return NoDetection("little_depth", f"{points_optical.shape[0]} of the blob's {seg.area_px} px have a "
                                               f"valid {what}, under min_depth_fraction "
                                               f"{self.params.min_depth_fraction:g}: mostly out of range")
        used = target_points(points_optical, self._centroid_params)   # as target_centroid averages them
        n_used = int(used.shape[0])
        centre = used.mean(axis=0) if n_used >= self._centroid_params.min_points else None
        if centre is None:
            return NoDetection("too_few_points", f"{n_used} usable points of {points_optical.shape[0]} "
                                                 f"(blob {seg.area_px} px) < min_points {self.params.min_points}")
        # the offset is along the viewing ray, or for a flat target along its plane's normal
        away = centre / float(np.linalg.norm(centre))
        if rays is not None and self.params.surface == "sphere":
            sphere = sphere_centre(used, rays, self.params.radius_m)
            if sphere is not None:
                centre, away = sphere
            else:   # too few contour points for a cone: the visible cap's centroid lies 2r/3 in front
                centre = centre + (2.0 * self.params.radius_m / 3.0) * away
        elif rays is not None:
            centre, normal = self._planar(used, rays, centre)
            if normal is not None:
                away = -normal                  # the normal faces the camera
        offset = self.params.center_offset_m
        if offset != 0.0:
            centre = centre + offset * away
        pose = np.asarray(world_T_optical, dtype=np.float64)
        position_world = pose[:3, :3] @ centre + pose[:3, 3]
        return Detection(position_world, centre, n_used, seg.area_px, seg.centroid_px)

    def _rays(self, mask: np.ndarray, fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
        """The rays (z = 1) that the surface model casts: the outer contour's for ``circle`` and
        ``sphere``, every pixel's for ``plane``."""
        if self.params.surface in ("circle", "sphere"):
            return contour_rays(mask, fx, fy, cx, cy)
        return mask_rays(mask, fx, fy, cx, cy)

    def _planar(self, used: np.ndarray, rays: np.ndarray,
                centre: np.ndarray) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """A flat target's centre on the plane of the points that the centroid averaged (``used``,
        :func:`target_points`): the blob's pixels (``rays``) weighted by their areas there, or
        for ``circle`` the circle through its outer contour (``rays`` then the contour's); and the
        plane's unit normal (toward the camera). (``centre``, None) where no plane or circle fits."""
        plane = fit_plane(used, self.params.min_points)
        if plane is None:
            return centre, None
        planar = circle_centre(plane, rays) if self.params.surface == "circle" else planar_centre(plane, rays)
        return (centre, None) if planar is None else (planar, plane.normal)


class KinectTracker(_Tracker):
    """A Kinect v2 (EtoH) tracker for one target: colour image + registered depth (mm)."""

    sensor = "kinect"

    def process(self, bgr: np.ndarray, depth_mm: np.ndarray, intr: "PinholeIntrinsics",
                world_T_optical: np.ndarray, depth_correction: DepthCorrection = NO_CORRECTION) -> TrackResult:
        """The target in one frame.

        Args:
            bgr: (H, W, 3) uint8 colour image registered to the depth image.
            depth_mm: (H, W) depth along the optical axis (mm): uint16 (0 = none) or float
                (0 / NaN = none).
            intr: intrinsics of the depth image (px), of size (W, H).
            world_T_optical: 4x4 pose of the depth camera's optical frame in the world (m).
            depth_correction: the camera's depth bias that calibration measured (calibration.yaml
                ``depth_corrections``), removed from the points before anything else.

        Returns:
            A :class:`Detection`, or a :class:`NoDetection` (never raises on the inputs' content).
        """
        problem = (_bgr_problem(bgr)
                   or _image_problem("depth_mm", depth_mm, bgr.shape[:2], "depth")
                   or _intrinsics_problem(intr, bgr.shape)
                   or _pose_problem(world_T_optical))
        if problem is not None:
            return NoDetection("bad_input", problem)
        return self._track(bgr, lambda mask: depth_correction.apply(points_from_depth(depth_mm, mask, intr)),
                           world_T_optical, "depth",
                           lambda mask: self._rays(mask, intr.fx, intr.fy, intr.cx, intr.cy))


class StereoTracker(_Tracker):
    """The wrist stereo (EinH) tracker for one target: left colour image + disparity (px).

    ``depth_scale``: the sensor's depth scale factor that calibration measured (calibration.yaml
    ``depth_scales``; 1.0: none), the factor that brings the driver's points onto the true ones.
    Points are proportional to the baseline, so it multiplies the DisparityImage's T."""

    sensor = "stereo"

    def __init__(self, profile: LabProfile, params: Optional[TrackerParams] = None, depth_scale: float = 1.0,
                 self_filter: Optional[SelfFilter] = None) -> None:
        """``self_filter``: the tool's pixels, left out of the target's blob where its
        parameters say ``self_filter`` (None: nothing left out)."""
        super().__init__(profile, params)
        self.depth_scale = as_float(depth_scale, "StereoTracker.depth_scale", 0.5, 2.0)
        self.self_filter = self_filter if self.params.self_filter else None
        self.rest = TargetFilter(prediction_params()) if self.params.rest_average else None

    def process(self, bgr: np.ndarray, disparity: np.ndarray, f_px: float, baseline_m: float,
                cx: float, cy: float, min_disparity: float, max_disparity: float,
                world_T_optical: np.ndarray, stamp_s: Optional[float] = None) -> TrackResult:
        """The target in one frame (averaged with the last ones where its parameters say
        ``rest_average`` and ``stamp_s``, the frame's capture time (s), is given).

        Args:
            bgr: (H, W, 3) uint8 left (rectified) colour image.
            disparity: (H, W) float disparity (px) aligned with ``bgr``; 0 / NaN = invalid.
            f_px, baseline_m: focal length (px) and baseline (m) of the DisparityImage.
            cx, cy: principal point of the left camera (px).
            min_disparity, max_disparity: the valid disparity range (px); 0 <= min (stereo_image_proc's
                default is 0, its invalid pixels below it).
            world_T_optical: 4x4 pose of the left camera's optical frame in the world (m).
            stamp_s: the frame's stamp (s), in increasing order from frame to frame.

        Returns:
            A :class:`Detection`, or a :class:`NoDetection` (never raises on the inputs' content).
        """
        problem = (_bgr_problem(bgr)
                   or _image_problem("disparity", disparity, bgr.shape[:2], "disparity")
                   or _pose_problem(world_T_optical)
                   or _numbers_problem(f_px=f_px, baseline_m=baseline_m, cx=cx, cy=cy,
                                       min_disparity=min_disparity, max_disparity=max_disparity))
        if problem is None and not (f_px > 0.0 and baseline_m > 0.0 and 0.0 <= min_disparity <= max_disparity):
            problem = (f"need f_px > 0, baseline_m > 0, 0 <= min_disparity <= max_disparity; got "
                       f"f_px={f_px}, baseline_m={baseline_m}, range [{min_disparity}, {max_disparity}]")
        if problem is not None:
            return NoDetection("bad_input", problem)
        exclude = None
        if self.self_filter is not None:
            exclude = self.self_filter.mask(bgr.shape[1], bgr.shape[0], float(f_px), float(f_px), float(cx), float(cy))
        result = self._track(bgr, lambda mask: points_from_disparity(
            disparity, mask, float(f_px), float(baseline_m) * self.depth_scale, float(cx), float(cy),
            float(min_disparity), float(max_disparity)), world_T_optical, "disparity",
            lambda mask: self._rays(mask, float(f_px), float(f_px), float(cx), float(cy)), exclude)
        if self.rest is None or stamp_s is None or not isinstance(result, Detection):
            return result
        self.rest.update(float(stamp_s), result.position_world)
        mean = self.rest.rest_position()
        if mean is None:
            return result
        optical_T_world = np.linalg.inv(np.asarray(world_T_optical, dtype=float))
        return dataclasses.replace(result, position_world=mean,
                                   position_optical=optical_T_world[:3, :3] @ mean + optical_T_world[:3, 3])


def with_measured_offset(params: TrackerParams, sensor: str, offset_m: Optional[float]) -> TrackerParams:
    """``params`` resolved for ``sensor``, with ``center_offset_m`` replaced by the offset that
    calibration measured for this target and sensor (m; None keeps config/targets.yaml's)."""
    resolved = params.for_sensor(sensor)
    return resolved if offset_m is None else dataclasses.replace(resolved, center_offset_m=float(offset_m))


# ----------------------------------------------------------------------------------------------
# View frustum
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Frustum:
    """A camera's view frustum, symmetric about its optical axis: full horizontal and vertical
    fields of view (rad) and the working depth range [z_min_m, z_max_m] (m) along the axis."""

    hfov_rad: float
    vfov_rad: float
    z_min_m: float
    z_max_m: float

    def __post_init__(self) -> None:
        for name in ("hfov_rad", "vfov_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value < math.pi):
                raise ValueError(f"Frustum.{name}: {value!r} must be in (0, pi)")
        if not (math.isfinite(self.z_min_m) and math.isfinite(self.z_max_m) and 0.0 <= self.z_min_m < self.z_max_m):
            raise ValueError(f"Frustum: need 0 <= z_min_m < z_max_m, got {self.z_min_m}, {self.z_max_m}")

    @classmethod
    def from_intrinsics(cls, intr: "PinholeIntrinsics", z_min_m: float, z_max_m: float) -> "Frustum":
        """The frustum of a pinhole camera between depths ``z_min_m`` and ``z_max_m`` (m).

        Each field of view is twice the smaller of its two half-angles to the outer pixel edges,
        so an off-centre principal point gives the largest symmetric frustum inside the image.
        """
        half_h = min(math.atan((intr.cx + 0.5) / intr.fx), math.atan((intr.width - 0.5 - intr.cx) / intr.fx))
        half_v = min(math.atan((intr.cy + 0.5) / intr.fy), math.atan((intr.height - 0.5 - intr.cy) / intr.fy))
        return cls(2.0 * half_h, 2.0 * half_v, float(z_min_m), float(z_max_m))

    def edges_optical(self) -> np.ndarray:
        """(12, 2, 3) the frustum's edges (m, optical frame): the near and far rectangles and
        the four lines joining them, for display."""
        th, tv = math.tan(0.5 * self.hfov_rad), math.tan(0.5 * self.vfov_rad)
        signs = ((-1, -1), (1, -1), (1, 1), (-1, 1))
        near, far = ([np.array([sx * z * th, sy * z * tv, z]) for sx, sy in signs]
                     for z in (self.z_min_m, self.z_max_m))
        ring = [(a[i], a[(i + 1) % 4]) for a in (near, far) for i in range(4)]
        return np.array(ring + [(near[i], far[i]) for i in range(4)])

    def _side_planes(self) -> np.ndarray:
        """(4, 3) inward unit normals of the side planes (through the optical centre)."""
        ch, sh = math.cos(0.5 * self.hfov_rad), math.sin(0.5 * self.hfov_rad)
        cv, sv = math.cos(0.5 * self.vfov_rad), math.sin(0.5 * self.vfov_rad)
        # a point p is inside the left/right planes when z sin(a) -/+ x cos(a) >= 0
        return np.array([[-ch, 0.0, sh], [ch, 0.0, sh], [0.0, -cv, sv], [0.0, cv, sv]])

    def signed_distance(self, point_optical: np.ndarray) -> float:
        """Signed distance (m) of a point (3,) in the optical frame to the frustum's boundary.

        Inside: the distance to the nearest of its six planes (near, far, the four sides), > 0.
        Outside: the most negative signed plane distance, < 0 (its magnitude is at most the true
        Euclidean distance). Non-finite points give -inf (outside).
        """
        p = np.asarray(point_optical, dtype=np.float64).reshape(-1)
        if p.shape != (3,):
            raise ValueError(f"Frustum.signed_distance: expected a point (3,), got shape {np.shape(point_optical)}")
        if not np.all(np.isfinite(p)):
            return -math.inf
        sides = self._side_planes() @ p
        return float(min(p[2] - self.z_min_m, self.z_max_m - p[2], float(sides.min())))
