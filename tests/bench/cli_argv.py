"""The command line of a ``uavbench run`` in a child process, shared by the matrix tests that start
one (Dask, TLS, stop/kill)."""

from __future__ import annotations

import sys
from pathlib import Path


def run_argv(config: Path, db: Path, *extra: str) -> list[str]:
    """``python -m uavbench run CONFIG --db DB EXTRA...`` with this interpreter."""
    return [sys.executable, "-m", "uavbench", "run", str(config), "--db", str(db), *extra]
