"""The matrix runner: plan the cells, skip those already stored, run the rest in isolation, store each
as it finishes, cross-check, summarise.

Order of work: one *probe* task (which solvers are installed, what each formulation is); then one
*prepare* task per instance (its normalisation, computed once and shared by all its lambda cells, and
which routes cannot take it: those cells are stored as ``not_applicable`` with the reason and never
run); then the cells, each leased in the store and submitted as soon as its instance is prepared
(about twice as many leased at once as the executor runs, so that runners sharing a store split the
matrix: :mod:`uavbench.matrix.ownership`). The runner's main thread is the only writer of the store
(apart from the heartbeat, which renews the run's leases).
"""

from __future__ import annotations

import hashlib
import json
import signal
import sys
import time
import uuid
from collections import defaultdict, deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from uavbench.errors import UserError
from uavbench.matrix import ownership, sysinfo
from uavbench.matrix.cellcount import check_cap, count_cells
from uavbench.matrix.config import MatrixConfig, Routes
from uavbench.matrix.crosscheck import group_key
from uavbench.matrix.executors import DaskExecutor, Executor, LocalExecutor
from uavbench.matrix.isolation import Limits
from uavbench.matrix.ownership import Heartbeat
from uavbench.matrix.progress import Progress, summary_table
from uavbench.matrix.stopping import DeferInterrupt as _DeferInterrupt
from uavbench.matrix.stopping import SigTerm as _SigTerm
from uavbench.matrix.store import FAILED_STATUSES, Store, now_iso

RERUN_CHOICES = ("none", "failed", "all")
#: statuses whose worker log is kept with the row
_KEEP_LOG = ("error", "crashed", "killed", "memory", "mismatch", "infeasible", "unbounded")
KEY_VERSION = 1


@dataclass(frozen=True)
class InstanceRef:
    name: str
    hash: str
    data: dict[str, Any]  # the instance file's JSON object (sent to the worker)
    spec: dict[str, Any]  # how it was made: {"generator": {...}} or {"file": ..., "sha256": ...}
    num_sensors: int
    has_layout: bool


@dataclass
class Cell:
    key: str
    kind: str  # "solve" or "refine"
    set_name: str
    instance: InstanceRef
    formulation: str
    solver: str  # "none" for formulations that need no solver
    lam: float | None
    weights_ab: tuple[float, float] | None
    repeat: int
    time_limit_s: float
    threads: int
    refine: dict[str, Any] | None = None
    info: dict[str, Any] = field(default_factory=dict)  # the formulation's probe entry

    def label(self) -> str:
        obj = f"lambda={self.lam:g}" if self.lam is not None else f"weights={self.weights_ab}"
        return f"{self.instance.name} {self.formulation}/{self.solver} {obj} #{self.repeat}"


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


# --------------------------------------------------------------------------- planning


