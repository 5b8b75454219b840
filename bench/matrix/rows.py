"""The rows the runner stores: what every cell row says (the cell, the run, the machine), a row for a
cell decided without running (``not_applicable``, a failed normalisation), and a row from a worker's
outcome (its result, or how its process ended).
"""

from __future__ import annotations

import signal
import time
from typing import Any

from uavbench.matrix import sysinfo
from uavbench.matrix.config_model import MatrixConfig
from uavbench.matrix.crosscheck import group_key
from uavbench.matrix.planning import Cell
from uavbench.matrix.store import now_iso
from uavbench.matrix.tasks import TaskOutcome

#: statuses whose worker log is kept with the row
KEEP_LOG = ("error", "crashed", "killed", "memory", "mismatch", "infeasible", "unbounded")
#: the machine fields of a row, from the runner's machine or the worker's own
MACHINE_FIELDS = ("python", "platform", "cpu_model", "cpu_count", "usable_cores", "hostname")
#: the result fields a solved cell's row copies as they are
RESULT_FIELDS = (
    "objective",
    "bound",
    "gap",
    "energy_j",
    "avg_aoi_s",
    "aoi_sum_s",
    "nodes",
    "trips",
    "checker",
    "trace",
)


class RunContext:
    """What every row of one run shares, and what the run learns as it goes (normalisations)."""

    def __init__(
        self, config: MatrixConfig, run_id: str, revision: str, git: str | None, executor: str, probe: dict[str, Any]
    ) -> None:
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


def _weights_of(cell: Cell, ctx: RunContext) -> dict[str, float] | None:
    from uavbench.normalisation import Normalisation

    if cell.lam is None:
        assert cell.weights_ab is not None
        return {"energy": cell.weights_ab[0], "aoi_sum": cell.weights_ab[1], "constant": 0.0}
    norm = ctx.normalisations.get(cell.instance.hash)
    if norm is None:
        return None
    w = Normalisation(**norm).weights(cell.lam, cell.instance.num_sensors)
    return {"energy": w.energy, "aoi_sum": w.aoi_sum, "constant": w.constant}


def _base_row(cell: Cell, ctx: RunContext) -> dict[str, Any]:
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
        "extra": {"refine": cell.refine.to_dict()} if cell.refine else {},
        "packages": ctx.packages,
        **{k: ctx.machine[k] for k in MACHINE_FIELDS},
        "executor": ctx.executor,
        "group_key": gkey,
    }


def instant_row(cell: Cell, ctx: RunContext, status: str, message: str) -> dict[str, Any]:
    row = _base_row(cell, ctx)
    stamp = now_iso()
    row.update(
        status=status,
        run_status=status,
        message=message,
        wall_time_s=0.0,
        build_time_s=0.0,
        solve_time_s=0.0,
        started_at=stamp,
        finished_at=stamp,
    )
    return row


def _signal_name(sig: int | None) -> str:
    if sig is None:
        return ""
    try:
        return signal.Signals(sig).name
    except ValueError:
        return f"signal {sig}"


def last_line(text: str) -> str:
    """The most telling line of a worker's log: a fatal error if there is one, else the last line."""
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    for ln in lines:
        if ln.startswith("Fatal Python error"):
            return ln[:300]
    lines = [ln for ln in lines if not ln.startswith(("Extension modules", "File ", "Current thread", "Thread 0x"))]
    return lines[-1][:300] if lines else ""


def outcome_row(cell: Cell, ctx: RunContext, outcome: TaskOutcome) -> dict[str, Any]:
    """The row of a cell that ran: its checked result, or how its worker failed."""
    row = _base_row(cell, ctx)
    payload = outcome.answer
    _add_process_fields(row, outcome)
    _add_worker_context(row, ctx, payload)
    res = payload.get("result")
    log_tail = outcome.log_tail or ""
    if outcome.outcome == "ok" and res is not None:
        _add_result(row, cell, res, payload, outcome.wall_time_s)
    elif outcome.outcome == "ok":
        row["run_status"] = payload.get("status", "error")
        if row["run_status"] == "ok":
            row["run_status"] = "error"
        row["message"] = payload.get("message", "the worker returned no result")
        log_tail = payload.get("traceback") or log_tail
    else:
        row["run_status"], row["message"] = _failure(outcome, payload, log_tail)
    row["status"] = row["run_status"]
    if row["run_status"] in KEEP_LOG or log_tail.strip():  # a solved cell keeps what its solver printed too
        row["log_tail"] = log_tail
    return row


def _add_process_fields(row: dict[str, Any], outcome: TaskOutcome) -> None:
    wall = float(outcome.wall_time_s or 0.0)
    finished = time.time()
    row["started_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(finished - wall))
    row["finished_at"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(finished))
    row["wall_time_s"] = wall
    row["peak_rss_mb"] = outcome.peak_rss_mb
    row["exit_code"] = outcome.exit_code
    row["signal"] = outcome.signal


def _add_worker_context(row: dict[str, Any], ctx: RunContext, payload: dict[str, Any]) -> None:
    """The worker's machine, packages and source revision (a worker on other code is flagged)."""
    machine = payload.get("machine")
    if machine:
        row.update({k: machine.get(k) for k in MACHINE_FIELDS})
    if payload.get("packages"):
        row["packages"] = payload["packages"]
    worker_rev = payload.get("code_revision")
    row["worker_code_revision"] = worker_rev
    if worker_rev and worker_rev != ctx.local_source:
        ctx.foreign_code = True
        row["extra"]["worker_code_differs"] = True


def _add_result(
    row: dict[str, Any], cell: Cell, res: dict[str, Any], payload: dict[str, Any], wall_time_s: float
) -> None:
    row["run_status"] = res["status"]
    row["message"] = res.get("message", "")
    for key in RESULT_FIELDS:
        row[key] = res.get(key)
    row["build_time_s"] = float(res.get("build_time_s") or 0.0)
    row["solve_time_s"] = float(res.get("solve_time_s") or 0.0)
    row["overhead_s"] = max(0.0, float(wall_time_s or 0.0) - row["build_time_s"] - row["solve_time_s"])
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


def _failure(outcome: TaskOutcome, payload: dict[str, Any], log_tail: str) -> tuple[str, str]:
    """(status, message) of a worker that ended without an answer of its own."""
    wall = float(outcome.wall_time_s or 0.0)
    limits = outcome.limits or {}
    if outcome.outcome == "killed":
        return "killed", (
            f"still running {wall:.1f} s after start (time limit {limits.get('time_limit_s', 0):g} s "
            f"+ grace {limits.get('grace_s', 0):g} s): process group killed"
        )
    if outcome.outcome == "memory":
        return "memory", (
            payload.get("message")
            or f"the process ran out of memory (cap {limits.get('memory_mb')} MiB)"
            + (f": {last_line(log_tail)}" if log_tail else "")
        )
    how = _signal_name(outcome.signal) or f"exit code {outcome.exit_code}"
    last = last_line(log_tail)
    return "crashed", f"the worker died ({how}) without an answer" + (f": {last}" if last else "")
