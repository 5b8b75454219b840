"""The documented ranges of user input, checked before any work starts.

Every command and the matrix config use these, so that a bad value is one line and exit 2 at the
start instead of an overflow, a thread storm or a lost computation at the end:

* thread counts: 1 up to the cores this process may use (:func:`machine_cores`);
* seeds: whole numbers >= 0;
* raw objective weights A, B: 0 <= A, B <= ``MAX_WEIGHT`` (1e6), not both 0 (the arc values are
  bounded by ``uavbench.instances.instance.MAX_ARC_VALUE``, so every weighted cost stays far below
  what a double or a MILP solver's "infinity" (1e20 in HiGHS) can hold);
* output paths: the folder exists and is writable, the path is not a folder.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from uavbench.errors import UserError

#: largest raw objective weight accepted (README "Objectives and normalisation")
MAX_WEIGHT = 1e6


def machine_cores() -> int:
    """Cores this process may run on (its CPU affinity where the platform says, else the count)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def check_threads(threads: int, where: str = "--threads") -> int:
    cores = machine_cores()
    if not 1 <= threads <= cores:
        raise UserError(f"{where} must lie in 1..{cores} (the cores of this machine), got {threads}")
    return threads


def check_seed(seed: int, where: str = "--seed") -> int:
    if seed < 0:
        raise UserError(f"{where} must be a whole number >= 0, got {seed}")
    return seed


def check_weights(a: float, b: float, where: str = "--weights") -> tuple[float, float]:
    for v in (a, b):
        if not math.isfinite(v) or not 0.0 <= v <= MAX_WEIGHT:
            raise UserError(f"{where}: each weight must lie in [0, {MAX_WEIGHT:g}], got {a:g},{b:g}")
    if a == 0 and b == 0:
        raise UserError(f"{where}: at least one objective weight must be positive, got {a:g},{b:g}")
    return a, b


def check_output_path(path: str | os.PathLike[str], what: str = "output file") -> None:
    """Fail now if ``path`` cannot be written later: missing or unwritable folder, or a folder."""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise UserError(f"cannot write {what} {str(p)!r}: it is a folder")
    if not folder.is_dir():
        raise UserError(f"cannot write {what} {str(p)!r}: folder {str(folder)!r} does not exist")
    if p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"cannot write {what} {str(p)!r}: permission denied")
    if not p.exists() and not os.access(folder, os.W_OK | os.X_OK):
        raise UserError(f"cannot write {what} {str(p)!r}: folder {str(folder)!r} is not writable")
