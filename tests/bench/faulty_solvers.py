"""Deliberately faulty solver stand-ins for the matrix tests (the one allowed stand-in: real
adapters everywhere else). Registered for a run through a config's [extra_solvers] table.

Each claims every capability, so the runner sends it real cells; then it misbehaves in the way
its name says, inside the isolated worker process.
"""

from __future__ import annotations

import os
import time

from uavbench.formulations.solvers.base import Capability, SolverAdapter


class _Faulty(SolverAdapter):
    package = "uavbench"
    capabilities = (
        frozenset(c for c in Capability if c != Capability.BENDERS_FRAMEWORK)
        if hasattr(Capability, "BENDERS_FRAMEWORK")
        else frozenset(Capability)
    )

    def _import(self) -> object:
        return None

    def version(self) -> str:
        return "stand-in"


class CrashingAdapter(_Faulty):
    """Dies like a native library with a fatal error: SIGABRT, no answer."""

    name = "crashing"

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        os.abort()


class HangingAdapter(_Faulty):
    """Ignores its time limit and never returns."""

    name = "hanging"

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        while True:
            time.sleep(3600)


class MemoryHogAdapter(_Faulty):
    """Allocates (and touches) memory until something stops it."""

    name = "memory-hog"

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        blocks = []
        while True:
            block = bytearray(256 * 1024 * 1024)
            block[::4096] = b"x" * len(range(0, len(block), 4096))  # touch every page
            blocks.append(block)


class LyingAdapter(_Faulty):
    """Returns a feasible but poor answer (the best one for the opposite objective) and calls it
    optimal, with a matching bound: the checker agrees with its arithmetic, and only the cross-route
    check can catch the lie."""

    name = "lying"

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        from dataclasses import replace

        from uavbench.formulations.solvers.base import Status
        from uavbench.formulations.solvers.highs import HighsAdapter

        worst = HighsAdapter().solve(replace(model, objective=-model.objective), options, separator)
        value = model.objective_value(worst.x)
        return replace(worst, status=Status.OPTIMAL, objective=value, bound=value)


class HtmlMessageAdapter(_Faulty):
    """Fails with a message full of markup, as a solver's error text may be: reports must show it as
    text, never as HTML."""

    name = "html-message"
    MESSAGE = '<script>alert("uavbench")</script> <img src=x onerror=alert(1)> a|b & c'

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        raise RuntimeError(self.MESSAGE)


class SlowAdapter(_Faulty):
    """HiGHS, after a pause: a real, checked answer that takes long enough for a stop to land while
    the cell runs (the stop tests need cells in flight, whatever the machine's speed)."""

    name = "slow"
    pause_s = 2.0

    def solve(self, model, options, separator=None):  # type: ignore[no-untyped-def]
        from uavbench.formulations.solvers.highs import HighsAdapter

        mark = os.environ.get("UAVBENCH_TEST_SLOW_MARK")
        if mark:  # tells the test that a cell is in flight now
            with open(os.path.join(mark, f"slow-{os.getpid()}"), "w"):
                pass
        time.sleep(self.pause_s)
        return HighsAdapter().solve(model, options, separator)
