"""A small benchmark matrix, really run into a temporary results store (a few seconds), shared by the
report tests of one session: two instance sets (K = 3 and 4), direct and MILP routes with HiGHS, a
classic Benders route (per-iteration bounds in its trace), the star heuristic, and an SCA refinement
with Clarabel on the K = 3 set."""

from __future__ import annotations

import sqlite3
from pathlib import Path

SMALL_TOML = """
name = "report-test"
description = "the report tests' matrix"
time_limit_s = 10
grace_s = 5
memory_mb = 3072
threads = 1
repeats = 1
lambdas = [0.5]
routes = ["dp", "dp-hamiltonian", "dp-tsp", "flow-strong/highs", "position/highs", "hamiltonian/highs",
          "benders-strong/highs", "benders-bc/highs", "star"]

[[instances]]
name = "three"
sensors = 3
seeds = [1]

[[instances]]
name = "four"
sensors = 4
seeds = [2]
layout = "clustered"
depot = "corner"

[refine]
route = "dp"
solvers = ["clarabel"]
sets = ["three"]
"""

_made: dict[str, Path] = {}


def small_store(directory: Path) -> Path:
    """The store of the small matrix, run once per session into ``directory`` (later calls return
    the same file: open it read-only, or take a copy with :func:`copy_store`)."""
    from uavbench.matrix.config import parse_config
    from uavbench.matrix.runner import RunOptions, run_matrix

    if "db" not in _made:
        directory.mkdir(parents=True, exist_ok=True)
        toml = directory / "small.toml"
        toml.write_text(SMALL_TOML)
        db = directory / "small.db"
        config = parse_config(SMALL_TOML, str(toml), directory)
        report = run_matrix(config, db, RunOptions(jobs=1, progress=False))
        assert not report.interrupted and report.mismatches == 0
        _made["db"] = db
    return _made["db"]


def copy_store(source: Path, target: Path) -> Path:
    """A consistent copy of a (WAL-mode) store, by SQLite's backup API."""
    src = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
    dst = sqlite3.connect(target)
    try:
        src.backup(dst)
    finally:
        src.close()
        dst.close()
    return target
