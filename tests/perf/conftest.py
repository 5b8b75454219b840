"""pytest wiring of the performance suite (``python -m pytest tests/perf ...``).

Options of this suite:

* ``--perf-record=PATH``: write every measurement to PATH and compare nothing (what
  ``python -m uavbench.perf.refresh`` uses to rewrite the baselines);
* ``--perf-slower``: run the deliberately slower variants of :data:`uavbench.perf.registry.SLOWER`
  under the names of the specs they replace: both gates must then fail (a demonstration);
* ``--perf-strict-versions`` (or the environment variable ``UAVBENCH_PERF_STRICT=1``, which CI's
  ``.ci/run`` sets): a gate that would be skipped (a package version other than the baseline's, the
  OpenBLAS kernel not the baseline's, a spec that cannot run here) fails instead.

Whatever the mode, every skipped gate is listed in a warning at the end of the session: a skipped
gate protects nothing. Before anything imports numpy, the OpenBLAS kernel is fixed to the
baseline's (:mod:`uavbench.perf.blas`: the kernel's rounding moves the work counts).

pytest-benchmark is kept reproducible across machines here: its ``machine_info`` is reduced to
fixed fields (the real one is stored under ``uavbench_perf`` in the JSON it writes), so comparing
with the committed baseline on another machine raises no machine-mismatch warning, and its commit
info is not read from the version-control system.
"""

from __future__ import annotations

import json
import os
import platform
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from uavbench.perf import blas

BLAS_UNPINNED = blas.pin()  # before numpy is imported (by the session below)

import pytest  # noqa: E402
from pytest_benchmark.session import PerformanceRegression  # noqa: E402

from uavbench.perf.session import PerfSession  # noqa: E402

STRICT_ENV = "UAVBENCH_PERF_STRICT"


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("uavbench-perf", "uavbench performance gates (tests/perf)")
    group.addoption(
        "--perf-record",
        metavar="PATH",
        default=None,
        help="write all measurements to PATH and skip the work-count comparison (baseline refresh)",
    )
    group.addoption(
        "--perf-slower",
        action="store_true",
        default=False,
        help="run the deliberately slower variants under the specs' names (the gates must fail)",
    )
    group.addoption(
        "--perf-strict-versions",
        action="store_true",
        default=False,
        help=f"fail, rather than skip, a gate that cannot be compared here (other package versions, another "
        f"OpenBLAS kernel, spec unavailable); also set by {STRICT_ENV}=1",
    )


_STATE_KEY = pytest.StashKey[PerfSession]()
_MACHINE_KEY = pytest.StashKey[dict[str, Any]]()
_SESSION_KEY = pytest.StashKey[pytest.Session]()


def pytest_sessionstart(session: pytest.Session) -> None:
    session.config.stash[_SESSION_KEY] = session


def pytest_configure(config: pytest.Config) -> None:
    record = config.getoption("--perf-record")
    config.stash[_STATE_KEY] = PerfSession(
        slower=bool(config.getoption("--perf-slower")),
        record=Path(record) if record else None,
        strict_versions=bool(config.getoption("--perf-strict-versions")) or _env_true(STRICT_ENV),
        blas_unpinned=BLAS_UNPINNED,
    )


def _env_true(name: str) -> bool:
    return os.environ.get(name, "").strip().lower() in ("1", "true", "yes", "on")


@pytest.fixture(scope="session")
def perf(pytestconfig: pytest.Config) -> PerfSession:
    return pytestconfig.stash[_STATE_KEY]


@pytest.fixture(scope="session", autouse=True)
def _solver_imports() -> Iterator[None]:
    """Import the solver packages once, before anything is timed."""
    for module in ("highspy", "pyscipopt", "pyomo.environ", "cvxpy", "clarabel"):
        try:
            __import__(module)
        except ImportError:
            pass
    yield


# -- pytest-benchmark hooks ----------------------------------------------------------------------------


