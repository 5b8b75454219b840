"""What a run reports: its counts, the rows of its planned cells, the cross-route disagreements among
them, and the text the command line prints."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

from uavbench.matrix.executors import Executor
from uavbench.matrix.planning import Cell
from uavbench.matrix.progress import summary_table
from uavbench.matrix.rows import RunContext
from uavbench.matrix.store import Store


@dataclass
class RunReport:
    run_id: str
    planned: int
    to_run: int
    stored: int
    skipped_stored: int
    duplicates: int
    interrupted: bool
    wall_time_s: float
    executor: str
    rows: list[dict[str, Any]]
    disagreements: list[dict[str, Any]]
    notes: list[str]
    #: cells another runner on the same store ran meanwhile (this run left them to it)
    by_others: int = 0

    @property
    def mismatches(self) -> int:
        return sum(1 for r in self.rows if r["status"] == "mismatch")


@dataclass
class RunCounts:
    """How the run's cells ended up in the store."""

    stored: int = 0  # cells this run stored
    duplicates: int = 0  # cells this run computed but another run stored first
    by_others: int = 0  # cells this run left to another runner on the store, which stored them


def build_report(
    store: Store,
    ctx: RunContext,
    plan: list[Cell],
    to_run: list[Cell],
    counts: RunCounts,
    skipped: int,
    interrupted: bool,
    started: float,
    notes: list[str],
    executor: Executor,
) -> RunReport:
    keys = [c.key for c in plan]
    rows: list[dict[str, Any]] = []
    for i in range(0, len(keys), 500):
        chunk = keys[i : i + 500]
        rows += store.cells(f"WHERE cell_key IN ({','.join('?' * len(chunk))})", tuple(chunk))
    groups = {r["group_key"] for r in rows if r.get("group_key")}
    disagreements = [d for d in store.disagreements(ctx.revision) if d["group_key"] in groups]
    return RunReport(
        run_id=ctx.run_id,
        planned=len(plan),
        to_run=len(to_run),
        stored=counts.stored,
        skipped_stored=skipped,
        duplicates=counts.duplicates,
        by_others=counts.by_others,
        interrupted=interrupted,
        wall_time_s=time.monotonic() - started,
        executor=executor.description,
        rows=rows,
        disagreements=disagreements,
        notes=notes,
    )


def format_report(report: RunReport, cells_by_key: dict[str, dict[str, Any]] | None = None) -> str:
    lines = []
    if report.rows:
        lines.append(summary_table(report.rows))
    state = "interrupted" if report.interrupted else "done"
    lines.append(
        f"{state}: {report.stored} cells stored this run, {report.skipped_stored} already stored, "
        f"{report.planned} in the matrix; {report.wall_time_s:.1f} s wall ({report.executor})"
    )
    if report.duplicates:
        lines.append(f"{report.duplicates} cells were stored meanwhile by another run and kept as stored")
    if report.by_others:
        lines.append(f"{report.by_others} cells were run by another runner on this store (they held the lease)")
    if report.disagreements:
        lines.append(f"cross-route disagreements ({len(report.disagreements)}):")
        for d in report.disagreements[:20]:
            lines.append(f"  {d['kind']}: {d['detail']}")
        if len(report.disagreements) > 20:
            lines.append(f"  ... and {len(report.disagreements) - 20} more (table 'disagreements')")
    failures = [r for r in report.rows if r["status"] in ("error", "crashed", "killed", "memory")]
    if failures:
        lines.append(f"failed cells ({len(failures)}):")
        for r in failures[:10]:
            lam = f"lambda={r['lam']:g}" if r.get("lam") is not None else f"weights={r['weight_a']:g},{r['weight_b']:g}"
            lines.append(
                f"  {r['status']}: {r['instance_name']} {r['formulation']}/{r['solver']} {lam}: "
                f"{(r.get('message') or '')[:160]}"
            )
        if len(failures) > 10:
            lines.append(f"  ... and {len(failures) - 10} more")
    for note in report.notes:
        if "left out" not in note:
            lines.append(f"note: {note}")
    return "\n".join(lines)
