"""The matrix runner: plan the cells, skip those already stored, run the rest in isolation, store each
as it finishes, cross-check, summarise.

Order of work: one *probe* task (which solvers are installed, what each formulation is); then one
*prepare* task per instance (its normalisation, computed once and shared by all its lambda cells, and
which routes cannot take it: those cells are stored as ``not_applicable`` with the reason and never
run); then the cells, each leased in the store and submitted as soon as its instance is prepared
(about twice as many leased at once as the executor runs, so that runners sharing a store split the
matrix: :mod:`uavbench.matrix.ownership`). The runner's main thread is the only writer of the store
(apart from the heartbeat, which renews the run's leases).

The work is split by concern: :mod:`~uavbench.matrix.planning` (instances, routes, cells and their
keys), :mod:`~uavbench.matrix.rows` (the stored rows), :mod:`~uavbench.matrix.execution` (the loop),
:mod:`~uavbench.matrix.stopping` (signals), :mod:`~uavbench.matrix.summary` (the report); this module
ties them into one run.
"""

from __future__ import annotations

import json
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from uavbench.errors import UserError
from uavbench.matrix import ownership, sysinfo
from uavbench.matrix.cellcount import check_cap, count_cells
from uavbench.matrix.config_model import MatrixConfig
from uavbench.matrix.execution import CellRun
from uavbench.matrix.executors import DaskExecutor, Executor, LocalExecutor
from uavbench.matrix.ownership import Heartbeat
from uavbench.matrix.planning import (
    KEY_VERSION,
    RERUN_CHOICES,
    Cell,
    InstanceRef,
    KeyTemplate,
    cell_key,
    expand_instances,
    plan_cells,
    resolve_routes,
    should_run,
)
from uavbench.matrix.rows import RunContext, instant_row, last_line, outcome_row
from uavbench.matrix.stopping import DeferInterrupt, SigTerm
from uavbench.matrix.store import Store, now_iso
from uavbench.matrix.summary import RunCounts, RunReport, build_report, format_report
from uavbench.matrix.tasks import Limits, ProbeTask

#: the names this module has always offered (their homes are the modules above)
_cell_key = cell_key
_KeyTemplate = KeyTemplate
__all__ = [
    "KEY_VERSION",
    "RERUN_CHOICES",
    "Cell",
    "InstanceRef",
    "RunOptions",
    "RunReport",
    "expand_instances",
    "format_report",
    "instant_row",
    "outcome_row",
    "plan_cells",
    "resolve_routes",
    "run_matrix",
    "should_run",
]


@dataclass
class RunOptions:
    jobs: int = 1
    rerun: str = "none"
    revision: str | None = None
    dask: bool = False
    scheduler: str | None = None
    security: Any = None
    progress: bool = True
    stream: TextIO | None = None
    argv: list[str] = field(default_factory=list)
    dry_run: bool = False
    #: an executor to use instead of making one (left open afterwards)
    executor: Executor | None = None
    #: refuse a matrix of more cells than this (None: cellcount.DEFAULT_MAX_CELLS)
    max_cells: int | None = None
    #: with dask: serve Dask's dashboard (on loopback) for the local cluster
    dashboard: bool = False


def _make_executor(opts: RunOptions) -> Executor:
    if opts.scheduler or opts.dask:
        return DaskExecutor(opts.jobs, address=opts.scheduler, security=opts.security, dashboard=opts.dashboard)
    return LocalExecutor(opts.jobs)


def _probe(executor: Executor, config: MatrixConfig) -> dict[str, Any]:
    """Ask a worker which solvers are installed and what each formulation is."""
    conic = tuple(config.refine.solvers) if config.refine else ()
    task = ProbeTask(extra_solvers=dict(config.extra_solvers), conic_solvers=conic, threads=1)
    executor.submit(("probe",), task, Limits(120.0, config.grace_s, config.memory_mb), priority=100)
    while True:
        for _tag, outcome in executor.done(timeout=0.5):
            payload = outcome.answer
            if not outcome.answered_ok:
                why = payload.get("message") or last_line(outcome.log_tail or "") or outcome.outcome
                raise UserError(f"probing the installed solvers failed: {why}")
            return payload


def _check_options(opts: RunOptions) -> None:
    if opts.rerun not in RERUN_CHOICES:
        raise UserError(f"--rerun must be one of {', '.join(RERUN_CHOICES)}, got {opts.rerun!r}")
    if opts.jobs < 1:
        raise UserError(f"--jobs must be >= 1, got {opts.jobs}")


def run_matrix(config: MatrixConfig, db_path: str | Path, opts: RunOptions | None = None) -> RunReport:
    """Run the matrix of ``config`` into the store at ``db_path`` (resuming what it holds)."""
    opts = opts or RunOptions()
    _check_options(opts)
    return _MatrixRun(config, db_path, opts).run()


