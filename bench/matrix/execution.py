"""Running the planned cells: one prepare task per instance, then its cells, each leased in the store
before it is submitted (so a second runner on the same store leaves it alone, see
:mod:`uavbench.matrix.ownership`) and stored as soon as it finishes, by this, the main, thread.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from typing import Any, TextIO

from uavbench.matrix import ownership
from uavbench.matrix.config_model import MatrixConfig
from uavbench.matrix.executors import Executor
from uavbench.matrix.planning import Cell
from uavbench.matrix.progress import Progress
from uavbench.matrix.rows import RunContext, instant_row, outcome_row
from uavbench.matrix.stopping import DeferInterrupt
from uavbench.matrix.store import Store
from uavbench.matrix.summary import RunCounts
from uavbench.matrix.tasks import CellTask, Limits, PrepareTask, TaskOutcome

#: how long a stop waits for running tasks to report before it gives up on them
STOP_WAIT_S = 10.0


def cell_task(cell: Cell, ctx: RunContext, config: MatrixConfig) -> CellTask:
    """What a worker needs to run one cell."""
    return CellTask(
        instance=cell.instance.data,
        instance_hash=cell.instance.hash,
        instance_name=cell.instance.name,
        formulation=cell.formulation,
        solver=cell.solver,
        lam=cell.lam,
        weights_ab=cell.weights_ab,
        normalisation=ctx.normalisations.get(cell.instance.hash) if cell.lam is not None else None,
        time_limit_s=cell.time_limit_s,
        threads=cell.threads,
        refine=cell.refine,
        extra_solvers=dict(config.extra_solvers),
    )


def prepare_task(cells: list[Cell], ctx: RunContext, config: MatrixConfig, need_normalisation: bool) -> PrepareTask:
    """What a worker needs to prepare one instance: its normalisation, and the routes to check."""
    routes: dict[str, list[str]] = defaultdict(list)
    solvers: set[str] = set()
    for c in cells:
        if c.kind == "solve" and c.solver != "none":
            if c.solver not in routes[c.formulation]:
                routes[c.formulation].append(c.solver)
            solvers.add(c.solver)
        if c.kind == "refine" and c.refine and c.refine.route_solver:
            routes[c.refine.route].append(c.refine.route_solver)
            solvers.add(c.refine.route_solver)
    inst = cells[0].instance
    return PrepareTask(
        instance=inst.data,
        instance_hash=inst.hash,
        instance_name=inst.name,
        need_normalisation=need_normalisation,
        normalisation_solver=config.normalisation_solver,
        normalisation_method=config.normalisation_method,
        time_limit_s=config.normalisation_time_limit_s,
        threads=config.threads,
        routes=dict(routes),
        solvers=tuple(sorted(solvers)),
        extra_solvers=dict(config.extra_solvers),
    )


def not_applicable(cell: Cell, ctx: RunContext, applicability: dict[str, str | None]) -> str | None:
    """Why this cell cannot run (its solver is missing, its route cannot take the instance), or None."""
    if cell.kind == "refine":
        assert cell.refine is not None
        conic = ctx.probe.get("conic_solvers", {}).get(cell.solver, {})
        if not conic.get("available", False):
            return f"conic solver {cell.solver} is not available: {conic.get('reason', 'unknown')}"
        if not cell.instance.has_layout:
            return "SCA refinement needs a physical layout; this instance holds only arc matrices"
        rs = cell.refine.route_solver
        if rs:
            return applicability.get(f"{cell.refine.route}|{rs}")
        return None
    if cell.solver == "none":
        return None
    info = ctx.probe["solvers"].get(cell.solver, {})
    if not info.get("available", False):
        return f"solver {cell.solver} is not available: {info.get('reason', 'unknown')}"
    return applicability.get(f"{cell.formulation}|{cell.solver}")


class CellRun:
    """The loop that runs one matrix's cells: prepare each instance, lease, submit, store."""

    def __init__(
        self,
        config: MatrixConfig,
        store: Store,
        executor: Executor,
        ctx: RunContext,
        to_run: list[Cell],
        existing: dict[str, str],
        expected: dict[str, str | None],
        counts: RunCounts,
        stream: TextIO,
        show_progress: bool = True,
    ) -> None:
        self.config, self.store, self.executor, self.ctx = config, store, executor, ctx
        self.existing, self.expected, self.counts, self.stream = existing, expected, counts, stream
        self.progress = Progress(len(to_run), stream=stream, enabled=show_progress)
        self.by_instance: dict[str, list[Cell]] = defaultdict(list)
        for c in to_run:
            self.by_instance[c.instance.hash].append(c)
        self.cells_by_key = {c.key: c for c in to_run}
        self.limits = Limits(config.time_limit_s, config.grace_s, config.memory_mb)
        self.queue: deque[Cell] = deque()  # prepared, not yet leased
        self.waiting: dict[str, Cell] = {}  # leased by another live run when last looked at
        self.running: set[str] = set()  # leased by this run and submitted
        #: cells leased at once: what the executor can run plus as many queued, so that runners sharing
        #: the store split the matrix instead of one leasing it all
        self.in_flight_max = 2 * max(1, executor.capacity)
        self.retry_at = 0.0
        self.applicability: dict[str, dict[str, str | None]] = {}

    def run(self) -> bool:
        """Run the cells; True if interrupted (what finished before the stop is stored)."""
        self.submit_prepares()
        self.progress.draw(force=True)
        interrupted = False
        try:
            while self.executor.pending or self.queue or self.waiting:
                for tag, outcome in self.executor.done(timeout=0.5):
                    self.handle(tag, outcome)
                self.fill()
                self.retry_waiting()
                self.progress.draw()
        except KeyboardInterrupt:
            interrupted = True
            self.drain_after_stop()
        self.progress.finish()
        return interrupted

    def submit_prepares(self) -> None:
        """One prepare task per instance, ahead of every cell."""
        config, ctx = self.config, self.ctx
        limits = Limits(config.normalisation_time_limit_s, config.grace_s, config.memory_mb)
        for ihash, cells in self.by_instance.items():
            known = self.store.normalisation(ihash, ctx.revision)
            if known is not None:
                ctx.normalisations[ihash] = known
            need_norm = known is None and any(c.lam is not None for c in cells)
            self.executor.submit(("prepare", ihash), prepare_task(cells, ctx, config, need_norm), limits, priority=10)

    def put(self, row: dict[str, Any], instant: bool = False) -> None:
        """Store one row (a stop waits until it is written)."""
        with DeferInterrupt():
            if self.store.put_cell(row, replace=row["cell_key"] in self.existing):
                self.counts.stored += 1
            elif instant:  # nothing was computed: another runner wrote the same verdict first
                self.counts.by_others += 1
            else:
                self.counts.duplicates += 1
        self.progress.advance(row["status"], instant=instant)

    def fill(self) -> None:
        """Lease and submit queued cells while there is room."""
        while self.queue and len(self.running) < self.in_flight_max:
            room = self.in_flight_max - len(self.running)
            batch = [self.queue.popleft() for _ in range(min(len(self.queue), max(room, 32)))]
            with DeferInterrupt():
                claimed, gone, held = self.store.claim(self.ctx.run_id, [c.key for c in batch], self.expected, room)
            back = self._dispatch(batch, set(claimed), set(gone), set(held))
            self.queue.extendleft(reversed(back))
            if back and not claimed:  # no room after all: wait for a cell to finish
                break

    def _dispatch(self, batch: list[Cell], taken: set[str], done_elsewhere: set[str], leased: set[str]) -> list[Cell]:
        """Submit the cells this run leased; the cells left for another round come back."""
        back: list[Cell] = []
        for c in batch:
            if c.key in taken:
                self.running.add(c.key)
                self.progress.started_work()
                self.executor.submit(("cell", c.key), cell_task(c, self.ctx, self.config), self.limits)
            elif c.key in done_elsewhere:
                self.counts.by_others += 1
                self.progress.advance(self.store.stored_statuses([c.key]).get(c.key, "?"))
            elif c.key in leased:
                self.waiting[c.key] = c
            else:
                back.append(c)  # no room left in this round
        return back

    def retry_waiting(self) -> None:
        """Cells leased elsewhere: stored meanwhile, or free again (their runner gone)?"""
        if not self.waiting or time.monotonic() < self.retry_at:
            return
        self.retry_at = time.monotonic() + min(2.0, ownership.heartbeat_s())
        with DeferInterrupt():
            for dead in self.store.mark_dead_runs():
                print(
                    f"\nuavbench: note: the runner of run {dead} is gone (its process ended, or no "
                    f"heartbeat for {ownership.stale_after_s():g} s); marked interrupted, its cells "
                    "taken over",
                    file=self.stream,
                )
        self.queue.extendleft(reversed(list(self.waiting.values())))
        self.waiting.clear()
        self.fill()

    def handle(self, tag: tuple[str, ...], outcome: TaskOutcome, stopping: bool = False) -> None:
        if tag[0] == "prepare":
            if not stopping:
                self.prepared(tag[1], outcome)
            return
        self.running.discard(tag[1])
        if outcome.outcome == "interrupted":
            return
        if stopping and outcome.harness:
            return  # the stop itself broke the harness (a cancelled or lost future): run it on resume
        self.put(outcome_row(self.cells_by_key[tag[1]], self.ctx, outcome))

    def prepared(self, ihash: str, outcome: TaskOutcome) -> None:
        """An instance is prepared: store its cells that cannot run, queue the others."""
        ctx = self.ctx
        payload = outcome.answer
        if outcome.answered_ok:
            self.applicability[ihash] = payload.get("applicability", {})
            if payload.get("normalisation"):
                ctx.normalisations[ihash] = payload["normalisation"]
                self.store.put_normalisation(ihash, ctx.revision, payload["normalisation"])
            if payload.get("normalisation_error"):
                ctx.norm_errors[ihash] = payload["normalisation_error"]
        else:
            why = payload.get("message") or outcome.outcome
            self.applicability[ihash] = {}
            if ihash not in ctx.normalisations:
                ctx.norm_errors[ihash] = f"the prepare task ended {why}"
        for c in self.by_instance[ihash]:
            reason = not_applicable(c, ctx, self.applicability[ihash])
            if reason is not None:
                self.put(instant_row(c, ctx, "not_applicable", reason), instant=True)
            elif c.lam is not None and ihash not in ctx.normalisations:
                failed = "normalisation failed: " + ctx.norm_errors.get(ihash, "unknown")
                self.put(instant_row(c, ctx, "error", failed), instant=True)
            else:
                self.queue.append(c)

    def drain_after_stop(self) -> None:
        """End the running tasks and store what finished before the stop."""
        self.executor.stop()
        end = time.monotonic() + STOP_WAIT_S
        while self.executor.pending and time.monotonic() < end:
            for tag, outcome in self.executor.done(timeout=0.2):
                self.handle(tag, outcome, stopping=True)
