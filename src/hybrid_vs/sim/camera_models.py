"""Camera models for the simulated workcell: pinhole rendering in pybullet and sensor noise.

* :class:`PinholeIntrinsics`, :func:`projection_matrix`, :func:`view_matrix`,
  :func:`depth_buffer_to_z` and :func:`render` make pybullet's CPU TinyRenderer produce the exact
  pinhole image of given intrinsics seen from a pose ``world_T_optical`` (4x4, optical frame:
  z forward, x right, y down; pixel (u, v) = (column, row), pixel centres at integer
  coordinates, row 0 at the top, as in ``sensor_msgs/CameraInfo``).
* :class:`KinectDepthModel` (:class:`KinectNoiseParams`) turns a perfect depth image into what a
  Kinect v2 driver publishes as ``image_depth_rect`` (uint16 mm, 0 = no depth).
* :class:`StereoDisparityModel` (:class:`StereoParams`) turns a perfect depth image into the
  float32 image of a ``stereo_msgs/DisparityImage`` from a plane-sweep wrist stereo sensor.
* :func:`add_color_noise` adds Gaussian noise to a colour image.

Randomness comes only from the ``numpy.random.Generator`` each model is given. Per-pixel random
numbers are drawn as raw bytes from its bit generator (``random_raw``): a byte through a 256-level
inverse-CDF table is a normal sample (unit variance, tails cut at 2.9 sigma), a byte against a
threshold a Bernoulli draw (probabilities resolved in steps of 1/256). On a full frame this is
about 6x faster than ``standard_normal`` and just as deterministic for a seed.

Units: lengths in m unless a name says ``_mm`` or ``_px``; angles in rad.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence, Type, TypeVar

import cv2
import numpy as np
import pybullet
from scipy.special import ndtri

from hybrid_vs.config import ConfigError
from hybrid_vs.perception.camera import PinholeIntrinsics  # re-exported: it lives pybullet-free

__all__ = [
    "PinholeIntrinsics",
    "projection_matrix",
    "view_matrix",
    "depth_buffer_to_z",
    "render",
    "KinectNoiseParams",
    "KinectDepthModel",
    "StereoParams",
    "StereoDisparityModel",
    "add_color_noise",
]

# The optical frame (x right, y down, z forward) as seen from the OpenGL camera frame
# (x right, y up, looking along -z): flip y and z.
_OPTICAL_TO_GL = np.diag([1.0, -1.0, -1.0, 1.0])

# TinyRenderer samples image column u at NDC x = 2u/W - 1 and image row v (0 = top) at
# NDC y = 1 - 2(v + 1)/H (its viewport puts samples on integer positions of a bottom-up raster
# that pybullet flips). These offsets (in px) make pixel (u, v) sample the ray through (u, v)
# of the pinhole model; measured against the depth of a tilted plane (see the unit tests).
_TINY_RENDERER_U_OFFSET_PX = 0.0
_TINY_RENDERER_V_OFFSET_PX = 1.0

# input depths outside (0, inf) mean "nothing seen"
_MIN_VALID_DEPTH_M = 1e-9
_MAX_VALID_DEPTH_M = float(np.finfo(np.float32).max)
_BYTE_LEVELS = 256  # resolution of the 8-bit uniform draws (probabilities in steps of 1/256)
_MM_PER_M = 1000.0
_INT8_MAX = 127
_INT16_MAX = 32767
_SOBEL3_GAIN_INV = 1.0 / 8.0  # a 3x3 Sobel derivative is 8x the per-pixel difference
_HALF = 2.0                   # down-sampling factor of half-resolution grids

# Bilinear up-sampling of i.i.d. node values keeps on average 4/9 of their variance
# (the mean of w^2 + (1-w)^2 over a cell is 2/3 per axis); this gain restores it.
_BILINEAR_STD_GAIN = 1.5


def _quantile_table(levels: int) -> np.ndarray:
    """Standard-normal quantiles at the centres of ``levels`` equal-probability bins."""
    return ndtri((np.arange(levels, dtype=np.float64) + 0.5) / levels)


# An 8-bit uniform draw through this table is a N(0, 1) sample: 256 equal-probability levels,
# rescaled to unit variance; tails are cut at 2.9 sigma (0.4 % of a true normal lies beyond).
_NORMAL_TABLE_F64 = _quantile_table(_BYTE_LEVELS) / float(np.std(_quantile_table(_BYTE_LEVELS)))
_NORMAL_TABLE = _NORMAL_TABLE_F64.astype(np.float32)


def _random_bytes(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """Uniform uint8 array of ``shape`` drawn from ``rng``'s bit generator."""
    count = int(np.prod(shape))
    words = rng.bit_generator.random_raw((count + 7) // 8)
    return words.view(np.uint8)[:count].reshape(shape)


def _probability_threshold(prob: float | np.ndarray) -> np.ndarray:
    """uint8 threshold t with P(byte < t) = prob (rounded to 1/256, at most 255/256)."""
    t = np.rint(np.asarray(prob, dtype=np.float64) * _BYTE_LEVELS)
    return np.clip(t, 0, _BYTE_LEVELS - 1).astype(np.uint8)


# ----------------------------------------------------------------------------------------------
# Parameter dataclasses: from_dict and checks
# ----------------------------------------------------------------------------------------------

_P = TypeVar("_P")


def _params_from_dict(cls: Type[_P], d: Optional[Mapping[str, Any]]) -> _P:
    """``cls(**d)`` after rejecting unknown keys and values of the wrong kind (ConfigError)."""
    if d is None:
        return cls()
    if not isinstance(d, Mapping):
        raise ConfigError(f"{cls.__name__}: expected a mapping, got {type(d).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in d.items():
        if key not in fields:
            raise ConfigError(
                f"{cls.__name__}: unknown key '{key}' (known: {', '.join(sorted(fields))})")
        default = fields[key].default
        if isinstance(default, bool):
            if not isinstance(value, bool):
                raise ConfigError(f"{cls.__name__}.{key}: expected true/false, got {value!r}")
        elif isinstance(default, int):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ConfigError(f"{cls.__name__}.{key}: expected an integer, got {value!r}")
            value = int(value)
        elif isinstance(default, float):
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise ConfigError(f"{cls.__name__}.{key}: expected a number, got {value!r}")
            value = float(value)
        kwargs[key] = value
    return cls(**kwargs)


def _check(cond: bool, cls_name: str, name: str, value: Any, what: str) -> None:
    if not cond:
        raise ConfigError(f"{cls_name}.{name}: {value!r} is invalid ({what})")


def _check_prob(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        _check(0.0 <= v <= 1.0, type(obj).__name__, name, v, "a probability in [0, 1]")


def _check_nonneg(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        _check(math.isfinite(v) and v >= 0.0, type(obj).__name__, name, v, "must be >= 0")


def _check_pos(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        _check(math.isfinite(v) and v > 0.0, type(obj).__name__, name, v, "must be > 0")


# ----------------------------------------------------------------------------------------------
# Pinhole geometry and pybullet rendering
# ----------------------------------------------------------------------------------------------

def projection_matrix(intr: PinholeIntrinsics, near_m: float, far_m: float) -> list[float]:
    """OpenGL projection matrix (16 floats, column-major) that makes pybullet's TinyRenderer
    render exactly the pinhole image of ``intr`` (principal point included), with clip planes
    at ``near_m`` and ``far_m`` (m, 0 < near < far)."""
    if not 0.0 < near_m < far_m:
        raise ValueError(f"projection_matrix: need 0 < near_m < far_m, got {near_m}, {far_m}")
    w, h = float(intr.width), float(intr.height)
    m = np.zeros((4, 4))
    m[0, 0] = 2.0 * intr.fx / w
    m[0, 2] = 1.0 - 2.0 * (intr.cx + _TINY_RENDERER_U_OFFSET_PX) / w
    m[1, 1] = 2.0 * intr.fy / h
    m[1, 2] = 2.0 * (intr.cy + _TINY_RENDERER_V_OFFSET_PX) / h - 1.0
    m[2, 2] = -(far_m + near_m) / (far_m - near_m)
    m[2, 3] = -2.0 * far_m * near_m / (far_m - near_m)
    m[3, 2] = -1.0
    return m.flatten(order="F").tolist()


def view_matrix(world_T_optical: np.ndarray) -> list[float]:
    """OpenGL view matrix (16 floats, column-major): world -> camera frame of the OpenGL camera
    (x right, y up, looking along -z) that coincides with the optical frame of the pose
    ``world_T_optical`` (4x4, m)."""
    t = np.asarray(world_T_optical, dtype=np.float64)
    if t.shape != (4, 4):
        raise ValueError(f"view_matrix: expected a 4x4 pose, got shape {t.shape}")
    world_T_gl = t @ _OPTICAL_TO_GL
    rot, pos = world_T_gl[:3, :3], world_T_gl[:3, 3]
    gl_T_world = np.eye(4)
    gl_T_world[:3, :3] = rot.T
    gl_T_world[:3, 3] = -rot.T @ pos
    return gl_T_world.flatten(order="F").tolist()


def depth_buffer_to_z(depth_buffer: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """Metric depth along the optical axis (float32, m) of an OpenGL depth buffer in [0, 1]
    rendered with clip planes ``near_m``/``far_m``; empty pixels (buffer 1) read ``far_m``."""
    d = np.asarray(depth_buffer, dtype=np.float32)
    denom = np.float32(far_m) - np.float32(far_m - near_m) * d
    return (np.float32(far_m * near_m) / denom).astype(np.float32, copy=False)


def render(client_id: int, intr: PinholeIntrinsics, world_T_optical: np.ndarray,
           near_m: float, far_m: float, need_segmentation: bool, *,
           light_direction: Optional[Sequence[float]] = None,
           ) -> tuple[np.ndarray, np.ndarray, Optional[np.ndarray]]:
    """Render the pinhole image of ``intr`` from pose ``world_T_optical`` with TinyRenderer.

    Args:
        client_id: pybullet physics client.
        intr: intrinsics (px).
        world_T_optical: 4x4 pose of the optical frame in the world (m).
        near_m, far_m: clip planes (m); pixels that see nothing read ``far_m`` in ``z_m``.
        need_segmentation: return the segmentation image (else None).
        light_direction: world-frame vector from the scene towards the light (pybullet's
            ``lightDirection``); None keeps pybullet's default light and all its default shading.

    Returns:
        ``(bgr, z_m, seg)``: uint8 (H, W, 3) colour image, float32 (H, W) depth along the optical
        axis (m), and int32 (H, W) pybullet segmentation ids (-1 = background) or None.

    TinyRenderer draws the segmentation buffer whether or not it is asked for:
    ``ER_NO_SEGMENTATION_MASK`` is passed when it is not needed but saves no measurable time
    (it only matters for the OpenGL renderer).
    """
    kwargs: dict[str, Any] = {
        "renderer": pybullet.ER_TINY_RENDERER,
        "flags": 0 if need_segmentation else pybullet.ER_NO_SEGMENTATION_MASK,
        "physicsClientId": client_id,
    }
    if light_direction is not None:
        kwargs["lightDirection"] = [float(x) for x in light_direction]
    _, _, rgba, depth, seg = pybullet.getCameraImage(
        intr.width, intr.height, view_matrix(world_T_optical),
        projection_matrix(intr, near_m, far_m), **kwargs)
    rgba = np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4)
    bgr = cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGR)
    z_m = depth_buffer_to_z(np.asarray(depth).reshape(intr.height, intr.width), near_m, far_m)
    seg_out = None
    if need_segmentation:
        seg_out = np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width)
    return bgr, z_m, seg_out


# ----------------------------------------------------------------------------------------------
# Kinect v2 depth
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class KinectNoiseParams:
    """Parameters of :class:`KinectDepthModel` (defaults: a Kinect v2 as in the literature).

    Axial noise (Fankhauser et al. 2015, "Kinect v2 for mobile robot navigation"):
    ``sigma_z = c0 + c1 z + c2 z^2 + c_theta z^1.5 theta^2 / (pi/2 - theta)^2`` in mm, z in m,
    theta the angle between viewing ray and surface normal.
    """

    # -- axial noise [mm], z in m
    axial_c0_mm: float = 1.5                 # constant term
    axial_c1_mm_per_m: float = -0.5          # linear term
    axial_c2_mm_per_m2: float = 0.3          # quadratic term
    axial_theta_mm: float = 0.1              # coefficient of z^1.5 theta^2/(pi/2-theta)^2
    axial_noise_gain: float = 1.0            # multiplies sigma_z (0 turns the axial noise off)
    # -- lateral noise: depth edges move by a smooth random displacement field each frame
    lateral_sigma_px: float = 1.6            # std of the displacement per axis (Fankhauser: 1.6 px)
    lateral_correlation_px: int = 8          # node spacing of the displacement field
    lateral_band_px: int = 4                 # applied within this distance of a depth edge
    # -- over-smoothing (driver's spatial filter): Gaussian blend of neighbouring depths;
    #    makes flying pixels at boundaries and rounds small objects
    smoothing_sigma_px: float = 1.2
    smoothing_kernel_px: int = 7             # odd kernel size
    # -- depth discontinuities
    edge_jump_rel: float = 0.04              # relative depth jump to a 4-neighbour that makes an edge
    edge_band_px: int = 1                    # edge mask grown by this much
    edge_dropout_prob: float = 0.9           # probability an edge pixel reads 0
    # -- dark surfaces (intensity of the colour image, 0..1 of full scale)
    dark_intensity: float = 0.15             # below this, depth may drop out
    dark_dropout_prob: float = 0.9           # dropout probability at intensity 0, linear to 0 at dark_intensity
    # -- glossy surfaces (pixels of the given mask)
    glossy_dropout_prob: float = 0.5         # reads 0
    glossy_outlier_prob: float = 0.15        # reads a wrong, longer depth (multipath)
    glossy_outlier_max_rel: float = 0.08     # wrong depth = z (1 + U(0, this))
    # -- validity
    min_range_m: float = 0.5
    max_range_m: float = 4.5
    max_incidence_rad: float = 1.35          # ~77 deg: beyond, no return (grazing)
    angle_map_downsample: int = 2            # normals / sigma_z computed on a grid this much coarser
    # -- per-camera systematic distortion, drawn once: z_meas = z (1 + s + k rho^2)
    #    with rho = 1 at the image corner farthest from the principal point
    systematic_enabled: bool = True
    depth_scale_error_min: float = 0.005     # |s| ~ U(min, max), random sign
    depth_scale_error_max: float = 0.01
    radial_error_min: float = 0.01           # |k| ~ U(min, max), random sign: 3-6 cm at
    radial_error_max: float = 0.02           # the corners of a 3 m view, relative to the centre

    def __post_init__(self) -> None:
        name = type(self).__name__
        _check_nonneg(self, "axial_theta_mm", "axial_noise_gain", "lateral_sigma_px",
                      "smoothing_sigma_px", "edge_jump_rel", "dark_intensity",
                      "glossy_outlier_max_rel", "depth_scale_error_min", "depth_scale_error_max",
                      "radial_error_min", "radial_error_max")
        _check_prob(self, "edge_dropout_prob", "dark_dropout_prob", "glossy_dropout_prob",
                    "glossy_outlier_prob")
        _check(self.glossy_dropout_prob + self.glossy_outlier_prob <= 1.0, name,
               "glossy_outlier_prob", self.glossy_outlier_prob, "glossy_dropout_prob + it <= 1")
        _check(self.lateral_correlation_px >= 1, name, "lateral_correlation_px",
               self.lateral_correlation_px, ">= 1")
        _check(self.lateral_band_px >= 0, name, "lateral_band_px", self.lateral_band_px, ">= 0")
        _check(self.angle_map_downsample >= 1, name, "angle_map_downsample",
               self.angle_map_downsample, ">= 1")
        _check(self.edge_band_px >= 0, name, "edge_band_px", self.edge_band_px, ">= 0")
        _check(self.smoothing_kernel_px >= 1 and self.smoothing_kernel_px % 2 == 1, name,
               "smoothing_kernel_px", self.smoothing_kernel_px, "odd and >= 1")
        _check(0.0 <= self.min_range_m < self.max_range_m, name, "max_range_m",
               self.max_range_m, "> min_range_m >= 0")
        _check(0.0 < self.max_incidence_rad < 0.5 * math.pi, name, "max_incidence_rad",
               self.max_incidence_rad, "in (0, pi/2)")
        _check(self.depth_scale_error_min <= self.depth_scale_error_max, name,
               "depth_scale_error_max", self.depth_scale_error_max, ">= depth_scale_error_min")
        _check(self.radial_error_min <= self.radial_error_max, name,
               "radial_error_max", self.radial_error_max, ">= radial_error_min")

    @classmethod
    def from_dict(cls, d: Optional[Mapping[str, Any]]) -> "KinectNoiseParams":
        """Defaults overridden by ``d`` (e.g. from YAML); unknown keys raise ConfigError (a ValueError)."""
        return _params_from_dict(cls, d)

    def sigma_z_mm(self, z_m: np.ndarray | float, theta_rad: np.ndarray | float) -> np.ndarray:
        """Axial noise std (mm) at depth ``z_m`` (m) and incidence angle ``theta_rad`` (rad),
        before ``axial_noise_gain``."""
        z = np.asarray(z_m, dtype=np.float64)
        th = np.asarray(theta_rad, dtype=np.float64)
        return (self.axial_c0_mm + self.axial_c1_mm_per_m * z + self.axial_c2_mm_per_m2 * z * z
                + self.axial_theta_mm * z ** 1.5 * th ** 2 / (0.5 * math.pi - th) ** 2)


class _Scratch:
    """Named work arrays, allocated once: re-allocating ~20 MB of temporaries per frame costs
    more in page faults than the arithmetic (glibc returns freed arena tops to the OS)."""

    def __init__(self) -> None:
        self._arrays: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
        arr = self._arrays.get(name)
        if arr is None or arr.shape != shape or arr.dtype != dtype:
            arr = np.zeros(shape, dtype=dtype)
            self._arrays[name] = arr
        return arr


class KinectDepthModel:
    """Kinect v2 depth sensor: perfect depth (m) -> ``image_depth_rect`` (uint16 mm, 0 = none).

    Steps of :meth:`apply`, in order: depth edges of the perfect image; lateral jitter of the
    depth near edges; over-smoothing (Gaussian blend: flying pixels, rounded small objects);
    incidence angle from the depth image's own normals; axial noise ``sigma_z(z, theta)``; the
    camera's fixed systematic distortion; rounding to mm; dropouts (edges, grazing angles, dark
    and glossy surfaces, out of range).

    The systematic distortion is drawn from ``rng`` once, here; every :meth:`apply` draws fresh
    noise from the same ``rng``. An instance keeps work arrays between calls: use one instance
    per thread. The cost of :meth:`apply` grows with the bounding box of the depth edges (the
    lateral jitter and the smoothing only work there).
    """

    def __init__(self, intr: PinholeIntrinsics, params: Optional[KinectNoiseParams],
                 rng: np.random.Generator) -> None:
        """``params`` None means the defaults; ``rng`` supplies the systematic distortion (drawn
        here) and all per-frame noise."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"KinectDepthModel: rng must be a numpy.random.Generator, "
                            f"got {type(rng).__name__}")
        self.intr = intr
        self.params = params if params is not None else KinectNoiseParams()
        self._rng = rng
        self._scratch = _Scratch()
        p = self.params
        h, w = intr.height, intr.width

        # rays at full resolution (public incidence_angle) and on the coarser angle grid
        self._rays_full = self._ray_terms(1, 1, w, h)
        ds = p.angle_map_downsample
        self._angle_size = (max(1, -(-w // ds)), max(1, -(-h // ds)))   # (w, h)
        self._rays_angle = self._ray_terms(w / self._angle_size[0], h / self._angle_size[1],
                                           *self._angle_size)

        # systematic distortion, drawn once: z_meas = z (1 + s + k rho^2)
        if p.systematic_enabled:
            s = rng.uniform(p.depth_scale_error_min, p.depth_scale_error_max)
            s *= 1.0 if rng.random() < 0.5 else -1.0
            k = rng.uniform(p.radial_error_min, p.radial_error_max)
            k *= 1.0 if rng.random() < 0.5 else -1.0
        else:
            s, k = 0.0, 0.0
        self._scale_error = float(s)
        self._radial_error = float(k)
        rx, ry = intr.ray_grid()
        rho2 = rx.astype(np.float64) ** 2 + ry.astype(np.float64) ** 2
        rho2 /= max(float(rho2.max()), np.finfo(np.float64).tiny)
        self._distortion = (1.0 + s + k * rho2).astype(np.float32)
        self._mm_factor = (self._distortion * np.float32(_MM_PER_M)).astype(np.float32)
        self._distortion_coarse = self._to_angle_grid(self._distortion)
        self._inv_mm_factor_coarse = (1.0 / self._to_angle_grid(self._mm_factor)).astype(np.float32)

        # lateral displacement field: node values of a pixel-coordinate map (exact under
        # bilinear up-sampling), cropped from a grid padded by one cell
        cell = p.lateral_correlation_px
        self._lat_lo_shape = (-(-h // cell) + 3, -(-w // cell) + 3)
        nodes_u = (np.arange(self._lat_lo_shape[1]) + 0.5) * cell - 0.5 - cell
        nodes_v = (np.arange(self._lat_lo_shape[0]) + 0.5) * cell - 0.5 - cell
        self._lat_nodes = np.stack(np.meshgrid(nodes_u, nodes_v), axis=-1).astype(np.float32)

        # thresholds and kernels; dark: threshold byte = offset - slope * grey level
        self._dark_offset = p.dark_dropout_prob * _BYTE_LEVELS
        self._dark_slope = (self._dark_offset / (p.dark_intensity * (_BYTE_LEVELS - 1))
                            if p.dark_intensity > 0.0 else 0.0)
        self._edge_thr = int(_probability_threshold(p.edge_dropout_prob))
        self._edge_thr_offset = p.edge_dropout_prob * _BYTE_LEVELS

        def rect(radius: int) -> np.ndarray:
            return cv2.getStructuringElement(cv2.MORPH_RECT, (2 * radius + 1, 2 * radius + 1))

        self._near_kernel = rect(p.lateral_band_px)
        self._edge_kernel = rect(p.edge_band_px)
        # the coarse angle map is unreliable this far around an edge: no grazing dropout there
        self._no_grazing_kernel = rect(p.edge_band_px + ds)
        self._min_mm = int(math.ceil(p.min_range_m * _MM_PER_M))
        self._max_mm = int(math.floor(p.max_range_m * _MM_PER_M))
        self._all255 = np.full((h, w), 255, dtype=np.uint8)

    def _to_angle_grid(self, img: np.ndarray) -> np.ndarray:
        """``img`` (H, W) averaged onto the coarse angle grid (itself if not coarsened)."""
        if self.params.angle_map_downsample == 1:
            return img
        return cv2.resize(img, self._angle_size, interpolation=cv2.INTER_AREA)

    def _ray_terms(self, step_u: float, step_v: float, w: int, h: int) -> tuple:
        """(rx, ry, |r|^2, Sobel scale u, Sobel scale v) on a grid of w x h cells of
        ``step_u`` x ``step_v`` full-resolution pixels (cell centres as cv2.INTER_AREA)."""
        intr = self.intr
        us = (np.arange(w) + 0.5) * step_u - 0.5
        vs = (np.arange(h) + 0.5) * step_v - 0.5
        rx, ry = np.meshgrid((us - intr.cx) / intr.fx, (vs - intr.cy) / intr.fy)
        r2 = rx * rx + ry * ry + 1.0
        # 3x3 Sobel = 8 x the per-cell derivative; a = fx dz/du_full = fx/step dz/dcell
        return (rx.astype(np.float32), ry.astype(np.float32), r2.astype(np.float32),
                intr.fx * _SOBEL3_GAIN_INV / step_u, intr.fy * _SOBEL3_GAIN_INV / step_v)

    def reseed_noise(self, rng: np.random.Generator) -> None:
        """Draw the per-frame noise from ``rng`` from now on; the systematic distortion (a
        property of the sensor, drawn at construction) stays."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError("reseed_noise: rng must be a numpy.random.Generator")
        self._rng = rng

    # -- exposed systematic distortion --------------------------------------------------------
    @property
    def depth_scale_error(self) -> float:
        """Drawn depth scale error s (dimensionless; z_meas = z (1 + s + k rho^2))."""
        return self._scale_error

    @property
    def radial_error(self) -> float:
        """Drawn radial coefficient k: relative depth error added at the farthest image corner."""
        return self._radial_error

    @property
    def distortion_map(self) -> np.ndarray:
        """float32 (H, W) factor 1 + s + k rho^2 by which this camera scales every depth."""
        return self._distortion.copy()

    # -- pieces of the model -----------------------------------------------------------------
    @staticmethod
    def _incidence(z: np.ndarray, rays: tuple, work: Sequence[np.ndarray]) -> np.ndarray:
        """Incidence angle (rad) of depth image ``z`` on the grid of ``rays``; written into
        ``work[3]`` (``work``: four float32 arrays of z's shape)."""
        rx, ry, r2, scale_u, scale_v = rays
        a, b, c, n2 = work
        # n ~ (-a, -b, a rx + b ry + z) with a = fx dz/du, b = fy dz/dv; n.r = z.
        cv2.Sobel(z, cv2.CV_32F, 1, 0, dst=a, ksize=3, scale=scale_u, borderType=cv2.BORDER_REPLICATE)
        cv2.Sobel(z, cv2.CV_32F, 0, 1, dst=b, ksize=3, scale=scale_v, borderType=cv2.BORDER_REPLICATE)
        np.multiply(a, rx, out=c)
        c += z
        np.multiply(b, ry, out=n2)
        c += n2
        c *= c
        a *= a
        b *= b
        a += b
        a += c                # |n|^2
        a *= r2
        np.multiply(z, z, out=b)
        a -= b                # |n x r|^2 = |n|^2 |r|^2 - (n.r)^2
        np.maximum(a, 0.0, out=a)
        cv2.sqrt(a, dst=a)
        return cv2.phase(z, a, angle=n2)

    def incidence_angle(self, z_m: np.ndarray) -> np.ndarray:
        """Angle (rad, float32 (H, W)) between each pixel's ray and the surface normal estimated
        from the depth image ``z_m`` (m) itself (3x3 Sobel gradients, full resolution)."""
        z = np.ascontiguousarray(z_m, dtype=np.float32)
        work = [np.empty_like(z) for _ in range(4)]
        return self._incidence(z, self._rays_full, work)

    def _sigma_mm(self, zs: np.ndarray, distorted: bool) -> tuple[np.ndarray, np.ndarray]:
        """Axial std (mm, with gain) and grazing mask (uint8 0/255) at full resolution, computed
        on the coarse angle grid; both are scratch arrays. ``distorted``: ``zs`` is the working
        depth of :meth:`apply` (mm, times the distortion factor) and the std is scaled by the
        distortion factor too; else ``zs`` is in m."""
        p = self.params
        sc = self._scratch
        w, h = self.intr.width, self.intr.height
        coarse = p.angle_map_downsample > 1
        shape2 = (self._angle_size[1], self._angle_size[0])
        if coarse:
            z2 = cv2.resize(zs, self._angle_size, dst=sc.get("z2", shape2, np.float32),
                            interpolation=cv2.INTER_AREA)
        else:
            z2 = sc.get("z2", shape2, np.float32)
            np.copyto(z2, zs)
        if distorted:
            z2 *= self._inv_mm_factor_coarse            # back to m
        work = [sc.get(f"w2_{i}", shape2, np.float32) for i in range(4)]
        theta = self._incidence(z2, self._rays_angle, work)
        grazing2 = cv2.compare(theta, float(p.max_incidence_rad), cv2.CMP_GT,
                               dst=sc.get("graz2", shape2, np.uint8))
        np.minimum(theta, np.float32(p.max_incidence_rad), out=theta)
        ang, sig = work[0], work[1]
        np.subtract(np.float32(0.5 * math.pi), theta, out=ang)
        np.divide(theta, ang, out=ang)
        ang *= ang
        cv2.sqrt(z2, dst=sig)
        ang *= sig
        ang *= z2
        g = p.axial_noise_gain
        ang *= np.float32(p.axial_theta_mm * g)
        np.multiply(z2, np.float32(p.axial_c2_mm_per_m2 * g), out=sig)
        sig += np.float32(p.axial_c1_mm_per_m * g)
        sig *= z2
        sig += np.float32(p.axial_c0_mm * g)
        sig += ang
        if distorted:
            sig *= self._distortion_coarse
        if not coarse:
            return sig, grazing2
        # carry the grazing mask through the (linear) up-sampling as the sign of sigma; the noise
        # is symmetric, so the sign does not matter
        cv2.copyTo(np.negative(sig, out=ang), grazing2, sig)
        sig_full = cv2.resize(sig, (w, h), dst=sc.get("sig", (h, w), np.float32),
                              interpolation=cv2.INTER_LINEAR)
        grazing = cv2.compare(sig_full, 0.0, cv2.CMP_LT, dst=sc.get("graz", (h, w), np.uint8))
        return sig_full, grazing

    def sigma_map_mm(self, z_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Axial noise std (mm, float32 (H, W), with ``axial_noise_gain``, before the systematic
        distortion) and the grazing mask (bool (H, W)) for a (smoothed) depth image ``z_m`` (m),
        as :meth:`apply` computes them (on the grid coarsened by ``angle_map_downsample``)."""
        sig, grazing = self._sigma_mm(np.ascontiguousarray(z_m, dtype=np.float32), False)
        return np.abs(sig), grazing > 0

    # -- the model ---------------------------------------------------------------------------
    def apply(self, z_m: np.ndarray, bgr: Optional[np.ndarray] = None,
              glossy_mask: Optional[np.ndarray] = None) -> np.ndarray:
        """One Kinect frame of the perfect depth ``z_m`` (float (H, W), m; <= 0 or non-finite =
        nothing seen), the registered colour image ``bgr`` (uint8 (H, W, 3), optional: no dark
        dropout without it) and ``glossy_mask`` (bool (H, W), optional). Returns a new uint16
        (H, W) depth image in mm, 0 = no depth."""
        p = self.params
        sc = self._scratch
        h, w = self.intr.height, self.intr.width
        shape = (h, w)
        z_in = np.ascontiguousarray(z_m, dtype=np.float32)
        if z_in.shape != shape:
            raise ValueError(f"KinectDepthModel.apply: z_m shape {z_in.shape} != {shape}")
        if bgr is not None and bgr.shape[:2] != shape:
            raise ValueError(f"KinectDepthModel.apply: bgr shape {bgr.shape} != ({h}, {w}, 3)")
        rng = self._rng
        f1 = sc.get("f1", shape, np.float32)
        f2 = sc.get("f2", shape, np.float32)
        t8 = sc.get("t8", shape, np.uint8)
        z = sc.get("z", shape, np.float32)
        # np.min/max propagate NaN, so this is False for any invalid pixel
        all_valid = bool(z_in.min() >= _MIN_VALID_DEPTH_M and z_in.max() <= _MAX_VALID_DEPTH_M)
        # working depth z: mm, times the systematic distortion factor (smooth, so the edge test,
        # the lateral jitter and the smoothing below are unaffected by it)
        if all_valid:
            valid = self._all255
            cv2.multiply(z_in, self._mm_factor, dst=z)
        else:
            valid = cv2.inRange(z_in, _MIN_VALID_DEPTH_M, _MAX_VALID_DEPTH_M,
                                dst=sc.get("valid", shape, np.uint8))
            z.fill(0.0)
            cv2.copyTo(z_in, valid, z)
            z *= self._mm_factor

        # 1. depth discontinuities: inverse depth is affine in (u, v) on any plane, so its
        #    Laplacian is ~0 on smooth surfaces (however steep) and ~ the jump at an edge
        cv2.divide(1.0, z, dst=f2)                    # inf where nothing is seen
        cv2.Laplacian(f2, cv2.CV_32F, dst=f1, ksize=1, borderType=cv2.BORDER_REPLICATE)
        np.abs(f1, out=f1)
        f2 *= np.float32(p.edge_jump_rel)
        edge = cv2.compare(f1, f2, cv2.CMP_GT, dst=sc.get("edge0", shape, np.uint8))

        # 2. lateral noise: near edges, depth and edges move by a smooth random displacement.
        #    Steps 2 and 3 only change pixels near edges: they work on the bounding box of those.
        near = cv2.dilate(edge, self._near_kernel, dst=sc.get("near", shape, np.uint8))
        x0, y0, bw, bh = cv2.boundingRect(near)
        x1, y1 = x0 + bw, y0 + bh
        if p.lateral_sigma_px > 0.0 and p.lateral_band_px > 0 and bw > 0:
            cell = p.lateral_correlation_px
            nodes = cv2.LUT(_random_bytes(rng, self._lat_nodes.shape), _NORMAL_TABLE)
            nodes *= np.float32(p.lateral_sigma_px * _BILINEAR_STD_GAIN)
            nodes += self._lat_nodes
            # up-sample only the nodes around the box (node j sits at x = (j + 0.5) cell - 0.5 - cell)
            jx0, jy0 = x0 // cell, y0 // cell
            jx1, jy1 = (x1 - 1) // cell + 3, (y1 - 1) // cell + 3
            big_shape = ((jy1 - jy0) * cell, (jx1 - jx0) * cell, 2)
            big = cv2.resize(nodes[jy0:jy1, jx0:jx1], (big_shape[1], big_shape[0]),
                             dst=sc.get("lat_map", big_shape, np.float32),
                             interpolation=cv2.INTER_LINEAR)
            ox, oy = cell - jx0 * cell, cell - jy0 * cell
            maps = big[y0 + oy:y1 + oy, x0 + ox:x1 + ox]
            box = (slice(y0, y1), slice(x0, x1))
            zb, eb, nb, f1b = z[box], edge[box], near[box], f1[box]
            # move the edge mask along with the depth, as the sign of z (one remap)
            cv2.copyTo(np.negative(zb, out=f2[box]), eb, zb)
            cv2.remap(z, maps, None, cv2.INTER_NEAREST, dst=f1b, borderMode=cv2.BORDER_REPLICATE)
            cv2.compare(f1b, 0.0, cv2.CMP_LT, dst=eb)       # the moved edges (all inside near)
            cv2.absdiff(f1b, 0.0, dst=f1b)
            cv2.copyTo(f1b, nb, zb)                          # overwrites every negated pixel
            if not all_valid:       # pixels that see nothing (z = 0) moved too
                cv2.compare(zb, 0.0, cv2.CMP_GT, dst=valid[box])
        no_grazing = cv2.dilate(edge, self._no_grazing_kernel, dst=sc.get("nograz", shape, np.uint8))
        if p.edge_band_px > 0:
            edge = cv2.dilate(edge, self._edge_kernel, dst=sc.get("edge2", shape, np.uint8))

        # 3. over-smoothing (normalised when some pixels see nothing), in place in z: elsewhere
        #    a Gaussian leaves smooth surfaces as they are (to ~curvature x sigma^2, << noise)
        k = p.smoothing_kernel_px
        if p.smoothing_sigma_px > 0.0 and k > 1 and bw > 0:
            halo = k // 2
            hbox = (slice(max(0, y0 - halo), min(h, y1 + halo)), slice(max(0, x0 - halo), min(w, x1 + halo)))
            zh, f1h, f2h = z[hbox], f1[hbox], f2[hbox]
            cv2.GaussianBlur(zh, (k, k), p.smoothing_sigma_px, dst=f1h, borderType=cv2.BORDER_REPLICATE)
            if not all_valid:
                np.copyto(f2h, valid[hbox])
                f2h *= np.float32(1.0 / 255.0)
                wh = sc.get("f3", shape, np.float32)[hbox]
                cv2.GaussianBlur(f2h, (k, k), p.smoothing_sigma_px, dst=wh,
                                 borderType=cv2.BORDER_REPLICATE)
                np.divide(f1h, wh, out=f1h, where=wh > 0.0)
            np.copyto(z[y0:y1, x0:x1], f1[y0:y1, x0:x1])    # the interior of the halo box
        zs = z

        # 4. axial noise sigma_z(z, theta) with the systematic distortion, in mm; rounding
        sig, grazing = self._sigma_mm(zs, True)
        raw = _random_bytes(rng, (2, h, w))            # normal; dropout (edges and dark)
        sig *= cv2.LUT(raw[0], _NORMAL_TABLE, dst=f1)
        mm = cv2.add(zs, sig, dst=sc.get("mm", shape, np.uint16), dtype=cv2.CV_16U)  # rounds, >= 0

        # 5. dropouts: one byte against a threshold map of P(edge or dark), then grazing, range
        thr = t8
        if bgr is not None and p.dark_intensity > 0.0 and p.dark_dropout_prob > 0.0:
            gray = cv2.cvtColor(np.asarray(bgr, dtype=np.uint8), cv2.COLOR_BGR2GRAY,
                                dst=sc.get("gray", shape, np.uint8))
            # threshold byte = 256 p(gray), p linear from dark_dropout_prob at 0 to 0 at
            # dark_intensity (saturating arithmetic clips it to [0, 255])
            cv2.addWeighted(gray, -self._dark_slope, gray, 0.0, self._dark_offset, dst=thr,
                            dtype=cv2.CV_8U)
            # on edges P = 1 - (1 - p_edge)(1 - p_dark): t -> t (1 - p_edge) + 256 p_edge
            both = cv2.addWeighted(thr, 1.0 - p.edge_dropout_prob, thr, 0.0, self._edge_thr_offset,
                                   dst=sc.get("both", shape, np.uint8), dtype=cv2.CV_8U)
            cv2.copyTo(both, edge, thr)
        else:
            cv2.bitwise_and(edge, self._edge_thr, dst=thr)      # 255 & t = t on edges
        keep = cv2.compare(raw[1], thr, cv2.CMP_GE, dst=sc.get("keep", shape, np.uint8))
        graz = cv2.subtract(grazing, no_grazing, dst=sc.get("graz_drop", shape, np.uint8))
        cv2.subtract(keep, graz, dst=keep)
        cv2.bitwise_and(keep, cv2.inRange(mm, self._min_mm, self._max_mm, dst=thr), dst=keep)
        if not all_valid:
            cv2.bitwise_and(keep, valid, dst=keep)
        out = cv2.bitwise_and(mm, mm, mask=keep)         # new array, 0 where not kept
        if glossy_mask is not None:
            self._apply_glossy(out, glossy_mask, rng)
        return out

    def _apply_glossy(self, out: np.ndarray, glossy_mask: np.ndarray,
                      rng: np.random.Generator) -> None:
        """In place on ``out`` (uint16 mm): dropout and multipath outliers on glossy pixels."""
        p = self.params
        mask = np.asarray(glossy_mask, dtype=bool)
        if mask.shape != out.shape:
            raise ValueError(f"KinectDepthModel.apply: glossy_mask shape {mask.shape} != {out.shape}")
        flat = out.reshape(-1)
        idx = np.flatnonzero(mask)
        idx = idx[flat[idx] > 0]
        if idx.size == 0:
            return
        uu = rng.random(idx.size)
        drop = uu < p.glossy_dropout_prob
        outlier = (~drop) & (uu < p.glossy_dropout_prob + p.glossy_outlier_prob)
        vals = flat[idx].astype(np.float64)
        if p.glossy_outlier_prob > 0.0:
            frac = (uu - p.glossy_dropout_prob) / p.glossy_outlier_prob
            vals = np.where(outlier, vals * (1.0 + frac * p.glossy_outlier_max_rel), vals)
        vals = np.where(drop, 0.0, np.rint(vals))
        vals = np.where(vals > self._max_mm, 0.0, vals)
        flat[idx] = vals.astype(np.uint16)


# ----------------------------------------------------------------------------------------------
# Wrist stereo (plane sweep) disparity
# ----------------------------------------------------------------------------------------------

# focal length (px) of the 720 px wide, 45 deg horizontal field-of-view left camera
_STEREO_DEFAULT_F_PX = 0.5 * 720 / math.tan(0.5 * math.radians(45.0))


@dataclass(frozen=True)
class StereoParams:
    """Parameters of :class:`StereoDisparityModel` (a plane-sweep stereo on the wrist)."""

    f_px: float = _STEREO_DEFAULT_F_PX       # focal length of the left camera (px), ~869.1
    baseline_m: float = 0.06                 # stereo baseline T (m)
    z_min_m: float = 0.20                    # nearest plane (m)
    z_max_m: float = 0.40                    # farthest plane (m)
    n_planes: int = 30                       # planes uniformly spaced in depth, ends included
    plane_noise_std: float = 0.3             # depth noise before quantisation (plane steps)
    plane_noise_clip: float = 1.0            # ... clipped to +/- this (steps): at most one plane off
    texture_window_px: int = 7               # window (px) over which horizontal texture is averaged
    texture_ref: float = 4.0                 # texture (mean |dI/du|, grey levels/px) with no extra dropout
    lowtex_dropout_prob: float = 0.6         # extra dropout probability on a uniform region (texture 0)
    dropout_prob: float = 0.005              # dropout probability everywhere
    glossy_bias_m: float = 0.012             # glossy pixels appear this much closer (m)
    glossy_bias_std_m: float = 0.004         # spread of that bias (m)
    glossy_dropout_prob: float = 0.2         # extra dropout on glossy pixels

    def __post_init__(self) -> None:
        name = type(self).__name__
        _check_pos(self, "f_px", "baseline_m", "z_min_m", "z_max_m")
        _check(self.z_min_m < self.z_max_m, name, "z_max_m", self.z_max_m, "> z_min_m")
        # plane indices are bytes; 0 and n_planes + 1 stand for "out of range"
        _check(2 <= self.n_planes <= _BYTE_LEVELS - 2, name, "n_planes", self.n_planes,
               f"in [2, {_BYTE_LEVELS - 2}]")
        _check_nonneg(self, "plane_noise_std", "plane_noise_clip", "glossy_bias_m",
                      "glossy_bias_std_m")
        _check_pos(self, "texture_ref")
        _check(self.texture_window_px >= 1, name, "texture_window_px", self.texture_window_px, ">= 1")
        _check_prob(self, "lowtex_dropout_prob", "dropout_prob", "glossy_dropout_prob")

    @classmethod
    def from_dict(cls, d: Optional[Mapping[str, Any]]) -> "StereoParams":
        """Defaults overridden by ``d`` (e.g. from YAML); unknown keys raise ConfigError (a ValueError)."""
        return _params_from_dict(cls, d)

    @property
    def plane_step_m(self) -> float:
        """Depth step between planes (m)."""
        return (self.z_max_m - self.z_min_m) / (self.n_planes - 1)


class StereoDisparityModel:
    """Plane-sweep stereo: perfect depth (m) -> float32 disparity (px), 0.0 = invalid.

    Depth plus sub-plane noise is quantised to the nearest of ``n_planes`` planes
    ``z_k = z_min + k dz`` and reported as disparity ``f T / z_k``. Pixels whose true depth is
    outside [z_min, z_max] are invalid, as are random dropouts, more of them where the left image
    has little horizontal texture (as a block matcher's texture threshold) and on glossy pixels,
    which are also biased toward the camera. Per-call noise comes from ``rng``. An instance keeps
    work arrays between calls: use one instance per thread.
    """

    # byte index offset: 0 means "below the nearest plane", 1..n_planes the planes
    _INDEX_OFFSET = 1

    def __init__(self, params: Optional[StereoParams], rng: np.random.Generator) -> None:
        """``params`` None means the defaults; ``rng`` supplies all per-frame noise."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"StereoDisparityModel: rng must be a numpy.random.Generator, "
                            f"got {type(rng).__name__}")
        self.params = params if params is not None else StereoParams()
        self._rng = rng
        self._scratch = _Scratch()
        p = self.params
        step = p.plane_step_m
        self._ft = p.f_px * p.baseline_m
        self.plane_depths_m: np.ndarray = p.z_min_m + step * np.arange(p.n_planes)
        """Depths of the planes (m), nearest first."""
        self.disparity_levels: np.ndarray = (self._ft / self.plane_depths_m).astype(np.float32)
        """Disparity (px) of each plane, largest first."""
        lut = np.zeros(_BYTE_LEVELS, dtype=np.float32)
        lut[self._INDEX_OFFSET:self._INDEX_OFFSET + p.n_planes] = self.disparity_levels
        self._disp_lut = lut
        self._noise_lut = np.clip(p.plane_noise_std * _NORMAL_TABLE_F64, -p.plane_noise_clip,
                                  p.plane_noise_clip).astype(np.float32)        # plane steps
        # glossy pixels: sub-plane noise plus a bias toward the camera of glossy_bias_m with
        # spread glossy_bias_std_m, drawn from the same byte as one normal (plane steps)
        plane_noise_var = float(np.mean(self._noise_lut.astype(np.float64) ** 2))
        glossy_std = math.sqrt(plane_noise_var + (p.glossy_bias_std_m / step) ** 2)
        self._glossy_noise_lut = (glossy_std * _NORMAL_TABLE_F64
                                  - p.glossy_bias_m / step).astype(np.float32)
        texture = np.arange(_BYTE_LEVELS, dtype=np.float64)
        p_tex = p.lowtex_dropout_prob * np.clip(1.0 - texture / p.texture_ref, 0.0, 1.0)
        p_matte = 1.0 - (1.0 - p.dropout_prob) * (1.0 - p_tex)
        self._tex_lut = _probability_threshold(p_matte)
        self._base_thr = int(self._tex_lut[-1])
        # on glossy pixels, threshold t -> t (1 - p_g) + 256 p_g: P = 1 - (1 - P_t)(1 - p_g)
        self._glossy_thr_gain = 1.0 - p.glossy_dropout_prob
        self._glossy_thr_offset = _BYTE_LEVELS * p.glossy_dropout_prob
        self._scale = 1.0 / step
        self._offset = self._INDEX_OFFSET - p.z_min_m / step

    # -- message fields ----------------------------------------------------------------------
    def reseed_noise(self, rng: np.random.Generator) -> None:
        """Draw the per-frame noise from ``rng`` from now on."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError("reseed_noise: rng must be a numpy.random.Generator")
        self._rng = rng

    @property
    def min_disparity(self) -> float:
        """Smallest valid disparity f T / z_max (px)."""
        return float(self._ft / self.params.z_max_m)

    @property
    def max_disparity(self) -> float:
        """Largest valid disparity f T / z_min (px)."""
        return float(self._ft / self.params.z_min_m)

    @property
    def delta_d(self) -> float:
        """Smallest step between two disparity levels (px; between the two farthest planes)."""
        return float(self.disparity_levels[-2] - self.disparity_levels[-1])

    @property
    def f_px(self) -> float:
        """Focal length f (px) of the DisparityImage."""
        return float(self.params.f_px)

    @property
    def baseline_m(self) -> float:
        """Baseline T (m) of the DisparityImage."""
        return float(self.params.baseline_m)

    def disparity_to_z(self, disparity: np.ndarray) -> np.ndarray:
        """Depth z = f T / d (float32, m) of a disparity image (px); invalid (<= 0) -> 0."""
        d = np.asarray(disparity, dtype=np.float32)
        out = np.zeros_like(d)
        np.divide(np.float32(self._ft), d, out=out, where=d > 0.0)
        return out

    def _texture_half(self, bgr: np.ndarray) -> np.ndarray:
        """Horizontal texture on a half-resolution grid (scratch uint8 array)."""
        sc = self._scratch
        img = np.asarray(bgr, dtype=np.uint8)
        h, w = img.shape[:2]
        half = (max(1, -(-h // 2)), max(1, -(-w // 2)))
        gray = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY, dst=sc.get("gray", (h, w), np.uint8))
        small = cv2.resize(gray, (half[1], half[0]), dst=sc.get("gray2", half, np.uint8),
                           interpolation=cv2.INTER_AREA)
        grad = cv2.Sobel(small, cv2.CV_16S, 1, 0, dst=sc.get("grad2", half, np.int16), ksize=3)
        # 3x3 Sobel = 8 x the difference per half-res pixel = 16 x per full-res pixel
        mag = cv2.convertScaleAbs(grad, dst=sc.get("mag2", half, np.uint8),
                                  alpha=_SOBEL3_GAIN_INV / _HALF)
        win = max(1, int(round(self.params.texture_window_px / _HALF)))
        return cv2.blur(mag, (win, win), dst=sc.get("tex2", half, np.uint8))

    def texture(self, bgr: np.ndarray) -> np.ndarray:
        """Horizontal texture (uint8 (H, W), grey levels per px, saturating) of the left image:
        mean |dI/du| over ``texture_window_px`` windows, the quantity a block matcher's texture
        threshold tests (3x3 Sobel, estimated on a half-resolution grid)."""
        h, w = bgr.shape[:2]
        return cv2.resize(self._texture_half(bgr), (w, h), interpolation=cv2.INTER_NEAREST)

    def apply(self, z_m: np.ndarray, bgr: Optional[np.ndarray] = None,
              glossy_mask: Optional[np.ndarray] = None) -> np.ndarray:
        """Disparity image (new float32 (H, W) array, px; 0.0 = invalid) of the perfect depth
        ``z_m`` (m; non-finite or <= 0 = nothing seen), the left colour image ``bgr`` (uint8
        (H, W, 3), optional: no texture dropout without it) and ``glossy_mask`` (bool (H, W),
        optional)."""
        p = self.params
        rng = self._rng
        sc = self._scratch
        z = np.ascontiguousarray(z_m, dtype=np.float32)
        if z.ndim != 2:
            raise ValueError(f"StereoDisparityModel.apply: z_m must be (H, W), got {z.shape}")
        shape = z.shape
        gm = None
        if glossy_mask is not None:
            gm = np.ascontiguousarray(glossy_mask, dtype=bool).view(np.uint8)
            if gm.shape != shape:
                raise ValueError(f"StereoDisparityModel.apply: glossy_mask shape {gm.shape} != {shape}")
        if bgr is not None and bgr.shape[:2] != shape:
            raise ValueError(f"StereoDisparityModel.apply: bgr shape {bgr.shape} != {shape}")
        u = _random_bytes(rng, (2,) + shape)         # depth noise, dropout
        noise = cv2.LUT(u[0], self._noise_lut, dst=sc.get("noise", shape, np.float32))
        if gm is not None:
            glossy = cv2.LUT(u[0], self._glossy_noise_lut, dst=sc.get("gnoise", shape, np.float32))
            cv2.copyTo(glossy, gm, noise)
        # plane index + offset, rounded and saturated to a byte in one pass
        index = cv2.addWeighted(z, self._scale, noise, 1.0, self._offset,
                                dst=sc.get("index", shape, np.uint8), dtype=cv2.CV_8U)
        keep = cv2.compare(z, float(p.z_min_m), cv2.CMP_GE, dst=sc.get("keep", shape, np.uint8))
        t8 = cv2.compare(z, float(p.z_max_m), cv2.CMP_LE, dst=sc.get("t8", shape, np.uint8))
        cv2.bitwise_and(keep, t8, dst=keep)
        if bgr is None and gm is None:
            drop = cv2.compare(u[1], self._base_thr, cv2.CMP_LT, dst=t8)
        else:
            thr = t8
            if bgr is not None:
                tex = self._texture_half(bgr)
                thr_half = cv2.LUT(tex, self._tex_lut, dst=sc.get("thr2", tex.shape, np.uint8))
                if thr_half.shape[0] * 2 == shape[0] and thr_half.shape[1] * 2 == shape[1]:
                    cv2.pyrUp(thr_half, dst=thr)           # fastest exact 2x up-sampling
                else:
                    cv2.resize(thr_half, (shape[1], shape[0]), dst=thr,
                               interpolation=cv2.INTER_NEAREST)
            else:
                thr.fill(self._base_thr)
            if gm is not None:
                thr_g = cv2.addWeighted(thr, self._glossy_thr_gain, thr, 0.0, self._glossy_thr_offset,
                                        dst=sc.get("thr_g", shape, np.uint8), dtype=cv2.CV_8U)
                cv2.copyTo(thr_g, gm, thr)
            drop = cv2.compare(u[1], thr, cv2.CMP_LT, dst=t8)
        cv2.bitwise_not(drop, dst=drop)
        cv2.bitwise_and(keep, drop, dst=keep)
        cv2.bitwise_and(index, keep, dst=index)
        return cv2.LUT(index, self._disp_lut)


# ----------------------------------------------------------------------------------------------
# Colour noise
# ----------------------------------------------------------------------------------------------

def add_color_noise(bgr: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """``bgr`` (uint8) plus i.i.d. Gaussian noise of std ``sigma`` (grey levels), rounded and
    saturated to uint8; a new array. ``sigma`` = 0 returns a copy."""
    img = np.asarray(bgr, dtype=np.uint8)
    if sigma < 0.0 or not math.isfinite(sigma):
        raise ValueError(f"add_color_noise: sigma must be finite and >= 0, got {sigma}")
    if sigma == 0.0:
        return img.copy()
    flat = img.reshape(img.shape[0], -1) if img.ndim >= 2 else img.reshape(1, -1)
    table = np.clip(np.rint(sigma * _NORMAL_TABLE_F64), -_INT16_MAX, _INT16_MAX)
    # int8 noise (half the memory traffic of int16) whenever it fits, i.e. sigma < ~44
    table = table.astype(np.int8 if np.abs(table).max() <= _INT8_MAX else np.int16)
    noise = cv2.LUT(_random_bytes(rng, flat.shape), table)
    return cv2.add(flat, noise, dtype=cv2.CV_8U).reshape(img.shape)