class _MatrixRun:
    """One invocation of the runner: its store, executor, plan and what became of it."""

    def __init__(self, config: MatrixConfig, db_path: str | Path, opts: RunOptions) -> None:
        self.config, self.opts = config, opts
        self.stream: TextIO = opts.stream or sys.stderr
        self.started = time.monotonic()
        self.store = Store(db_path, rtol=config.check_rtol)
        self.revision = opts.revision or sysinfo.code_revision()
        self.run_id = time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:8]
        self.executor: Executor | None = opts.executor
        self.interrupted = self.failed = False
        self.counts = RunCounts()
        self.notes: list[str] = []
        self.plan: list[Cell] = []
        self.to_run: list[Cell] = []
        self.skipped_stored = 0
        self.existing: dict[str, str] = {}
        self.expected: dict[str, str | None] = {}
        self.ctx: RunContext | None = None
        self.heartbeat: Heartbeat | None = None

    def run(self) -> RunReport:
        try:
            with SigTerm():
                try:
                    dry = self._plan_and_execute()
                    if dry is not None:
                        return dry
                except KeyboardInterrupt:
                    self.interrupted = True
                    if self.executor is not None:
                        self.executor.stop()
                    print("\nuavbench: interrupted: stopping; every finished cell is stored", file=self.stream)
        except BaseException:
            self.failed = True
            if self.executor is not None:
                self.executor.stop()  # a failure of the store (disk full, ...) must not wait for running cells
            raise
        finally:
            self._close()
        if self.ctx is None:  # stopped before the matrix was even planned
            raise KeyboardInterrupt
        if self.ctx.foreign_code:
            self.notes.append(
                "some cells ran on workers whose uavbench source differs from this one (see worker_code_revision)"
            )
        return self._report(self.interrupted)

    def _report(self, interrupted: bool) -> RunReport:
        assert self.ctx is not None and self.executor is not None
        return build_report(
            self.store,
            self.ctx,
            self.plan,
            self.to_run,
            self.counts,
            self.skipped_stored,
            interrupted,
            self.started,
            self.notes,
            self.executor,
        )

    def _plan_and_execute(self) -> RunReport | None:
        """Plan, then run what is not stored yet; the report at once for a dry run."""
        config, store, stream = self.config, self.store, self.stream
        for dead in store.mark_dead_runs():
            print(
                f"uavbench: note: run {dead} was left 'running' by a runner that is gone; marked interrupted",
                file=stream,
            )
        self.executor = executor = self.executor or _make_executor(self.opts)
        link = getattr(executor, "dashboard_link", None)
        if link:
            print(f"uavbench: Dask dashboard at {link}", file=stream)
        instances = self._plan(executor)
        if self.opts.dry_run:
            return self._report(False)
        self._begin(instances)
        assert self.ctx is not None
        cells = CellRun(
            config,
            store,
            executor,
            self.ctx,
            self.to_run,
            self.existing,
            self.expected,
            self.counts,
            stream,
            show_progress=self.opts.progress,
        )
        self.interrupted = cells.run()
        if config.fronts and not self.interrupted:
            from uavbench.matrix.fronts import run_fronts

            self.counts.stored += run_fronts(
                config, store, executor, instances, self.run_id, self.revision, self.opts.rerun, stream
            )
        if self.interrupted:
            print("\nuavbench: interrupted: stopped; every finished cell is stored", file=stream)
        return None

    def _plan(self, executor: Executor) -> list[tuple[str, InstanceRef]]:
        """Probe, count (refusing an oversized matrix before expanding it), plan, find what is stored."""
        config = self.config
        probe = _probe(executor, config)
        routes, self.notes = resolve_routes(config, probe)
        check_cap(config, count_cells(config, routes), self.opts.max_cells)  # before anything is expanded
        instances = expand_instances(config)
        self.plan, _ = plan_cells(config, probe, instances, self.revision, routes)
        for note in self.notes:
            print(f"uavbench: note: {note}", file=self.stream)
        stored_rows = self.store.stored([c.key for c in self.plan])
        self.existing = {k: status for k, (status, _) in stored_rows.items()}  # cell key -> stored status
        self.expected = {k: run for k, (_, run) in stored_rows.items()}  # cell key -> the run that stored it
        self.to_run = [c for c in self.plan if should_run(self.existing.get(c.key), self.opts.rerun)]
        self.skipped_stored = len(self.plan) - len(self.to_run)
        self.ctx = RunContext(config, self.run_id, self.revision, sysinfo.git_revision(), executor.description, probe)
        return instances

    def _begin(self, instances: list[tuple[str, InstanceRef]]) -> None:
        """Record the run in the store and start renewing its leases."""
        config, ctx, store, opts = self.config, self.ctx, self.store, self.opts
        assert ctx is not None and self.executor is not None
        store.begin_run(
            {
                "run_id": self.run_id,
                "config_name": config.name,
                "config_source": config.source,
                "config_text": config.text,
                "started_at": now_iso(),
                "state": "running",
                "code_revision": self.revision,
                "git_revision": ctx.git,
                "executor": self.executor.description,
                "jobs": opts.jobs,
                "argv": json.dumps(opts.argv),
                "machine": ctx.machine,
                "packages": ctx.packages,
                "cells_planned": len(self.plan),
                **ownership.owner(),
            }
        )
        self.heartbeat = Heartbeat(store.path, self.run_id)
        store.put_instance_sets([(config.name, s, i.hash, i.name, i.spec) for s, i in instances])
        print(
            f"uavbench: {len(self.plan)} cells in matrix {config.name!r}, {self.skipped_stored} already stored, "
            f"{len(self.to_run)} to run ({self.executor.description})",
            file=self.stream,
        )

    def _close(self) -> None:
        """Stop the heartbeat, close an executor of our own, record how the run ended."""
        with DeferInterrupt(deliver=not (self.interrupted or self.failed)):  # closing is short: let it finish
            if self.heartbeat is not None:
                self.heartbeat.stop()
            if self.executor is not None and self.opts.executor is None:
                self.executor.close()
            if self.ctx is None or self.opts.dry_run:
                return
            state = "failed" if self.failed else "interrupted" if self.interrupted else "complete"
            try:
                self.store.end_run(
                    self.run_id,
                    finished_at=now_iso(),
                    state=state,
                    cells_run=self.counts.stored,
                    wall_time_s=time.monotonic() - self.started,
                )
            except UserError:
                if not self.failed:
                    raise
                # the store's own fault is already being reported; the next command marks this run
