"""Reading a node's private parameters once, with defaults, and failing loudly on bad ones."""
from __future__ import annotations

import sys
from typing import Any, Callable, Iterable, Optional

import rospy

from hybrid_vs.config import ConfigError, as_bool  # noqa: F401  (as_bool: the nodes import it from here)


class ParamReader:
    """Reads ``~name`` parameters; every bad value is collected, then :meth:`done` logs them
    with ``rospy.logfatal`` and exits non-zero. Unknown private parameters are refused too."""

    def __init__(self) -> None:
        self.errors: list[str] = []
        self.known: set[str] = set()

    def get(self, name: str, default: Any, check: Optional[Callable[[Any, str], Any]] = None) -> Any:
        """The value of ``~name`` (or ``default``), passed through ``check(value, '~name')``."""
        self.known.add(name)
        value = rospy.get_param("~" + name, default)
        if check is None:
            return value
        try:
            return check(value, "~" + name)
        except ConfigError as err:
            self.errors.append(str(err))
            return default

    def fail(self, message: str) -> None:
        """Record a configuration error found outside :meth:`get`."""
        self.errors.append(message)

    def done(self, extra_known: Iterable[str] = ()) -> None:
        """Exit with a fatal log if a parameter was bad or unknown."""
        known = self.known | set(extra_known)
        namespace = rospy.get_name() + "/"
        for full in rospy.get_param_names():
            if full.startswith(namespace):
                name = full[len(namespace):].split("/")[0]
                if name not in known:
                    self.errors.append(f"~{name}: unknown parameter (known: {', '.join(sorted(known))})")
        if self.errors:
            for err in self.errors:
                rospy.logfatal("%s: bad configuration: %s", rospy.get_name(), err)
            sys.exit(2)



def as_int(value: Any, name: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ConfigError(f"{name}: expected an integer in [{lo}, {hi}], got {value!r}")
    return int(value)
