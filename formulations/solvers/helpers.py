"""Small helpers every adapter may use: one-line error text, timing, rounding, finite numbers.

They live here once, so that no adapter imports another adapter's private helpers.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from uavbench.formulations.model import LinearModel


def one_line(exc: BaseException) -> str:
    """``Type: message``, first line only (a solver's error text may span many lines)."""
    text = f"{type(exc).__name__}: {exc}".strip()
    return text.splitlines()[0] if text else type(exc).__name__


def finite_or_none(value: float | None) -> float | None:
    """The value as a float, or None when it is missing, infinite or NaN (a solver's "no bound")."""
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


@contextmanager
def stopwatch() -> Iterator[list[float]]:
    """``with stopwatch() as t: ...`` leaves the elapsed seconds in ``t[0]``."""
    box = [0.0]
    start = time.perf_counter()
    try:
        yield box
    finally:
        box[0] = time.perf_counter() - start


def round_integers(model: LinearModel, x: np.ndarray) -> np.ndarray:
    """Integer variables rounded to the nearest integer (callback values are not exactly 0/1)."""
    out = np.array(x, dtype=float)
    out[model.is_integer] = np.round(out[model.is_integer])
    return out