def _cell_key(payload: dict[str, Any]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def expand_instances(config: MatrixConfig) -> list[tuple[str, InstanceRef]]:
    from uavbench.instances.fileformat import instance_to_dict, load
    from uavbench.instances.instance import InstanceError

    out: list[tuple[str, InstanceRef]] = []
    for iset in config.instance_sets:
        for gen in iset.generators:
            try:
                inst = gen.build()
            except InstanceError as exc:
                raise UserError(f"instance set {iset.name!r}: {exc}") from None
            name = inst.name
            if gen.depot != "centre":
                name += f"-{gen.depot}"
            if gen.speed != "MR":
                name += f"-{gen.speed}"
            data = instance_to_dict(inst)
            data["name"] = name
            out.append((iset.name, InstanceRef(name, inst.content_hash(), data, {"generator": gen.to_dict()},
                                               inst.num_sensors, inst.layout is not None)))
        for path in iset.files:
            try:
                inst = load(path)
            except InstanceError as exc:
                raise UserError(f"instance set {iset.name!r}: {exc}") from None
            digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()
            data = instance_to_dict(inst)
            out.append((iset.name, InstanceRef(inst.name, inst.content_hash(), data,
                                               {"file": path, "sha256": digest}, inst.num_sensors,
                                               inst.layout is not None)))
    return out


def _resolve_routes(routes: Routes, forms: dict[str, Any], solvers_info: dict[str, Any],
                    notes: list[str]) -> list[tuple[str, str]]:
    """(formulation, solver) pairs; solver "none" for formulations that need none."""
    installed = [n for n, s in solvers_info.items() if s["available"]]

    def check_form(name: str) -> None:
        if name not in forms:
            raise UserError(f"unknown formulation {name!r}: choose from {', '.join(forms)}")
        if "error" in forms[name]:
            raise UserError(f"formulation {name!r} does not load: {forms[name]['error']}")

    def check_solver(name: str) -> None:
        if name not in solvers_info:
            raise UserError(f"unknown solver {name!r}: choose from {', '.join(solvers_info)}")

    pairs: list[tuple[str, str]] = []
    if routes.routes is not None:
        for form, solver in routes.routes:
            check_form(form)
            if not forms[form]["needs_solver"]:
                if solver not in (None, "none"):
                    raise UserError(f"route {form}/{solver}: formulation {form!r} takes no solver")
                pairs.append((form, "none"))
            elif solver is None:
                pairs += [(form, s) for s in installed]
            else:
                check_solver(solver)
                pairs.append((form, solver))
        return list(dict.fromkeys(pairs))
    if routes.formulations is None:
        names = [n for n, f in forms.items() if "error" not in f]
        for n, f in forms.items():
            if "error" in f:
                note = f"formulation {n} left out: it does not load ({f['error']})"
                if note not in notes:
                    notes.append(note)
    else:
        for n in routes.formulations:
            check_form(n)
        names = list(routes.formulations)
    if routes.solvers is None:
        solvers = installed
        missing = [f"{n} ({s['reason']})" for n, s in solvers_info.items() if not s["available"]]
        note = "solvers not installed, left out: " + "; ".join(missing)
        if missing and note not in notes:
            notes.append(note)
    else:
        for n in routes.solvers:
            check_solver(n)
        solvers = list(routes.solvers)
    for form in names:
        if forms[form]["needs_solver"]:
            pairs += [(form, s) for s in solvers]
        else:
            pairs.append((form, "none"))
    return pairs


def resolve_routes(config: MatrixConfig, probe: dict[str, Any]) -> tuple[dict[str, list[tuple[str, str]]], list[str]]:
    """Each instance set's (formulation, solver) routes, and notes for the user."""
    notes: list[str] = []
    forms, solvers_info = probe["formulations"], probe["solvers"]
    routes = {s.name: _resolve_routes(config.routes_of(s), forms, solvers_info, notes) for s in config.instance_sets}
    return routes, notes


class _KeyTemplate:
    """:func:`_cell_key` of payloads that differ only in lam, weights and repeat, at a fraction of the
    cost: the JSON is made once with placeholders and each cell fills them in (same text, same key)."""

    _SLOTS = ("lam", "repeat", "weights")  # in the order sort_keys writes them

    def __init__(self, payload: dict[str, Any]) -> None:
        marked = dict(payload, **{k: f"\x00{k}\x00" for k in self._SLOTS})
        text = json.dumps(marked, sort_keys=True, separators=(",", ":"), default=float)
        self.payload = payload
        self.parts: list[str] | None = []
        for slot in self._SLOTS:
            head, *rest = text.split(json.dumps(f"\x00{slot}\x00"))
            if len(rest) != 1:  # the mark also occurs in a name: fall back to the plain way
                self.parts = None
                return
            self.parts.append(head)
            text = rest[0]
        self.parts.append(text)

    def key(self, lam: float | None, weights: tuple[float, float] | None, repeat: int) -> str:
        if self.parts is None:
            return _cell_key(dict(self.payload, lam=lam, weights=weights, repeat=repeat))
        p = self.parts
        w = "null" if weights is None else json.dumps(list(weights), separators=(",", ":"), default=float)
        lam_text = "null" if lam is None else float.__repr__(lam)  # as json writes a finite float
        text = f"{p[0]}{lam_text}{p[1]}{int(repeat)}{p[2]}{w}{p[3]}"
        return hashlib.sha256(text.encode()).hexdigest()[:32]


def plan_cells(
    config: MatrixConfig, probe: dict[str, Any], instances: list[tuple[str, InstanceRef]], revision: str,
    routes_by_set: dict[str, list[tuple[str, str]]] | None = None,
) -> tuple[list[Cell], list[str]]:
    """Every cell of the matrix (deduplicated by key), and notes for the user."""
    notes: list[str] = []
    forms = probe["formulations"]
    sets = {s.name: s for s in config.instance_sets}
    if routes_by_set is None:
        routes_by_set, notes = resolve_routes(config, probe)
    cells: dict[str, Cell] = {}
    repeats = range(config.repeats)

    def add_all(kind: str, set_name: str, inst: InstanceRef, fname: str, solver: str,
                objectives: list[tuple[float | None, tuple[float, float] | None]], limit: float,
                info: dict[str, Any], refine: dict[str, Any] | None = None) -> None:
        base = {"v": KEY_VERSION, "revision": revision, "instance": inst.hash, "kind": kind, "formulation": fname,
                "solver": solver, "time_limit_s": limit, "threads": config.threads}
        if refine is not None:
            base["refine"] = refine
        template = _KeyTemplate(base)
        for lam, w in objectives:
            if config.skip and config.skipped(fname, solver, set_name, inst.num_sensors, lam):
                continue
            for rep in repeats:
                key = template.key(lam, w, rep)
                if key not in cells:
                    cells[key] = Cell(key, kind, set_name, inst, fname, solver, lam, w, rep, limit, config.threads,
                                      refine, info)

    if config.refine is not None:
        ref = config.refine
        if ref.route not in forms or "error" in forms[ref.route]:
            raise UserError(f"[refine] route {ref.route!r} is not a loadable formulation")
        if forms[ref.route]["needs_solver"] and not ref.route_solver:
            raise UserError(f"[refine] route {ref.route!r} needs a solver: write it as {ref.route}/SOLVER")
        unknown = [s for s in (ref.sets or ()) if s not in sets]
        if unknown:
            raise UserError(f"[refine] names no instance set {unknown[0]!r}")
    objectives_by_set: dict[str, list[tuple[float | None, tuple[float, float] | None]]] = {}
    for set_name, iset in sets.items():
        lambdas, weights = config.objectives_of(iset)
        objectives_by_set[set_name] = [(lam, None) for lam in lambdas] + [(None, w) for w in weights]
    for set_name, inst in instances:
        objectives = objectives_by_set[set_name]
        for fname, solver in routes_by_set[set_name]:
            add_all("solve", set_name, inst, fname, solver, objectives, config.time_limit_s, forms[fname])
        ref = config.refine
        if ref is None or (ref.sets is not None and set_name not in ref.sets):
            continue
        r_objectives: list[tuple[float | None, tuple[float, float] | None]]
        if ref.lambdas is None and ref.weights is None:
            r_objectives = objectives
        else:
            r_objectives = [(lam, None) for lam in (ref.lambdas or ())] + [(None, w) for w in (ref.weights or ())]
        limit = ref.time_limit_s or config.time_limit_s
        info = {"kind": "refine", "mode": forms[ref.route]["mode"], "energy_only": False, "needs_solver": True}
        for conic in ref.solvers:
            refine = {"route": ref.route, "route_solver": ref.route_solver, "solver": conic}
            add_all("refine", set_name, inst, "sca", conic, r_objectives, limit, info, refine)
    return list(cells.values()), notes


def should_run(stored_status: str | None, rerun: str) -> bool:
    if stored_status is None or rerun == "all":
        return True
    return rerun == "failed" and stored_status in FAILED_STATUSES


# --------------------------------------------------------------------------- rows


class _Context:
    def __init__(self, config: MatrixConfig, run_id: str, revision: str, git: str | None, executor: str,
                 probe: dict[str, Any]) -> None:
        self.config = config
        self.run_id = run_id
        self.revision = revision
        self.git = git
        self.executor = executor
        self.probe = probe
        self.machine = sysinfo.machine_info()
        self.packages = sysinfo.package_versions()
        self.local_source = sysinfo.code_revision()
        self.normalisations: dict[str, dict[str, Any]] = {}
        self.norm_errors: dict[str, str] = {}
        self.foreign_code = False


def _weights_of(cell: Cell, ctx: _Context) -> dict[str, float] | None:
    from uavbench.normalisation import Normalisation

    if cell.lam is None:
        assert cell.weights_ab is not None
        return {"energy": cell.weights_ab[0], "aoi_sum": cell.weights_ab[1], "constant": 0.0}
    norm = ctx.normalisations.get(cell.instance.hash)
    if norm is None:
        return None
    w = Normalisation(**norm).weights(cell.lam, cell.instance.num_sensors)
    return {"energy": w.energy, "aoi_sum": w.aoi_sum, "constant": w.constant}


def _base_row(cell: Cell, ctx: _Context) -> dict[str, Any]:
    weights = _weights_of(cell, ctx)
    info = cell.info
    gkey = None
    if weights is not None and cell.kind == "solve":
        we, wa = (1.0, 0.0) if info.get("energy_only") else (weights["energy"], weights["aoi_sum"])
        gkey = group_key(cell.instance.hash, info.get("mode", "?"), we, wa)
    solver_info = ctx.probe["solvers"].get(cell.solver, {})
    return {
        "cell_key": cell.key,
        "run_id": ctx.run_id,
        "config_name": ctx.config.name,
        "code_revision": ctx.revision,
        "git_revision": ctx.git,
        "kind": cell.kind,
        "instance_set": cell.set_name,
        "instance_name": cell.instance.name,
        "instance_hash": cell.instance.hash,
        "instance_spec": cell.instance.spec,
        "num_sensors": cell.instance.num_sensors,
        "formulation": cell.formulation,
        "formulation_kind": info.get("kind"),
        "mode": info.get("mode"),
        "energy_only": bool(info.get("energy_only")),
        "solver": cell.solver,
        "solver_version": solver_info.get("version"),
        "lam": cell.lam,
        "weight_a": cell.weights_ab[0] if cell.weights_ab else None,
        "weight_b": cell.weights_ab[1] if cell.weights_ab else None,
        "weights": weights,
        "repeat": cell.repeat,
        "time_limit_s": cell.time_limit_s,
        "grace_s": ctx.config.grace_s,
        "memory_mb": ctx.config.memory_mb,
        "threads": cell.threads,
        "normalisation": ctx.normalisations.get(cell.instance.hash) if cell.lam is not None else None,
        "extra": {"refine": cell.refine} if cell.refine else {},
        "packages": ctx.packages,
        "python": ctx.machine["python"],
        "platform": ctx.machine["platform"],
        "cpu_model": ctx.machine["cpu_model"],
        "cpu_count": ctx.machine["cpu_count"],
        "usable_cores": ctx.machine["usable_cores"],
        "hostname": ctx.machine["hostname"],
        "executor": ctx.executor,
        "group_key": gkey,
    }


def instant_row(cell: Cell, ctx: _Context, status: str, message: str) -> dict[str, Any]:
    row = _base_row(cell, ctx)
    stamp = now_iso()
    row.update(status=status, run_status=status, message=message, wall_time_s=0.0, build_time_s=0.0,
               solve_time_s=0.0, started_at=stamp, finished_at=stamp)
    return row


def _signal_name(sig: int | None) -> str:
    if sig is None:
        return ""
    try:
        return signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"


def _last_line(text: str) -> str:
    """The most telling line of a worker's log: a fatal error if there is one, else the last line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith("Fatal Python error"):
            return ln[:300]
    lines = [ln for ln in lines if not ln.startswith(("Extension modules", "File ", "Current thread", "Thread 0x"))]
    return lines[-1][:300] if lines else ""


def outcome_row(cell: Cell, ctx: _Context, outcome: dict[str, Any]) -> dict[str, Any]:
    row = _base_row(cell, ctx)
    payload = outcome.get("payload") or {}
    res = payload.get("result")
    wall = float(outcome.get("wall_time_s") or 0.0)
    finished = time.time()
    row["started_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(finished - wall))
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(finished))
    row["wall_time_s"] = wall
    row["peak_rss_mb"] = outcome.get("peak_rss_mb")
    row["exit_code"] = outcome.get("exit_code")
    row["signal"] = outcome.get("signal")
    machine = payload.get("machine")
    if machine:
        row.update({k: machine.get(k) for k in ("python", "platform", "cpu_model", "cpu_count", "usable_cores",
                                                 "hostname")})
    if payload.get("packages"):
        row["packages"] = payload["packages"]
    worker_rev = payload.get("code_revision")
    row["worker_code_revision"] = worker_rev
    if worker_rev and worker_rev != ctx.local_source:
        ctx.foreign_code = True
        row["extra"]["worker_code_differs"] = True
    kind = outcome.get("outcome")
    limits = outcome.get("limits") or {}
    log_tail = outcome.get("log_tail") or ""
    if kind == "ok" and res is not None:
        row["run_status"] = res["status"]
        row["message"] = res.get("message", "")
        for key in ("objective", "bound", "gap", "energy_j", "avg_aoi_s", "aoi_sum_s", "nodes", "trips",
                    "checker", "trace"):
            row[key] = res.get(key)
        row["build_time_s"] = float(res.get("build_time_s") or 0.0)
        row["solve_time_s"] = float(res.get("solve_time_s") or 0.0)
        row["overhead_s"] = max(0.0, wall - row["build_time_s"] - row["solve_time_s"])
        if res.get("solver_version"):
            row["solver_version"] = res["solver_version"]
        if res.get("normalisation") is not None:
            row["normalisation"] = res["normalisation"]
        if res.get("weights") and row["weights"] is None:
            row["weights"] = res["weights"]
        row["extra"].update(res.get("extra") or {})
        row["extra"]["worker_timing"] = payload.get("worker_timing")
        optimised = res.get("optimised") or {}
        row["optimised_cost"] = optimised.get("cost")
        row["optimised_bound"] = optimised.get("bound")
        if row["optimised_bound"] is None and res.get("bound") is not None and not cell.info.get("energy_only"):
            row["optimised_bound"] = res["bound"] - (row["weights"] or {}).get("constant", 0.0)
    elif kind == "ok":
        row["run_status"] = payload.get("status", "error")
        if row["run_status"] == "ok":
            row["run_status"] = "error"
        row["message"] = payload.get("message", "the worker returned no result")
        log_tail = payload.get("traceback") or log_tail
    elif kind == "killed":
        row["run_status"] = "killed"
        row["message"] = (f"still running {wall:.1f} s after start (time limit {limits.get('time_limit_s', 0):g} s "
                          f"+ grace {limits.get('grace_s', 0):g} s): process group killed")
    elif kind == "memory":
        row["run_status"] = "memory"
        row["message"] = (payload.get("message") or
                          f"the process ran out of memory (cap {limits.get('memory_mb')} MiB)"
                          + (f": {_last_line(log_tail)}" if log_tail else ""))
    else:
        row["run_status"] = "crashed"
        how = _signal_name(outcome.get("signal")) or f"exit code {outcome.get('exit_code')}"
        last = _last_line(log_tail)
        row["message"] = f"the worker died ({how}) without an answer" + (f": {last}" if last else "")
    row["status"] = row["run_status"]
    if row["run_status"] in _KEEP_LOG or log_tail.strip():  # a solved cell keeps what its solver printed too
        row["log_tail"] = log_tail
    return row


# --------------------------------------------------------------------------- running


def _make_executor(opts: RunOptions) -> Executor:
    if opts.scheduler or opts.dask:
        return DaskExecutor(opts.jobs, address=opts.scheduler, security=opts.security, dashboard=opts.dashboard)
    return LocalExecutor(opts.jobs)


def _probe(executor: Executor, config: MatrixConfig) -> dict[str, Any]:
    conic = list(config.refine.solvers) if config.refine else []
    task = {"kind": "probe", "extra_solvers": config.extra_solvers, "conic_solvers": conic, "threads": 1}
    executor.submit(("probe",), task, Limits(120.0, config.grace_s, config.memory_mb), priority=100)
    while True:
        for _tag, outcome in executor.done(timeout=0.5):
            payload = outcome.get("payload") or {}
            if outcome.get("outcome") != "ok" or payload.get("status") != "ok":
                why = payload.get("message") or _last_line(outcome.get("log_tail") or "") or outcome.get("outcome")
                raise UserError(f"probing the installed solvers failed: {why}")
            return payload


def run_matrix(config: MatrixConfig, db_path: str | Path, opts: RunOptions | None = None) -> RunReport:
    opts = opts or RunOptions()
    if opts.rerun not in RERUN_CHOICES:
        raise UserError(f"--rerun must be one of {', '.join(RERUN_CHOICES)}, got {opts.rerun!r}")
    if opts.jobs < 1:
        raise UserError(f"--jobs must be >= 1, got {opts.jobs}")
    stream = opts.stream or sys.stderr
    started = time.monotonic()
    store = Store(db_path, rtol=config.check_rtol)
    revision = opts.revision or sysinfo.code_revision()
    run_id = time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + "-" + uuid.uuid4().hex[:8]
    executor: Executor | None = opts.executor
    interrupted = failed = False
    counts = _Counts()
    notes: list[str] = []
    plan: list[Cell] = []
    to_run: list[Cell] = []
    skipped_stored = 0
    ctx: _Context | None = None
    heartbeat: Heartbeat | None = None
    try:
        with _SigTerm():
            try:
                for dead in store.mark_dead_runs():
                    print(f"uavbench: note: run {dead} was left 'running' by a runner that is gone; "
                          "marked interrupted", file=stream)
                executor = executor or _make_executor(opts)
                if getattr(executor, "dashboard_link", None):
                    print(f"uavbench: Dask dashboard at {executor.dashboard_link}", file=stream)
                probe = _probe(executor, config)
                routes, notes = resolve_routes(config, probe)
                check_cap(config, count_cells(config, routes), opts.max_cells)  # before anything is expanded
                instances = expand_instances(config)
                plan, _ = plan_cells(config, probe, instances, revision, routes)
                for note in notes:
                    print(f"uavbench: note: {note}", file=stream)
                stored_rows = store.stored([c.key for c in plan])
                existing = {k: status for k, (status, _) in stored_rows.items()}
                to_run = [c for c in plan if should_run(existing.get(c.key), opts.rerun)]
                skipped_stored = len(plan) - len(to_run)
                ctx = _Context(config, run_id, revision, sysinfo.git_revision(), executor.description, probe)
                if opts.dry_run:
                    return _report(store, ctx, plan, to_run, counts, skipped_stored, False, started, notes, executor)
                store.begin_run({
                    "run_id": run_id, "config_name": config.name, "config_source": config.source,
                    "config_text": config.text, "started_at": now_iso(), "state": "running",
                    "code_revision": revision, "git_revision": ctx.git, "executor": executor.description,
                    "jobs": opts.jobs, "argv": json.dumps(opts.argv), "machine": ctx.machine,
                    "packages": ctx.packages, "cells_planned": len(plan), **ownership.owner(),
                })
                heartbeat = Heartbeat(store.path, run_id)
                store.put_instance_sets([(config.name, s, i.hash, i.name, i.spec) for s, i in instances])
                print(f"uavbench: {len(plan)} cells in matrix {config.name!r}, {skipped_stored} already stored, "
                      f"{len(to_run)} to run ({executor.description})", file=stream)
                expected = {k: run for k, (_, run) in stored_rows.items()}
                interrupted = _execute(config, store, executor, ctx, to_run, existing, expected, opts, stream,
                                       counts)
                if config.fronts and not interrupted:
                    from uavbench.matrix.fronts import run_fronts

                    counts.stored += run_fronts(config, store, executor, instances, run_id, revision, opts.rerun,
                                                stream)
                if interrupted:
                    print("\nuavbench: interrupted: stopped; every finished cell is stored", file=stream)
            except KeyboardInterrupt:
                interrupted = True
                if executor is not None:
                    executor.stop()
                print("\nuavbench: interrupted: stopping; every finished cell is stored", file=stream)
    except BaseException:
        failed = True
        if executor is not None:
            executor.stop()  # a failure of the store (disk full, ...) must not wait for running cells
        raise
    finally:
        with _DeferInterrupt(deliver=not (interrupted or failed)):  # closing is short: let it finish
            if heartbeat is not None:
                heartbeat.stop()
            if executor is not None and opts.executor is None:
                executor.close()
            if ctx is not None and not opts.dry_run:
                state = "failed" if failed else "interrupted" if interrupted else "complete"
                try:
                    store.end_run(run_id, finished_at=now_iso(), state=state, cells_run=counts.stored,
                                  wall_time_s=time.monotonic() - started)
                except UserError:
                    if not failed:
                        raise
                    # the store's own fault is already being reported; the next command marks this run
    if ctx is None:  # stopped before the matrix was even planned
        raise KeyboardInterrupt
    assert executor is not None
    if ctx.foreign_code:
        notes.append("some cells ran on workers whose uavbench source differs from this one (see worker_code_revision)")
    return _report(store, ctx, plan, to_run, counts, skipped_stored, interrupted, started, notes, executor)


@dataclass
class _Counts:
    stored: int = 0  # cells this run stored
    duplicates: int = 0  # cells this run computed but another run stored first
    by_others: int = 0  # cells this run left to another runner on the store, which stored them


def _execute(config: MatrixConfig, store: Store, executor: Executor, ctx: _Context, to_run: list[Cell],
             existing: dict[str, str], expected: dict[str, str | None], opts: RunOptions, stream: TextIO,
             counts: _Counts) -> bool:
    """Run the cells; True if interrupted. Each cell is leased before it is submitted, so a second
    runner on the same store leaves it alone (see :mod:`uavbench.matrix.ownership`)."""
    progress = Progress(len(to_run), stream=stream, enabled=opts.progress)
    by_instance: dict[str, list[Cell]] = defaultdict(list)
    for c in to_run:
        by_instance[c.instance.hash].append(c)
    cells_by_key = {c.key: c for c in to_run}
    limits = Limits(config.time_limit_s, config.grace_s, config.memory_mb)
    queue: deque[Cell] = deque()  # prepared, not yet leased
    waiting: dict[str, Cell] = {}  # leased by another live run when last looked at
    running: set[str] = set()  # leased by this run and submitted
    #: cells leased at once: what the executor can run plus as many queued, so that runners sharing
    #: the store split the matrix instead of one leasing it all
    in_flight_max = 2 * max(1, executor.capacity)
    retry_at = 0.0

    def put(row: dict[str, Any], instant: bool = False) -> None:
        with _DeferInterrupt():
            if store.put_cell(row, replace=row["cell_key"] in existing):
                counts.stored += 1
            elif instant:  # nothing was computed: another runner wrote the same verdict first
                counts.by_others += 1
            else:
                counts.duplicates += 1
        progress.advance(row["status"], instant=instant)

    def fill() -> None:
        """Lease and submit queued cells while there is room."""
        while queue and len(running) < in_flight_max:
            room = in_flight_max - len(running)
            batch = [queue.popleft() for _ in range(min(len(queue), max(room, 32)))]
            with _DeferInterrupt():
                claimed, gone, held = store.claim(ctx.run_id, [c.key for c in batch], expected, room)
            taken, done_elsewhere, leased = set(claimed), set(gone), set(held)
            back: list[Cell] = []
            for c in batch:
                if c.key in taken:
                    running.add(c.key)
                    progress.started_work()
                    executor.submit(("cell", c.key), _cell_task(c, ctx, config), limits)
                elif c.key in done_elsewhere:
                    counts.by_others += 1
                    progress.advance(store.stored_statuses([c.key]).get(c.key, "?"))
                elif c.key in leased:
                    waiting[c.key] = c
                else:
                    back.append(c)  # no room left in this round
            queue.extendleft(reversed(back))
            if back and not taken:  # no room after all: wait for a cell to finish
                break

    for ihash, cells in by_instance.items():
        inst = cells[0].instance
        known = store.normalisation(ihash, ctx.revision)
        if known is not None:
            ctx.normalisations[ihash] = known
        need_norm = known is None and any(c.lam is not None for c in cells)
        routes: dict[str, list[str]] = defaultdict(list)
        solvers: set[str] = set()
        for c in cells:
            if c.kind == "solve" and c.solver != "none":
                if c.solver not in routes[c.formulation]:
                    routes[c.formulation].append(c.solver)
                solvers.add(c.solver)
            if c.kind == "refine" and c.refine and c.refine.get("route_solver"):
                routes[c.refine["route"]].append(c.refine["route_solver"])
                solvers.add(c.refine["route_solver"])
        task = {
            "kind": "prepare", "instance": inst.data, "instance_hash": ihash, "instance_name": inst.name,
            "need_normalisation": need_norm, "normalisation_solver": config.normalisation_solver,
            "normalisation_method": config.normalisation_method,
            "time_limit_s": config.normalisation_time_limit_s, "threads": config.threads,
            "routes": dict(routes), "solvers": sorted(solvers), "extra_solvers": config.extra_solvers,
        }
        executor.submit(("prepare", ihash), task,
                        Limits(config.normalisation_time_limit_s, config.grace_s, config.memory_mb), priority=10)
    applicability: dict[str, dict[str, str | None]] = {}
    progress.draw(force=True)

    def handle(tag: tuple[str, ...], outcome: dict[str, Any], stopping: bool = False) -> None:
        if tag[0] == "prepare":
            if not stopping:
                _prepared(tag[1], outcome)
            return
        running.discard(tag[1])
        if outcome.get("outcome") == "interrupted":
            return
        if stopping and outcome.get("harness"):
            return  # the stop itself broke the harness (a cancelled or lost future): run it on resume
        put(outcome_row(cells_by_key[tag[1]], ctx, outcome))

    def _prepared(ihash: str, outcome: dict[str, Any]) -> None:
        payload = outcome.get("payload") or {}
        if outcome.get("outcome") == "ok" and payload.get("status") == "ok":
            applicability[ihash] = payload.get("applicability", {})
            if payload.get("normalisation"):
                ctx.normalisations[ihash] = payload["normalisation"]
                store.put_normalisation(ihash, ctx.revision, payload["normalisation"])
            if payload.get("normalisation_error"):
                ctx.norm_errors[ihash] = payload["normalisation_error"]
        else:
            why = payload.get("message") or outcome.get("outcome")
            applicability[ihash] = {}
            if ihash not in ctx.normalisations:
                ctx.norm_errors[ihash] = f"the prepare task ended {why}"
        for c in by_instance[ihash]:
            reason = _not_applicable(c, ctx, applicability[ihash])
            if reason is not None:
                put(instant_row(c, ctx, "not_applicable", reason), instant=True)
            elif c.lam is not None and ihash not in ctx.normalisations:
                put(instant_row(c, ctx, "error", "normalisation failed: " + ctx.norm_errors.get(ihash, "unknown")),
                    instant=True)
            else:
                queue.append(c)

    interrupted = False
    try:
        while executor.pending or queue or waiting:
            for tag, outcome in executor.done(timeout=0.5):
                handle(tag, outcome)
            fill()
            if waiting and time.monotonic() >= retry_at:  # leased elsewhere: stored meanwhile, or free again?
                retry_at = time.monotonic() + min(2.0, ownership.heartbeat_s())
                with _DeferInterrupt():
                    for dead in store.mark_dead_runs():
                        print(f"\nuavbench: note: the runner of run {dead} is gone (its process ended, or no "
                              f"heartbeat for {ownership.stale_after_s():g} s); marked interrupted, its cells "
                              "taken over", file=stream)
                queue.extendleft(reversed(list(waiting.values())))
                waiting.clear()
                fill()
            progress.draw()
    except KeyboardInterrupt:
        interrupted = True
        executor.stop()
        end = time.monotonic() + 10.0
        while executor.pending and time.monotonic() < end:  # store what finished before the stop
            for tag, outcome in executor.done(timeout=0.2):
                handle(tag, outcome, stopping=True)
    progress.finish()
    return interrupted


def _not_applicable(cell: Cell, ctx: _Context, applicability: dict[str, str | None]) -> str | None:
    if cell.kind == "refine":
        assert cell.refine is not None
        conic = ctx.probe.get("conic_solvers", {}).get(cell.solver, {})
        if not conic.get("available", False):
            return f"conic solver {cell.solver} is not available: {conic.get('reason', 'unknown')}"
        if not cell.instance.has_layout:
            return "SCA refinement needs a physical layout; this instance holds only arc matrices"
        rs = cell.refine.get("route_solver")
        if rs:
            return applicability.get(f"{cell.refine['route']}|{rs}")
        return None
    if cell.solver == "none":
        return None
    info = ctx.probe["solvers"].get(cell.solver, {})
    if not info.get("available", False):
        return f"solver {cell.solver} is not available: {info.get('reason', 'unknown')}"
    return applicability.get(f"{cell.formulation}|{cell.solver}")


def _cell_task(cell: Cell, ctx: _Context, config: MatrixConfig) -> dict[str, Any]:
    return {
        "kind": "cell",
        "instance": cell.instance.data,
        "instance_hash": cell.instance.hash,
        "instance_name": cell.instance.name,
        "formulation": cell.formulation,
        "solver": cell.solver,
        "lam": cell.lam,
        "weights_ab": list(cell.weights_ab) if cell.weights_ab else None,
        "normalisation": ctx.normalisations.get(cell.instance.hash) if cell.lam is not None else None,
        "time_limit_s": cell.time_limit_s,
        "threads": cell.threads,
        "refine": cell.refine,
        "extra_solvers": config.extra_solvers,
    }


def _report(store: Store, ctx: _Context, plan: list[Cell], to_run: list[Cell], counts: _Counts, skipped: int,
            interrupted: bool, started: float, notes: list[str], executor: Executor) -> RunReport:
    keys = [c.key for c in plan]
    rows: list[dict[str, Any]] = []
    for i in range(0, len(keys), 500):
        chunk = keys[i: i + 500]
        rows += store.cells(f"WHERE cell_key IN ({','.join('?' * len(chunk))})", tuple(chunk))
    groups = {r["group_key"] for r in rows if r.get("group_key")}
    disagreements = [d for d in store.disagreements(ctx.revision) if d["group_key"] in groups]
    return RunReport(
        run_id=ctx.run_id, planned=len(plan), to_run=len(to_run), stored=counts.stored, skipped_stored=skipped,
        duplicates=counts.duplicates, by_others=counts.by_others, interrupted=interrupted,
        wall_time_s=time.monotonic() - started, executor=executor.description, rows=rows,
        disagreements=disagreements, notes=notes,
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
            lines.append(f"  {r['status']}: {r['instance_name']} {r['formulation']}/{r['solver']} {lam}: "
                         f"{(r.get('message') or '')[:160]}")
        if len(failures) > 10:
            lines.append(f"  ... and {len(failures) - 10} more")
    for note in report.notes:
        if "left out" not in note:
            lines.append(f"note: {note}")
    return "\n".join(lines)

