"""The wrist stereo model: perfect depth (m) -> the float32 image of a ``stereo_msgs/DisparityImage``
(px). Units: m unless a name says ``_px``."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Optional

import cv2
import numpy as np

from hybrid_vs.sim.highlight import specular_lobe
from hybrid_vs.sim.sensor_noise import (
    _BILINEAR_STD_GAIN,
    _BYTE_LEVELS,
    _HALF,
    _NORMAL_TABLE_F64,
    _SOBEL3_GAIN_INV,
    _check,
    _check_nonneg,
    _check_pos,
    _check_prob,
    _params_from_dict,
    _probability_threshold,
    _random_bytes,
    _Scratch,
)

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


@dataclass(frozen=True)
class StereoErrors:
    """The real cell's stereo error sources (config/sim.yaml ``errors``) as
    :class:`StereoDisparityModel` applies them; all off by default."""

    block_px: int = 0                  # > 1: the sub-plane noise is shared over blocks this size
    pixel_noise_std: float = 0.0       # the per-pixel noise left within a block (plane steps)
    fattening_px: int = 0              # the nearer disparity spreads this far across a depth edge
    specular_on_prob: float = 0.0      # per frame: a false match at the glossy highlight
    specular_peak_bias_m: float = 0.0  # toward the camera, at the highlight's centre
    specular_exponent: float = 20.0
    half_occlusion: bool = False       # what the right camera cannot see has no match

    @classmethod
    def from_sources(cls, errors: Mapping[str, Mapping[str, float]]) -> "StereoErrors":
        kw: dict[str, Any] = {}
        if "stereo_block_matching" in errors:
            kw.update(block_px=int(round(errors["stereo_block_matching"]["block_px"])),
                      pixel_noise_std=errors["stereo_block_matching"]["pixel_noise_std"])
        if "stereo_edge_fattening" in errors:
            kw["fattening_px"] = int(round(errors["stereo_edge_fattening"]["fattening_px"]))
        if "stereo_specular" in errors:
            spec = errors["stereo_specular"]
            kw.update(specular_on_prob=spec["on_prob"], specular_peak_bias_m=spec["peak_bias_m"],
                      specular_exponent=spec["exponent"])
        kw["half_occlusion"] = "stereo_half_occlusion" in errors
        return cls(**kw)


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

    def __init__(self, params: Optional[StereoParams], rng: np.random.Generator,
                 errors: Optional[StereoErrors] = None) -> None:
        """``params`` None means the defaults; ``rng`` supplies all per-frame noise; ``errors``:
        the real cell's extra sources (None: none)."""
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"StereoDisparityModel: rng must be a numpy.random.Generator, "
                            f"got {type(rng).__name__}")
        self.params = params if params is not None else StereoParams()
        self.errors = errors if errors is not None else StereoErrors()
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
        # with block matching, the sub-plane noise is the blocks' and each pixel keeps only
        # pixel_noise_std of its own
        blocks = self.errors.block_px > 1
        pixel_std = self.errors.pixel_noise_std if blocks else p.plane_noise_std
        self._noise_lut = np.clip(pixel_std * _NORMAL_TABLE_F64, -p.plane_noise_clip,
                                  p.plane_noise_clip).astype(np.float32)        # plane steps
        self._block_std = p.plane_noise_std if blocks else 0.0
        # the blocks' nodes: one normal byte each, scaled so the bilinear field keeps block_std
        self._block_lut = (self._block_std * _BILINEAR_STD_GAIN * _NORMAL_TABLE_F64).astype(np.float32)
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
              glossy_mask: Optional[np.ndarray] = None, intr: Optional[Any] = None,
              light_optical: Optional[np.ndarray] = None) -> np.ndarray:
        """Disparity image (new float32 (H, W) array, px; 0.0 = invalid) of the perfect depth
        ``z_m`` (m; non-finite or <= 0 = nothing seen), the left colour image ``bgr`` (uint8
        (H, W, 3), optional: no texture dropout without it) and ``glossy_mask`` (bool (H, W),
        optional). The specular false matches need the intrinsics ``intr`` and the unit vector
        toward the light in the optical frame, ``light_optical``."""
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
        if self._block_std > 0.0:
            noise += self._block_noise(shape, rng)
        if gm is not None and self.errors.specular_peak_bias_m > 0.0 and intr is not None \
                and light_optical is not None and rng.random() < self.errors.specular_on_prob:
            self._specular(noise, z, gm, intr, np.asarray(light_optical, dtype=float))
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
        if self.errors.half_occlusion:
            keep[self.half_occluded(z)] = 0
        cv2.bitwise_and(index, keep, dst=index)
        disparity = cv2.LUT(index, self._disp_lut)
        if self.errors.fattening_px > 0:
            self._fatten(disparity)
        return disparity

    # -- the real cell's error sources --------------------------------------------------------
    def _block_noise(self, shape: tuple, rng: np.random.Generator) -> np.ndarray:
        """A smooth field of sub-plane noise (plane steps, std ``plane_noise_std``) over blocks of
        ``block_px``: a block matcher's window gives neighbouring pixels nearly the same error, so a
        patch snaps to one plane as a whole."""
        b = self.errors.block_px
        nodes_shape = (int(math.ceil(shape[0] / b)) + 1, int(math.ceil(shape[1] / b)) + 1)
        nodes = cv2.LUT(_random_bytes(rng, nodes_shape), self._block_lut)
        return cv2.resize(nodes, (shape[1], shape[0]), dst=self._scratch.get("block", shape, np.float32),
                          interpolation=cv2.INTER_LINEAR)

    def _specular(self, noise: np.ndarray, z: np.ndarray, glossy: np.ndarray, intr: Any,
                  light: np.ndarray) -> None:
        """In place on ``noise`` (plane steps): glossy pixels read nearer by up to
        ``specular_peak_bias_m`` where the surface normal (from the depth image) is close to the
        half vector of the view and the light: (n . h)^exponent, a view-dependent highlight."""
        lobe = specular_lobe(z, glossy, intr, light, self.errors.specular_exponent)
        if lobe is None:
            return
        box, weight = lobe
        bias_steps = (self.errors.specular_peak_bias_m / self.params.plane_step_m) * weight
        nb = noise[box]
        nb -= bias_steps.astype(np.float32)

    def half_occluded(self, z_m: np.ndarray) -> np.ndarray:
        """Where the left image sees what the right camera cannot (bool (H, W)): the right camera
        sits ``baseline_m`` along +x, so left pixel u lands at u - d (d = f T / z) in its image,
        and a nearer surface at some u' > u that lands left of it hides it (the ordering
        constraint). Half a pixel of tolerance keeps slanted surfaces visible."""
        z = np.asarray(z_m, dtype=np.float32)
        d = np.zeros(z.shape, np.float32)
        np.divide(np.float32(self._ft), z, out=d, where=np.isfinite(z) & (z > 0.0))
        x_right = np.arange(z.shape[1], dtype=np.float32)[None, :] - d
        # the least right-image column of everything to the right of each pixel
        rightmost_min = np.minimum.accumulate(x_right[:, ::-1], axis=1)[:, ::-1]
        hidden = np.zeros(z.shape, bool)
        hidden[:, :-1] = rightmost_min[:, 1:] < x_right[:, :-1] - 0.5
        return hidden

    def _fatten(self, disparity: np.ndarray) -> None:
        """In place: a block matcher's window spreads the nearer surface's disparity
        ``fattening_px`` across a depth edge, over what lies behind it (or into what it could not
        match)."""
        f = self.errors.fattening_px
        kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (2 * f + 1, 2 * f + 1))
        near = cv2.dilate(disparity, kernel, dst=self._scratch.get("fat", disparity.shape, np.float32))
        jump = cv2.subtract(near, disparity, dst=self._scratch.get("fatjump", disparity.shape, np.float32))
        # a jump of more than two plane steps' disparity is an edge, not a slope
        edge = cv2.compare(jump, float(2.0 * self.delta_d_near), cv2.CMP_GT)
        cv2.copyTo(near, edge, disparity)

    @property
    def delta_d_near(self) -> float:
        """Disparity step between the two nearest planes (px)."""
        return float(self.disparity_levels[0] - self.disparity_levels[1])


