"""Type aliases for the cores' signatures: what a caller may pass for a vector or a table of
numbers (a list, a tuple or a numpy array). The unit is the parameter's own (its name says it)."""
from __future__ import annotations

from typing import Sequence, Union

import numpy as np

Vector = Union[Sequence[float], np.ndarray]            # (n,)
Rows = Union[Sequence[Sequence[float]], Sequence[np.ndarray], np.ndarray]    # (m, n)
