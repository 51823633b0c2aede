"""Shared pieces of the simulated sensors' noise models (no pybullet).

Per-pixel random numbers are drawn as raw bytes from a ``numpy.random.Generator``'s bit
generator (``random_raw``): a byte through a 256-level inverse-CDF table is a normal sample (unit
variance, tails cut at 2.9 sigma), a byte against a threshold a Bernoulli draw (probabilities
resolved in steps of 1/256). On a full frame this is about 6x faster than ``standard_normal``
and just as deterministic for a seed. Also here: the parameter dataclasses' ``from_dict`` and
checks, reusable work arrays, and :func:`add_color_noise`.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Optional, Type, TypeVar

import cv2
import numpy as np
from scipy.special import ndtri

from hybrid_vs.config import ConfigError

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
