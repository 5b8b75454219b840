"""The progress line (cells done of total, failures so far, time left) and the closing summary."""

from __future__ import annotations

import sys
import time
from collections import Counter, defaultdict
from typing import Any, TextIO

from uavbench.status import FAILURES as FAILED
from uavbench.status import Status, in_order

#: outcomes counted as failures on the progress line (the suite's one definition)
FAILURES = in_order(FAILED)
#: the closing summary's status columns, in order, with their short headings: one per stored status
SUMMARY_COLUMNS = {
    "optimal": "solved",
    "feasible": "feas",
    "time_limit": "limit",
    "not_applicable": "n/a",
    "infeasible": "infeas",
    "unbounded": "unbdd",
    "error": "error",
    "crashed": "crash",
    "killed": "killed",
    "memory": "memory",
    "mismatch": "mismatch",
}


def _clock(seconds: float) -> str:
    seconds = max(0, int(round(seconds)))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    if seconds >= 60:
        return f"{seconds // 60}m{seconds % 60:02d}s"
    return f"{seconds}s"


class Progress:
    """A bar redrawn in place on a terminal; on anything else a line every ``every_s`` seconds."""

    def __init__(
        self, total: int, stream: TextIO | None = None, enabled: bool = True, every_s: float = 10.0, width: int = 24
    ) -> None:
        self.total = total
        self.done = 0
        self.failed = 0
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.every_s = every_s
        self.width = width
        self.start = time.monotonic()
        self._last = 0.0
        self._timed_done = 0  # cells that took real time (not_applicable ones are instant)
        self._timed_start: float | None = None
        self._printed_done = -1

    def started_work(self) -> None:
        if self._timed_start is None:
            self._timed_start = time.monotonic()

    def advance(self, status: str, instant: bool = False) -> None:
        self.done += 1
        if status in FAILURES:
            self.failed += 1
        if not instant:
            self._timed_done += 1
        self.draw()

    def eta_s(self) -> float | None:
        if self._timed_start is None or self._timed_done == 0:
            return None
        rate = (time.monotonic() - self._timed_start) / self._timed_done
        return rate * (self.total - self.done)

    def line(self) -> str:
        frac = self.done / self.total if self.total else 1.0
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        eta = self.eta_s()
        left = "?" if eta is None else _clock(eta)
        elapsed = _clock(time.monotonic() - self.start)
        return f"[{bar}] {self.done}/{self.total} cells, {self.failed} failed, {elapsed} elapsed, ~{left} left"

    def draw(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if self.tty:
            if force or now - self._last >= 0.2 or self.done == self.total:
                self.stream.write("\r" + self.line() + "\x1b[K")
                self.stream.flush()
                self._last = now
        elif force or now - self._last >= self.every_s or (self.done == self.total != self._printed_done):
            self.stream.write(self.line() + "\n")
            self.stream.flush()
            self._last = now
            self._printed_done = self.done

    def finish(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K\n")
            self.stream.flush()


def summary_table(rows: list[dict[str, Any]]) -> str:
    """Per route (formulation / solver): cells, solved, other statuses, median and longest solver
    time. Routes whose every cell was not applicable are gathered in one line per formulation."""
    by_route: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        by_route[(r["formulation"], r["solver"])].append(r)
    never: dict[str, list[str]] = defaultdict(list)
    shown = {}
    for route, cells in by_route.items():
        if all(r["status"] == Status.NOT_APPLICABLE for r in cells):
            never[route[0]].append(route[1])
        else:
            shown[route] = cells
    columns, short = tuple(SUMMARY_COLUMNS), SUMMARY_COLUMNS
    present = [c for c in columns if any(r["status"] == c for cells in shown.values() for r in cells)]
    head = f"{'formulation':<18} {'solver':<13} {'cells':>5} " + " ".join(f"{short[c]:>8}" for c in present)
    head += f" {'median s':>9} {'max s':>8}"
    lines = [head, "-" * len(head)]
    totals: Counter[str] = Counter(r["status"] for r in rows)
    for (form, solver), cells in sorted(shown.items()):
        counts = Counter(r["status"] for r in cells)
        times = sorted(
            (r.get("solve_time_s") or 0.0) + (r.get("build_time_s") or 0.0)
            for r in cells
            if r["status"] != Status.NOT_APPLICABLE
        )
        median = f"{times[len(times) // 2]:.3f}" if times else "-"
        longest = f"{times[-1]:.2f}" if times else "-"
        lines.append(
            f"{form:<18} {solver:<13} {len(cells):>5} "
            + " ".join(f"{counts.get(c, 0):>8}" for c in present)
            + f" {median:>9} {longest:>8}"
        )
    lines.append("-" * len(head))
    total_line = f"{'total':<18} {'':<13} {len(rows):>5} " + " ".join(f"{totals.get(c, 0):>8}" for c in present)
    lines.append(total_line)
    others = sorted(set(totals) - set(present))
    if others:
        lines.append("  also: " + ", ".join(f"{totals[c]} {c}" for c in others))
    if never:
        lines.append("not applicable (the reason is stored with each cell):")
        for form in sorted(never):
            lines.append(f"  {form}: with {', '.join(sorted(never[form]))}")
    return "\n".join(lines)
