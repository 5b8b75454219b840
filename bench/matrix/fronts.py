"""Front cells of the matrix: a ``[[fronts]]`` table of the config -> one isolated worker task per
(instance, method) -> the front and its points in the store (:mod:`uavbench.matrix.front_store`).

A front cell runs :func:`uavbench.formulations.pareto.build_front` in its own process with the
front's time limit (plus the config's ``grace_s`` before a hard kill), like a solve cell. Every
point comes back with the time it was found, so the report draws anytime curves from the store.
Re-running skips stored fronts (``--rerun all`` redoes them, ``failed`` redoes errors).
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from typing import Any, TextIO

from uavbench.errors import UserError
from uavbench.matrix import front_store
from uavbench.matrix.config_model import FrontSpec, MatrixConfig
from uavbench.matrix.tasks import FrontTask, Limits, TaskOutcome
from uavbench.status import BROKEN, in_order

KEY_VERSION = 1
#: front cells ``--rerun failed`` runs again: those that broke (a front makes no claim a checker refutes)
FAILED = in_order(BROKEN)


@dataclass
class FrontCell:
    key: str
    set_name: str
    instance: Any  # runner.InstanceRef
    method: str
    route: str | None
    solver: str | None
    time_limit_s: float
    threads: int
    lambda_step: float


def plan_fronts(config: MatrixConfig, instances: list[tuple[str, Any]], revision: str) -> list[FrontCell]:
    names = {s.name for s in config.instance_sets}
    out: dict[str, FrontCell] = {}
    for spec in config.fronts:
        unknown = [s for s in (spec.sets or ()) if s not in names]
        if unknown:
            raise UserError(f"[[fronts]] names no instance set {unknown[0]!r}")
        for set_name, inst in instances:
            if spec.sets is not None and set_name not in spec.sets:
                continue
            for method in spec.methods:
                cell = _cell(spec, method, set_name, inst, config, revision)
                out.setdefault(cell.key, cell)
    return list(out.values())


def _cell(spec: FrontSpec, method: str, set_name: str, inst: Any, config: MatrixConfig, revision: str) -> FrontCell:
    payload = {
        "v": KEY_VERSION,
        "revision": revision,
        "instance": inst.hash,
        "method": method,
        "route": spec.route,
        "solver": spec.solver,
        "time_limit_s": spec.time_limit_s,
        "threads": config.threads,
        "lambda_step": spec.lambda_step,
    }
    key = hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:32]
    return FrontCell(
        key, set_name, inst, method, spec.route, spec.solver, spec.time_limit_s, config.threads, spec.lambda_step
    )


def front_task(task: FrontTask) -> dict[str, Any]:
    """Worker side: build the front, every point checked, each with the time it was found."""
    from uavbench.formulations import FormulationError
    from uavbench.formulations.pareto import build_front, resolve_formulation_name
    from uavbench.formulations.pareto_methods import exact_route
    from uavbench.instances.fileformat import instance_from_dict
    from uavbench.solve import resolve_formulation, resolve_solver

    instance = instance_from_dict(task.instance, name=task.instance_name)
    method = task.method
    solver = task.solver
    adapter = None
    try:
        if method in ("exact", "certified"):
            form: Any = "dp"
            if method == "certified" or exact_route(instance.num_sensors) != "pareto-dp":
                adapter = resolve_solver(solver or "highs")
        else:
            name = resolve_formulation_name(instance, method, task.route, solver)
            form = resolve_formulation(name)
            if name not in ("dp", "dp-hamiltonian") and getattr(form.info, "kind", "") != "direct":
                adapter = resolve_solver(solver or "highs")
        front = build_front(
            instance,
            method,
            form,
            adapter,
            time_limit_s=task.time_limit_s,
            threads=int(task.threads),
            lambda_step=float(task.lambda_step),
        )
    except (UserError, FormulationError) as exc:
        return {"result": None, "status": "error", "message": str(exc)}
    data = front.to_dict()
    for p in data["points"]:
        if p.get("found_s") is None:  # methods that do not time their points: all at the end
            p["found_s"] = front.time_s
    return {"result": data}


def _row(
    cell: FrontCell, run_id: str, config: MatrixConfig, revision: str, outcome: TaskOutcome
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    payload = outcome.answer
    res = payload.get("result")
    row: dict[str, Any] = {
        "front_key": cell.key,
        "run_id": run_id,
        "config_name": config.name,
        "code_revision": revision,
        "instance_set": cell.set_name,
        "instance_name": cell.instance.name,
        "instance_hash": cell.instance.hash,
        "num_sensors": cell.instance.num_sensors,
        "method": cell.method,
        "route": cell.route or "",
        "solver": cell.solver or "",
        "time_limit_s": cell.time_limit_s,
        "threads": cell.threads,
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    if outcome.outcome == "ok" and res is not None:
        row.update(
            {
                "status": res["status"],
                "complete": bool(res["complete"]),
                "time_s": res["time_s"],
                "points": len(res["points"]),
                "hv_gap": res.get("hv_gap"),
                "lower_bound_set": res.get("lower_bound_set"),
                "message": res.get("message", ""),
                "route": res.get("formulation", row["route"]),
                "solver": res.get("solver", row["solver"]),
                "extra": res.get("extra", {}),
            }
        )
        return row, res["points"]
    status = payload.get("status") if outcome.outcome == "ok" else outcome.outcome
    row.update(
        {
            "status": status or "error",
            "complete": False,
            "time_s": outcome.wall_time_s,
            "points": 0,
            "message": payload.get("message") or (outcome.log_tail or "")[-300:],
            "extra": {},
        }
    )
    return row, []


def run_fronts(
    config: MatrixConfig,
    store: Any,
    executor: Any,
    instances: list[tuple[str, Any]],
    run_id: str,
    revision: str,
    rerun: str,
    stream: TextIO,
) -> int:
    """Run and store the front cells; returns how many were stored."""
    front_store.ensure_tables(store)
    cells = plan_fronts(config, instances, revision)
    known = front_store.stored_keys(store)
    todo = [c for c in cells if c.key not in known or rerun == "all" or (rerun == "failed" and known[c.key] in FAILED)]
    if not cells:
        return 0
    print(
        f"uavbench: {len(cells)} front cells, {len(cells) - len(todo)} already stored, {len(todo)} to run", file=stream
    )
    by_key = {c.key: c for c in todo}
    for c in todo:
        task = FrontTask(
            instance=c.instance.data,
            instance_hash=c.instance.hash,
            instance_name=c.instance.name,
            method=c.method,
            route=c.route,
            solver=c.solver,
            time_limit_s=c.time_limit_s,
            threads=c.threads,
            lambda_step=c.lambda_step,
            extra_solvers=dict(config.extra_solvers),
        )
        executor.submit(("front", c.key), task, Limits(c.time_limit_s, config.grace_s, config.memory_mb))
    stored = 0
    while executor.pending:
        for tag, outcome in executor.done(timeout=0.5):
            if tag[0] != "front" or outcome.outcome == "interrupted":
                continue
            cell = by_key[tag[1]]
            row, points = _row(cell, run_id, config, revision, outcome)
            if front_store.put_front(store, row, points, replace=cell.key in known):
                stored += 1
            print(
                f"uavbench: front {cell.instance.name} {cell.method}: {row['status']}, {row['points']} points",
                file=stream,
            )
    return stored
