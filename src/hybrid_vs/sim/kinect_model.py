"""The Kinect v2 depth model: perfect depth (m) -> what kinect2_bridge publishes as
``image_depth_rect`` (uint16 mm, 0 = no depth). Units: m unless a name says ``_mm`` or ``_px``."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional, Sequence

import cv2
import numpy as np

from hybrid_vs.perception.camera import PinholeIntrinsics
from hybrid_vs.sim.sensor_noise import (
    _BILINEAR_STD_GAIN,
    _BYTE_LEVELS,
    _MAX_VALID_DEPTH_M,
    _MIN_VALID_DEPTH_M,
    _MM_PER_M,
    _NORMAL_TABLE,
    _SOBEL3_GAIN_INV,
    _check,
    _check_nonneg,
    _check_prob,
    _params_from_dict,
    _probability_threshold,
    _random_bytes,
    _Scratch,
)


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


@dataclass
class _Work:
    """One frame's working state through :meth:`KinectDepthModel.apply`'s steps (scratch arrays):
    the working depth (mm), what sees something, two float work arrays, and what the edge step
    finds (edges, the band near them, its bounding box (x0, y0, x1, y1), the no-grazing band)."""

    z: np.ndarray
    valid: np.ndarray
    all_valid: bool
    f1: np.ndarray
    f2: np.ndarray
    edge: Any = None
    near: Any = None
    box: tuple = (0, 0, 0, 0)
    no_grazing: Any = None


@dataclass(frozen=True)
class KinectErrors:
    """The real cell's Kinect error sources (config/sim.yaml ``errors``, hybrid_vs.sim.errors)
    as :class:`KinectDepthModel` applies them: depth biases added before rounding, all zero when
    off. ``wiggling_phase_rad`` is the sensor's own (drawn per build)."""

    wiggling_amplitude_m: float = 0.0
    wiggling_period_m: float = 1.0
    wiggling_phase_rad: float = 0.0
    correlated_gain: float = 0.0            # std of the correlated field, in units of sigma_z
    correlated_px: float = 24.0             # its correlation length (px)
    dark_bias_m: float = 0.0                # bias at a black surface, linear to 0 at white
    multipath_gain: float = 0.0             # times the depth beyond the neighbourhood's mean
    multipath_window_px: float = 31.0

    @classmethod
    def from_sources(cls, errors: Mapping[str, Mapping[str, float]], build_rng: np.random.Generator) -> "KinectErrors":
        """From the active sources of hybrid_vs.sim.errors.active_errors; ``build_rng`` draws the
        sensor's own wiggling phase."""
        kw: dict[str, float] = {"wiggling_phase_rad": float(build_rng.uniform(0.0, 2.0 * math.pi))}
        if "kinect_wiggling" in errors:
            kw.update(wiggling_amplitude_m=errors["kinect_wiggling"]["amplitude_m"],
                      wiggling_period_m=errors["kinect_wiggling"]["period_m"])
        if "kinect_correlated_noise" in errors:
            kw.update(correlated_gain=errors["kinect_correlated_noise"]["sigma_gain"],
                      correlated_px=errors["kinect_correlated_noise"]["correlation_px"])
        if "kinect_material_bias" in errors:
            kw["dark_bias_m"] = errors["kinect_material_bias"]["dark_bias_m"]
        if "kinect_multipath" in errors:
            kw.update(multipath_gain=errors["kinect_multipath"]["gain"],
                      multipath_window_px=errors["kinect_multipath"]["window_px"])
        return cls(**kw)

    @property
    def any(self) -> bool:
        return bool(self.wiggling_amplitude_m or self.correlated_gain or self.dark_bias_m or self.multipath_gain)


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
                 rng: np.random.Generator, errors: Optional[KinectErrors] = None) -> None:
        """``params`` None means the defaults; ``rng`` supplies the systematic distortion (drawn
        here) and all per-frame noise; ``errors``: the real cell's extra sources (None: none)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"KinectDepthModel: rng must be a numpy.random.Generator, "
                            f"got {type(rng).__name__}")
        self.intr = intr
        self.errors = errors if errors is not None else KinectErrors()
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

    def _bias_mm(self, zs: np.ndarray, gray: Optional[np.ndarray], rng: np.random.Generator) -> np.ndarray:
        """The real cell's depth biases (mm, float32 (H, W), a scratch array) for the working
        depth ``zs`` (mm, distorted): wiggling, multipath, the dark-surface bias and the
        correlated noise, computed on the coarse angle grid and up-sampled."""
        e = self.errors
        sc = self._scratch
        w, h = self.intr.width, self.intr.height
        shape2 = (self._angle_size[1], self._angle_size[0])
        z2 = cv2.resize(zs, self._angle_size, dst=sc.get("bz2", shape2, np.float32), interpolation=cv2.INTER_AREA)
        z2 *= self._inv_mm_factor_coarse                               # m
        b2 = sc.get("b2", shape2, np.float32)
        t2 = sc.get("bt2", shape2, np.float32)
        b2.fill(0.0)
        if e.wiggling_amplitude_m > 0.0:
            np.multiply(z2, np.float32(2.0 * math.pi / e.wiggling_period_m), out=t2)
            t2 += np.float32(e.wiggling_phase_rad)
            np.sin(t2, out=t2)
            b2 += t2 * np.float32(e.wiggling_amplitude_m * _MM_PER_M)
        if e.multipath_gain > 0.0:
            win = max(1, int(round(e.multipath_window_px / self.params.angle_map_downsample)))
            cv2.blur(z2, (win, win), dst=t2, borderType=cv2.BORDER_REPLICATE)
            np.subtract(z2, t2, out=t2)
            np.maximum(t2, 0.0, out=t2)
            b2 += t2 * np.float32(e.multipath_gain * _MM_PER_M)
        if e.dark_bias_m != 0.0 and gray is not None:
            g2 = cv2.resize(gray, self._angle_size, dst=sc.get("bg2", shape2, np.uint8), interpolation=cv2.INTER_AREA)
            # dark_bias (1 - g / 255)
            cv2.addWeighted(g2, -e.dark_bias_m * _MM_PER_M / 255.0, g2, 0.0, e.dark_bias_m * _MM_PER_M,
                            dst=t2, dtype=cv2.CV_32F)
            b2 += t2
        if e.correlated_gain > 0.0:
            step = max(1.0, e.correlated_px / self.params.angle_map_downsample)
            nodes_shape = (int(math.ceil(shape2[0] / step)) + 1, int(math.ceil(shape2[1] / step)) + 1)
            nodes = cv2.LUT(_random_bytes(rng, nodes_shape), _NORMAL_TABLE)
            cv2.resize(nodes, self._angle_size, dst=t2, interpolation=cv2.INTER_LINEAR)
            # sigma_z at normal incidence, c0 + c1 z + c2 z^2 (:meth:`KinectNoiseParams.sigma_z_mm`),
            # in float32 in place
            p = self.params
            sig2 = np.multiply(z2, np.float32(p.axial_c2_mm_per_m2), out=sc.get("bs2", shape2, np.float32))
            sig2 += np.float32(p.axial_c1_mm_per_m)
            sig2 *= z2
            sig2 += np.float32(p.axial_c0_mm)
            sig2 *= np.float32(e.correlated_gain * _BILINEAR_STD_GAIN)
            t2 *= sig2
            b2 += t2
        return cv2.resize(b2, (w, h), dst=sc.get("bias", (h, w), np.float32), interpolation=cv2.INTER_LINEAR)

    # -- the model ---------------------------------------------------------------------------
    def apply(self, z_m: np.ndarray, bgr: Optional[np.ndarray] = None,
              glossy_mask: Optional[np.ndarray] = None) -> np.ndarray:
        """One Kinect frame of the perfect depth ``z_m`` (float (H, W), m; <= 0 or non-finite =
        nothing seen), the registered colour image ``bgr`` (uint8 (H, W, 3), optional: no dark
        dropout without it) and ``glossy_mask`` (bool (H, W), optional). Returns a new uint16
        (H, W) depth image in mm, 0 = no depth. The steps, in order, are the methods below."""
        h, w = self.intr.height, self.intr.width
        z_in = np.ascontiguousarray(z_m, dtype=np.float32)
        if z_in.shape != (h, w):
            raise ValueError(f"KinectDepthModel.apply: z_m shape {z_in.shape} != {(h, w)}")
        if bgr is not None and bgr.shape[:2] != (h, w):
            raise ValueError(f"KinectDepthModel.apply: bgr shape {bgr.shape} != ({h}, {w}, 3)")
        work = self._working_depth(z_in)
        self._find_edges(work)
        self._lateral_noise(work)
        self._over_smoothing(work)
        gray = None
        if bgr is not None:
            gray = cv2.cvtColor(np.asarray(bgr, dtype=np.uint8), cv2.COLOR_BGR2GRAY,
                                dst=self._scratch.get("gray", (h, w), np.uint8))
        mm, grazing, dropout_bytes = self._axial_noise(work, gray)
        out = self._dropouts(work, mm, grazing, dropout_bytes, gray)
        if glossy_mask is not None:
            self._apply_glossy(out, glossy_mask, self._rng)
        return out

    def _working_depth(self, z_in: np.ndarray) -> "_Work":
        """The working depth: mm, times the systematic distortion factor (smooth, so the edge
        test, the lateral jitter and the smoothing are unaffected by it), 0 where nothing is seen."""
        sc = self._scratch
        shape = z_in.shape
        z = sc.get("z", shape, np.float32)
        # np.min/max propagate NaN, so this is False for any invalid pixel
        all_valid = bool(z_in.min() >= _MIN_VALID_DEPTH_M and z_in.max() <= _MAX_VALID_DEPTH_M)
        if all_valid:
            valid = self._all255
            cv2.multiply(z_in, self._mm_factor, dst=z)
        else:
            valid = cv2.inRange(z_in, _MIN_VALID_DEPTH_M, _MAX_VALID_DEPTH_M,
                                dst=sc.get("valid", shape, np.uint8))
            z.fill(0.0)
            cv2.copyTo(z_in, valid, z)
            z *= self._mm_factor
        return _Work(z, valid, all_valid, sc.get("f1", shape, np.float32), sc.get("f2", shape, np.float32))

    def _find_edges(self, work: "_Work") -> None:
        """1. Depth discontinuities: inverse depth is affine in (u, v) on any plane, so its
        Laplacian is ~0 on smooth surfaces (however steep) and ~ the jump at an edge. Also the
        band near them (``lateral_band_px``) and its bounding box, where steps 2 and 3 work."""
        p, sc, z, f1, f2 = self.params, self._scratch, work.z, work.f1, work.f2
        cv2.divide(1.0, z, dst=f2)                    # inf where nothing is seen
        cv2.Laplacian(f2, cv2.CV_32F, dst=f1, ksize=1, borderType=cv2.BORDER_REPLICATE)
        np.abs(f1, out=f1)
        f2 *= np.float32(p.edge_jump_rel)
        work.edge = cv2.compare(f1, f2, cv2.CMP_GT, dst=sc.get("edge0", z.shape, np.uint8))
        work.near = cv2.dilate(work.edge, self._near_kernel, dst=sc.get("near", z.shape, np.uint8))
        x0, y0, bw, bh = cv2.boundingRect(work.near)
        work.box = (x0, y0, x0 + bw, y0 + bh)

    def _lateral_noise(self, work: "_Work") -> None:
        """2. Lateral noise: near edges, depth and edges move by a smooth random displacement
        field (nodes every ``lateral_correlation_px``, bilinear). Then the edge mask is grown by
        ``edge_band_px`` (and, wider, the band with no grazing dropout)."""
        p, sc, rng = self.params, self._scratch, self._rng
        z, edge, near, f1, f2, valid = work.z, work.edge, work.near, work.f1, work.f2, work.valid
        x0, y0, x1, y1 = work.box
        if p.lateral_sigma_px > 0.0 and p.lateral_band_px > 0 and x1 > x0:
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
            if not work.all_valid:  # pixels that see nothing (z = 0) moved too
                cv2.compare(zb, 0.0, cv2.CMP_GT, dst=valid[box])
        work.no_grazing = cv2.dilate(edge, self._no_grazing_kernel, dst=sc.get("nograz", z.shape, np.uint8))
        if p.edge_band_px > 0:
            work.edge = cv2.dilate(edge, self._edge_kernel, dst=sc.get("edge2", z.shape, np.uint8))

    def _over_smoothing(self, work: "_Work") -> None:
        """3. Over-smoothing, the driver's spatial filter (a Gaussian, normalised when some pixels
        see nothing), in place near edges: flying pixels, rounded small objects. Elsewhere a
        Gaussian leaves smooth surfaces as they are (to ~curvature x sigma^2, << noise)."""
        p, sc = self.params, self._scratch
        z, f1, f2, valid = work.z, work.f1, work.f2, work.valid
        h, w = z.shape
        x0, y0, x1, y1 = work.box
        k = p.smoothing_kernel_px
        if p.smoothing_sigma_px > 0.0 and k > 1 and x1 > x0:
            halo = k // 2
            hbox = (slice(max(0, y0 - halo), min(h, y1 + halo)), slice(max(0, x0 - halo), min(w, x1 + halo)))
            zh, f1h, f2h = z[hbox], f1[hbox], f2[hbox]
            cv2.GaussianBlur(zh, (k, k), p.smoothing_sigma_px, dst=f1h, borderType=cv2.BORDER_REPLICATE)
            if not work.all_valid:
                np.copyto(f2h, valid[hbox])
                f2h *= np.float32(1.0 / 255.0)
                wh = sc.get("f3", z.shape, np.float32)[hbox]
                cv2.GaussianBlur(f2h, (k, k), p.smoothing_sigma_px, dst=wh,
                                 borderType=cv2.BORDER_REPLICATE)
                np.divide(f1h, wh, out=f1h, where=wh > 0.0)
            np.copyto(z[y0:y1, x0:x1], f1[y0:y1, x0:x1])    # the interior of the halo box

    def _axial_noise(self, work: "_Work", gray: Optional[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """4. Axial noise sigma_z(z, theta) with the systematic distortion, and the real cell's
        biases (:meth:`_bias_mm`), in mm; rounded. Returns (depth mm uint16, grazing mask, the
        dropout bytes drawn with the noise)."""
        zs, f1 = work.z, work.f1
        h, w = zs.shape
        sig, grazing = self._sigma_mm(zs, True)
        raw = _random_bytes(self._rng, (2, h, w))            # normal; dropout (edges and dark)
        sig *= cv2.LUT(raw[0], _NORMAL_TABLE, dst=f1)
        if self.errors.any:
            sig += self._bias_mm(zs, gray, self._rng)
        mm = cv2.add(zs, sig, dst=self._scratch.get("mm", (h, w), np.uint16), dtype=cv2.CV_16U)  # rounds, >= 0
        return mm, grazing, raw[1]

    def _dropouts(self, work: "_Work", mm: np.ndarray, grazing: np.ndarray, dropout_bytes: np.ndarray,
                  gray: Optional[np.ndarray]) -> np.ndarray:
        """5. Dropouts: one byte against a threshold map of P(edge or dark), then grazing angles
        (away from edges) and the range. Returns a new array, 0 where dropped."""
        p, sc = self.params, self._scratch
        shape = mm.shape
        thr = sc.get("t8", shape, np.uint8)
        edge = work.edge
        if gray is not None and p.dark_intensity > 0.0 and p.dark_dropout_prob > 0.0:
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
        keep = cv2.compare(dropout_bytes, thr, cv2.CMP_GE, dst=sc.get("keep", shape, np.uint8))
        graz = cv2.subtract(grazing, work.no_grazing, dst=sc.get("graz_drop", shape, np.uint8))
        cv2.subtract(keep, graz, dst=keep)
        cv2.bitwise_and(keep, cv2.inRange(mm, self._min_mm, self._max_mm, dst=thr), dst=keep)
        if not work.all_valid:
            cv2.bitwise_and(keep, work.valid, dst=keep)
        return cv2.bitwise_and(mm, mm, mask=keep)         # new array, 0 where not kept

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


