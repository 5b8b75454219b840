"""The reference computation that timings are divided by, and the clock that does the dividing.

Two things make timings on a shared CI machine noisy: other jobs competing for the cores, and the
machine itself (another CPU, another clock speed, other Python and numpy builds).

* Against the first, everything is timed in *CPU time of this process* (``time.process_time``),
  which a job on the other core hardly moves, where wall-clock time can double. Every solver runs
  on one thread, so CPU time is the work done (a route that starts using more threads shows up as
  more CPU time, which is what a one-thread gate should report).
* Against the second, the timings are ratios: one *reference unit* is the CPU time this machine
  needs, right before each round, for a fixed workload of the kinds of work the suite does
  (pure-Python dict, tuple, string and list churn like the model builders, the checker and Pyomo;
  elementwise, scan and sorting numpy kernels like the DP and the SCA bookkeeping; no BLAS, whose
  thread pool would add noise).

:func:`reference_clock` is handed to pytest-benchmark as its timer (``timer=`` of the benchmark mark);
it returns ``process_time() / unit``, so every statistic pytest-benchmark stores and compares (min,
median, ...) is already a ratio. The unit is re-measured, untimed, before every round (the minimum of
a few repeats), so that a machine whose load changes during the session moves unit and round together.
"""

from __future__ import annotations

import time

import numpy as np

#: repeats of the workload per measurement; the minimum is kept (the least disturbed run)
REPEATS = 3

_unit_s: float | None = None


def reference_workload() -> float:
    """About 30-50 ms of fixed work; returns a checksum so that nothing is optimised away."""
    table: dict[tuple[int, int], int] = {}
    for i in range(20_000):
        key = (i % 101, (i * 7) % 89)
        table[key] = table.get(key, 0) + i
    rows = sorted(table.items(), key=lambda kv: (kv[1], kv[0]))
    text = [f"x_{a}_{b}" for (a, b), _ in rows]
    checksum = float(sum(len(t) for t in text) + rows[-1][1])
    rng = np.random.default_rng(20240601)
    values = rng.standard_normal(200_000)
    for _ in range(4):
        values = np.sort(np.abs(np.cumsum(values)) % 7.0 - 3.0)
        checksum += float(np.minimum.reduce(values.reshape(400, 500), axis=1).sum())
    masks = np.arange(1 << 14, dtype=np.int64)
    popcount = np.zeros_like(masks)
    for bit in range(14):
        popcount += (masks >> bit) & 1
    return checksum + float(popcount.sum())


#: the clock of the suite: CPU seconds of this process (all its threads)
now = time.process_time


def measure_unit(repeats: int = REPEATS) -> float:
    """CPU seconds of one reference workload on this machine now (the minimum over ``repeats``)."""
    best = float("inf")
    for _ in range(repeats):
        start = now()
        reference_workload()
        best = min(best, now() - start)
    return best


def set_unit(seconds: float) -> None:
    global _unit_s
    if not seconds > 0:
        raise ValueError(f"the reference unit must be positive, got {seconds}")
    _unit_s = seconds


def current_unit() -> float:
    """The unit in force (measured on first use if nobody set it)."""
    if _unit_s is None:
        set_unit(measure_unit())
    assert _unit_s is not None
    return _unit_s


def reference_clock() -> float:
    """pytest-benchmark's timer: CPU time in reference units (it only uses differences)."""
    return now() / current_unit()
