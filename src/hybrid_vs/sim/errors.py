"""The real cell's error sources: which are on in a simulated world, and with which values.

config/sim.yaml ``errors:`` lists every source with its values, where each value comes from
(``source:``) and a switch (``enabled:``). ``world: paper`` runs every enabled source;
``world: ideal`` switches them all off: the world as it was before they were modelled (its
sensor models, calibration and mount errors stay), the error budget's zero row.

Each source is read where it acts (the arm in :mod:`hybrid_vs.sim.simulation`, the sensors in
:mod:`hybrid_vs.sim.rendering` and the models, the people in the demonstrator). A source's
systematic part (a Kinect's wiggling phase, the arm's joint deviations) belongs to the cell as
built and is drawn from ``mount_error.seed`` and the source's own stream; its per-frame or
per-step part follows the run's seed.

Units: m, s, rad, px as the key names say.
"""
from __future__ import annotations

import copy
import zlib
from typing import Any, Mapping, Optional

import numpy as np

from hybrid_vs.config import ConfigError, as_float, reject_unknown

WORLDS = ("paper", "ideal")

# source -> {parameter: (lo, hi)}; every source also has ``enabled`` and ``source``
SOURCES: dict[str, dict[str, tuple[float, float]]] = {
    "arm_kinematics": {"length_sigma_m": (0.0, 0.01), "angle_sigma_rad": (0.0, 0.05),
                       "joint_offset_sigma_rad": (0.0, 0.05)},
    "joint_state_noise": {"resolution_rad": (0.0, 0.01)},
    "arm_response": {"latency_s": (0.0, 0.5), "lag_s": (0.0, 0.5)},
    "camera_timing": {"kinect_stamp_jitter_s": (0.0, 0.2), "stereo_stamp_jitter_s": (0.0, 0.2),
                      "delivery_jitter_s": (0.0, 0.5)},
    "clock_offset": {"etoh_offset_s": (-1.0, 1.0)},
    "kinect_wiggling": {"amplitude_m": (0.0, 0.05), "period_m": (0.05, 5.0)},
    "kinect_correlated_noise": {"sigma_gain": (0.0, 10.0), "correlation_px": (2.0, 200.0)},
    "kinect_material_bias": {"dark_bias_m": (-0.05, 0.05)},
    "kinect_multipath": {"gain": (0.0, 0.5), "window_px": (3.0, 101.0)},
    "kinect_flying_pixels": {"edge_dropout_prob": (0.0, 1.0)},
    "kinect_registration": {"sigma_px": (0.0, 5.0)},
    "kinect_intrinsics": {"focal_sigma_rel": (0.0, 0.1), "principal_sigma_px": (0.0, 20.0)},
    "stereo_block_matching": {"block_px": (1.0, 31.0), "pixel_noise_std": (0.0, 1.0)},
    "stereo_edge_fattening": {"fattening_px": (0.0, 15.0)},
    "stereo_specular": {"on_prob": (0.0, 1.0), "peak_bias_m": (0.0, 0.1), "exponent": (1.0, 200.0)},
    "stereo_half_occlusion": {},
    "stereo_motion_blur": {"exposure_s": (0.0, 0.1)},
    "color_specular": {"peak_fraction": (0.0, 1.0), "exponent": (1.0, 200.0)},
    "shadows": {"map_px": (64.0, 2048.0), "half_extent_m": (0.5, 5.0)},
    "lighting": {"gain_amplitude": (0.0, 0.5), "period_s": (1.0, 600.0), "frame_sigma": (0.0, 0.2)},
    "person_walks": {"first_s": (0.0, 600.0), "period_s": (2.0, 600.0), "speed_mps": (0.1, 3.0),
                     "lane_x_m": (0.5, 3.0), "reach_y_m": (0.1, 3.0)},
    "color_depth_offset": {"max_offset_s": (0.0, 0.1)},
    "motion_blur": {"exposure_s": (0.0, 0.1)},
    "hand_tremor": {"tremor_amplitude_m": (0.0, 0.01), "tremor_hz": (1.0, 30.0),
                    "drift_sigma_m": (0.0, 0.05), "drift_period_s": (0.5, 60.0)},
    "ball_yields": {},
}


def validate_errors(world: Any, errors: Any) -> dict:
    """Check ``world`` and the ``errors`` section; ConfigError names the bad key and value."""
    if world not in WORLDS:
        raise ConfigError(f"sim.world: {world!r} is not one of {', '.join(WORLDS)}")
    if errors is None:
        return {}
    if not isinstance(errors, Mapping):
        raise ConfigError(f"sim.errors: expected a mapping, got {type(errors).__name__}")
    reject_unknown(errors, SOURCES, "sim.errors")
    for name, spec in errors.items():
        where = f"sim.errors.{name}"
        if not isinstance(spec, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(spec).__name__}")
        reject_unknown(spec, set(SOURCES[name]) | {"enabled", "source"}, where)
        if not isinstance(spec.get("enabled", True), bool):
            raise ConfigError(f"{where}.enabled: expected true or false, got {spec['enabled']!r}")
        if not isinstance(spec.get("source", ""), str) or not spec.get("source"):
            raise ConfigError(f"{where}.source: say where the values come from")
        for key, (lo, hi) in SOURCES[name].items():
            if key not in spec:
                raise ConfigError(f"{where}: missing '{key}'")
            as_float(spec[key], f"{where}.{key}", lo, hi)
    return dict(errors)


def active_errors(sim_cfg: Mapping[str, Any]) -> dict[str, dict[str, float]]:
    """The enabled sources of a (validated) sim config in its world: {source: {param: value}};
    empty for ``world: ideal``."""
    world = sim_cfg.get("world", "paper")
    errors = validate_errors(world, sim_cfg.get("errors"))
    if world == "ideal":
        return {}
    return {name: {k: float(v) for k, v in spec.items() if k not in ("enabled", "source")}
            for name, spec in errors.items() if spec.get("enabled", True)}


def with_world(sim_cfg: Mapping[str, Any], world: Optional[str] = None, off: tuple[str, ...] = ()) -> dict:
    """A copy of ``sim_cfg`` in ``world`` (None: as it is) with the sources ``off`` disabled
    (ConfigError for an unknown one)."""
    cfg = copy.deepcopy(dict(sim_cfg))
    if world is not None:
        cfg["world"] = world
    errors = cfg.get("errors") or {}
    for name in off:
        if name not in errors:
            raise ConfigError(f"sim.errors: no source {name!r} to switch off (known: {', '.join(sorted(errors))})")
        errors[name] = {**errors[name], "enabled": False}
    validate_errors(cfg.get("world", "paper"), errors)
    return cfg


def stream_rng(seed: int, source: str, *more: int) -> np.random.Generator:
    """The generator of one source's draws for ``seed`` (a build's or a run's): independent of
    every other source, and the same whichever sources are on."""
    return np.random.default_rng([int(seed), zlib.crc32(source.encode()), *[int(m) for m in more]])
