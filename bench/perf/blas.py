"""The OpenBLAS kernel of the performance suite, fixed before numpy loads it.

numpy's bundled OpenBLAS picks its kernel by the CPU (SkylakeX on an AVX-512 Xeon, Haswell on an
AVX2 EPYC, ...), and the kernels round dot products differently in the last bits. Those bits reach
the Benders cuts and steer the solvers: measured here, ``solve.benders-bc-strong.scip.k10`` takes
682 nodes and 23 subtour cuts with the Haswell kernel and 680 nodes and 22 with the Nehalem one, same
versions, same code. So the work counts are recorded, and compared, with one kernel
(:data:`KERNEL`, which every x86-64 CPU with AVX2 and FMA runs); :func:`pin` sets it through
``OPENBLAS_CORETYPE`` and must run before numpy is imported (``tests/perf/conftest.py`` does).
This module imports nothing that loads numpy.
"""

from __future__ import annotations

import os
import platform
import sys

KERNEL = "Haswell"
ENV_VAR = "OPENBLAS_CORETYPE"


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.startswith("flags"):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def pin() -> str | None:
    """Set the kernel for this process; the reason it cannot be the baseline's, or None."""
    current = os.environ.get(ENV_VAR)
    if current is not None and current.lower() != KERNEL.lower():
        return f"{ENV_VAR}={current} is set: the work-count baseline was recorded with the {KERNEL} kernel"
    if platform.machine().lower() not in ("x86_64", "amd64"):
        machine = platform.machine()
        return f"this is a {machine} machine: the work-count baseline is for x86-64 ({KERNEL} OpenBLAS kernel)"
    flags = _cpu_flags()
    if sys.platform.startswith("linux") and not {"avx2", "fma"} <= flags:
        return f"this CPU lacks AVX2/FMA, so it cannot run the {KERNEL} OpenBLAS kernel the baseline was recorded with"
    if "numpy" in sys.modules and current is None:
        return f"numpy was loaded before the perf suite could set {ENV_VAR}={KERNEL}"
    os.environ[ENV_VAR] = KERNEL
    return None