def pytest_benchmark_generate_commit_info(config: pytest.Config) -> dict[str, object]:
    """Not read from version control (the baseline is committed; its commit is the file's history)."""
    return {
        "id": "not-recorded",
        "time": None,
        "author_time": None,
        "dirty": False,
        "project": "uavbench",
        "branch": None,
    }


def pytest_benchmark_update_machine_info(config: pytest.Config, machine_info: dict[str, Any]) -> None:
    config.stash[_MACHINE_KEY] = dict(machine_info)
    machine_info.clear()
    machine_info.update(
        {
            "suite": "uavbench bench/perf",
            "clock": "reference units (uavbench.perf.reference); the machine is under uavbench_perf",
        }
    )


def pytest_benchmark_update_json(config: pytest.Config, benchmarks: object, output_json: dict[str, Any]) -> None:
    state = config.stash[_STATE_KEY]
    output_json["uavbench_perf"] = {
        "machine": config.stash.get(_MACHINE_KEY, {}),
        "python": platform.python_version(),
        "versions": state.versions,
        "reference_unit_s": state.units,
        "slower_variants": state.slower,
    }


# -- end of session ------------------------------------------------------------------------------------


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    state = session.config.stash.get(_STATE_KEY, None)
    if state is None or state.record is None:
        return
    payload = {
        "versions": state.versions,
        "python": platform.python_version(),
        "slower_variants": state.slower,
        "reference_unit_s": state.units,
        "measured": {name: m.to_dict() for name, m in state.measured.items()},
    }
    state.record.parent.mkdir(parents=True, exist_ok=True)
    state.record.write_text(json.dumps(payload, indent=2) + "\n", encoding="utf-8")


def _units_line(terminalreporter: Any, config: pytest.Config) -> None:
    state = config.stash.get(_STATE_KEY, None)
    if state is None or not state.units:
        return
    units = sorted(state.units.values())
    terminalreporter.write_line(
        f"uavbench perf: timings are in reference units (uavbench.perf.reference); one unit was "
        f"{units[0] * 1e3:.1f}-{units[-1] * 1e3:.1f} ms of CPU time on this machine in this session"
        + ("; SLOWER VARIANTS were run (both gates must fail)" if state.slower else "")
    )


def _skipped_lines(terminalreporter: Any, config: pytest.Config) -> None:
    """A loud list of the gates that were not compared (a skipped gate protects nothing)."""
    state = config.stash.get(_STATE_KEY, None)
    if state is None or not state.skipped:
        return
    terminalreporter.write_line(
        f"uavbench perf: WARNING: {len(state.skipped)} gate(s) SKIPPED, so they protected nothing; the "
        f"pinned versions come with pip install -c constraints.txt; CI fails on a skip ({STRICT_ENV}=1):",
        yellow=True,
        bold=True,
    )
    for name, why in sorted(state.skipped.items()):
        terminalreporter.write_line(f"uavbench perf:   {name}: {why}", yellow=True)


@pytest.hookimpl(wrapper=True)
def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> Iterator[None]:
    """First the reference unit of the session, then pytest-benchmark's tables and comparison.

    pytest-benchmark reports a failed ``--benchmark-compare-fail`` by raising out of the summary (a
    traceback, exit status 1); this says it in one line instead and fails the session the same way."""
    _units_line(terminalreporter, config)
    _skipped_lines(terminalreporter, config)
    try:
        return (yield)
    except PerformanceRegression:
        terminalreporter.write_line(
            "uavbench perf: TIMING GATE FAILED: the benchmarks listed under 'Performance has regressed' are slower "
            "than bench/perf/baselines/timings.json by more than --benchmark-compare-fail allows",
            red=True,
            bold=True,
        )
        session = config.stash.get(_SESSION_KEY, None)
        if session is not None and session.exitstatus == pytest.ExitCode.OK:
            session.exitstatus = pytest.ExitCode.TESTS_FAILED
        return None
