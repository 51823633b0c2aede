"""Loading and checking the package's YAML configuration (config/*.yaml).

One source of truth for numbers: the launch files load the same files with ``rosparam``, and
the in-process code loads them with :func:`load_config`.
"""
from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

import yaml


class ConfigError(ValueError):
    """A configuration value is missing, of the wrong kind or out of range.

    The message always names the parameter and the offending value.
    """


def package_root() -> Path:
    """The folder that holds config/ and urdf/: the source tree (a checkout, or a catkin devel
    space linked to it), else $HYBRID_VS_SHARE, else the installed package's share folder as
    rospkg finds it (``catkin_make install``)."""
    source = Path(__file__).resolve().parents[2]
    if (source / "config").is_dir():
        return source
    if os.environ.get("HYBRID_VS_SHARE"):
        return Path(os.environ["HYBRID_VS_SHARE"])
    try:
        import rospkg
    except ImportError as err:
        raise ConfigError(f"hybrid_vs: no config/ next to {source}, and no rospkg to find the installed "
                          "package; set HYBRID_VS_SHARE") from err
    try:
        return Path(rospkg.RosPack().get_path("hybrid_vs"))
    except rospkg.ResourceNotFound as err:
        raise ConfigError(f"hybrid_vs: no config/ next to {source} and the package is not installed "
                          f"where rospkg looks ({err}); set HYBRID_VS_SHARE") from err


PACKAGE_ROOT = package_root()
CONFIG_DIR = PACKAGE_ROOT / "config"
URDF_DIR = PACKAGE_ROOT / "urdf"


def config_path(name: str) -> Path:
    """Path of ``config/<name>.yaml`` (``name`` without the extension)."""
    return CONFIG_DIR / f"{name}.yaml"


def load_yaml(path: Path | str) -> Any:
    """Parse one YAML file; a syntax error becomes a ConfigError naming the file."""
    path = Path(path)
    try:
        with path.open("r", encoding="utf-8") as stream:
            return yaml.safe_load(stream)
    except yaml.YAMLError as err:
        raise ConfigError(f"{path}: not valid YAML: {err}") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read: {err}") from err


def load_config(name: str) -> dict:
    """Load ``config/<name>.yaml`` as a dict (ConfigError if it is not a mapping)."""
    data = load_yaml(config_path(name))
    if not isinstance(data, dict):
        raise ConfigError(f"config/{name}.yaml: expected a mapping at the top level, got {type(data).__name__}")
    return data


def require_keys(section: Mapping[str, Any], keys: Iterable[str], where: str) -> None:
    """Raise ConfigError naming the first of ``keys`` missing from ``section``."""
    for key in keys:
        if key not in section:
            raise ConfigError(f"{where}: missing '{key}'")


def reject_unknown(section: Mapping[str, Any], allowed: Iterable[str], where: str) -> None:
    """Raise ConfigError naming the first key of ``section`` not in ``allowed``."""
    allowed = set(allowed)
    for key in section:
        if key not in allowed:
            raise ConfigError(f"{where}: unknown key '{key}' (known: {', '.join(sorted(allowed))})")


def as_float(value: Any, name: str, lo: float = -math.inf, hi: float = math.inf) -> float:
    """``value`` as a finite float in [lo, hi], else ConfigError naming ``name`` and the value."""
    if isinstance(value, bool):
        raise ConfigError(f"{name}: expected a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{name}: expected a number, got {value!r}") from err
    if not math.isfinite(out) or out < lo or out > hi:
        raise ConfigError(f"{name}: {value!r} is out of range [{lo}, {hi}]")
    return out


def as_bool(value: Any, name: str) -> bool:
    """``value`` if it is a bool (YAML true / false), else ConfigError naming ``name``."""
    if not isinstance(value, bool):
        raise ConfigError(f"{name}: expected true or false, got {value!r}")
    return value


def as_vector(value: Any, name: str, length: int) -> list[float]:
    """``value`` as a list of ``length`` finite floats, else ConfigError."""
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes)) or len(value) != length:
        raise ConfigError(f"{name}: expected a list of {length} numbers, got {value!r}")
    return [as_float(v, f"{name}[{i}]") for i, v in enumerate(value)]


def as_choice(value: Any, name: str, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices``, else ConfigError listing them."""
    choices = list(choices)
    if value not in choices:
        raise ConfigError(f"{name}: {value!r} is not one of {', '.join(choices)}")
    return str(value)


Converter = Callable[[Any, str], Any]  # (value, name) -> checked value, or ConfigError


def checked_fields(spec: Mapping[str, Any], converters: Mapping[str, Converter], where: str) -> dict:
    """The keys of ``spec`` passed through their converter (``converters[key](value,
    'where.key')``); ConfigError for a key without one. For a dataclass's ``from_dict``."""
    reject_unknown(spec, converters, where)
    return {key: converters[key](value, f"{where}.{key}") for key, value in spec.items()}


def float_in(lo: float, hi: float) -> Converter:
    """A converter to a float in [lo, hi]."""
    return lambda value, name: as_float(value, name, lo, hi)


def choice_of(choices: Iterable[str]) -> Converter:
    """A converter to one of ``choices``."""
    choices = tuple(choices)
    return lambda value, name: as_choice(value, name, choices)


def vector_of(length: int, lo: float = -math.inf) -> Converter:
    """A converter to a tuple of ``length`` floats, each >= ``lo``."""
    def convert(value: Any, name: str) -> tuple:
        vec = as_vector(value, name, length)
        if min(vec) < lo:
            raise ConfigError(f"{name}: values must be >= {lo}, got {vec}")
        return tuple(vec)
    return convert
