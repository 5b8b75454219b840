"""Planning the matrix: the instances of each set, the (formulation, solver) routes, and every cell
with its key (a hash of what decides its answer, so a resumed run finds the cells already stored).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.config_model import InstanceSet, MatrixConfig, Routes
from uavbench.matrix.store import FAILED_STATUSES
from uavbench.matrix.tasks import RefineRoute

RERUN_CHOICES = ("none", "failed", "all")
#: part of every cell key: raise it when what decides a cell's answer changes
KEY_VERSION = 1
#: an objective: lambda (with the instance's normalisation) or raw weights (a, b)
Objective = tuple[float | None, tuple[float, float] | None]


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
    refine: RefineRoute | None = None
    info: dict[str, Any] = field(default_factory=dict)  # the formulation's probe entry

    def label(self) -> str:
        obj = f"lambda={self.lam:g}" if self.lam is not None else f"weights={self.weights_ab}"
        return f"{self.instance.name} {self.formulation}/{self.solver} {obj} #{self.repeat}"


def cell_key(payload: dict[str, Any]) -> str:
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def expand_instances(config: MatrixConfig) -> list[tuple[str, InstanceRef]]:
    """Every instance of every set, generated or loaded, as (set name, reference)."""
    out: list[tuple[str, InstanceRef]] = []
    for iset in config.instance_sets:
        out += [(iset.name, ref) for ref in _generated(iset)]
        out += [(iset.name, ref) for ref in _from_files(iset)]
    return out


def _generated(iset: InstanceSet) -> list[InstanceRef]:
    from uavbench.instances.fileformat import instance_to_dict
    from uavbench.instances.instance import InstanceError

    refs: list[InstanceRef] = []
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
        spec = {"generator": gen.to_dict()}
        refs.append(InstanceRef(name, inst.content_hash(), data, spec, inst.num_sensors, inst.layout is not None))
    return refs


def _from_files(iset: InstanceSet) -> list[InstanceRef]:
    from uavbench.instances.fileformat import instance_to_dict, load
    from uavbench.instances.instance import InstanceError

    refs: list[InstanceRef] = []
    for path in iset.files:
        try:
            inst = load(path)
        except InstanceError as exc:
            raise UserError(f"instance set {iset.name!r}: {exc}") from None
        spec = {"file": path, "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest()}
        data = instance_to_dict(inst)
        refs.append(InstanceRef(inst.name, inst.content_hash(), data, spec, inst.num_sensors, inst.layout is not None))
    return refs


def _check_formulation(name: str, forms: dict[str, Any]) -> None:
    if name not in forms:
        raise UserError(f"unknown formulation {name!r}: choose from {', '.join(forms)}")
    if "error" in forms[name]:
        raise UserError(f"formulation {name!r} does not load: {forms[name]['error']}")


def _check_solver(name: str, solvers_info: dict[str, Any]) -> None:
    if name not in solvers_info:
        raise UserError(f"unknown solver {name!r}: choose from {', '.join(solvers_info)}")


def _note(notes: list[str], note: str) -> None:
    if note not in notes:
        notes.append(note)


def _listed_routes(
    listed: Sequence[tuple[str, str | None]], forms: dict[str, Any], solvers_info: dict[str, Any], installed: list[str]
) -> list[tuple[str, str]]:
    """The routes written out as FORMULATION[/SOLVER] (no solver: every installed one)."""
    pairs: list[tuple[str, str]] = []
    for form, solver in listed:
        _check_formulation(form, forms)
        if not forms[form]["needs_solver"]:
            if solver not in (None, "none"):
                raise UserError(f"route {form}/{solver}: formulation {form!r} takes no solver")
            pairs.append((form, "none"))
        elif solver is None:
            pairs += [(form, s) for s in installed]
        else:
            _check_solver(solver, solvers_info)
            pairs.append((form, solver))
    return list(dict.fromkeys(pairs))


def _chosen_formulations(routes: Routes, forms: dict[str, Any], notes: list[str]) -> list[str]:
    """The formulations named, else every one that loads (a note names those that do not)."""
    if routes.formulations is not None:
        for n in routes.formulations:
            _check_formulation(n, forms)
        return list(routes.formulations)
    for n, f in forms.items():
        if "error" in f:
            _note(notes, f"formulation {n} left out: it does not load ({f['error']})")
    return [n for n, f in forms.items() if "error" not in f]


def _chosen_solvers(routes: Routes, solvers_info: dict[str, Any], installed: list[str], notes: list[str]) -> list[str]:
    """The solvers named, else every installed one (a note names those that are not)."""
    if routes.solvers is not None:
        for n in routes.solvers:
            _check_solver(n, solvers_info)
        return list(routes.solvers)
    missing = [f"{n} ({s['reason']})" for n, s in solvers_info.items() if not s["available"]]
    if missing:
        _note(notes, "solvers not installed, left out: " + "; ".join(missing))
    return installed


def _resolve_routes(
    routes: Routes, forms: dict[str, Any], solvers_info: dict[str, Any], notes: list[str]
) -> list[tuple[str, str]]:
    """(formulation, solver) pairs; solver "none" for formulations that need none."""
    installed = [n for n, s in solvers_info.items() if s["available"]]
    if routes.routes is not None:
        return _listed_routes(routes.routes, forms, solvers_info, installed)
    names = _chosen_formulations(routes, forms, notes)
    solvers = _chosen_solvers(routes, solvers_info, installed, notes)
    pairs: list[tuple[str, str]] = []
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


class KeyTemplate:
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
            return cell_key(dict(self.payload, lam=lam, weights=weights, repeat=repeat))
        p = self.parts
        w = "null" if weights is None else json.dumps(list(weights), separators=(",", ":"), default=float)
        lam_text = "null" if lam is None else float.__repr__(lam)  # as json writes a finite float
        text = f"{p[0]}{lam_text}{p[1]}{int(repeat)}{p[2]}{w}{p[3]}"
        return hashlib.sha256(text.encode()).hexdigest()[:32]


class _CellSet:
    """The cells planned so far, by key (a cell planned twice is kept once)."""

    def __init__(self, config: MatrixConfig, revision: str) -> None:
        self.config = config
        self.revision = revision
        self.cells: dict[str, Cell] = {}

    def add(
        self,
        kind: str,
        set_name: str,
        inst: InstanceRef,
        fname: str,
        solver: str,
        objectives: list[Objective],
        limit: float,
        info: dict[str, Any],
        refine: RefineRoute | None = None,
    ) -> None:
        """One cell per objective and repeat of this route on this instance, but those skipped."""
        config = self.config
        base: dict[str, Any] = {
            "v": KEY_VERSION,
            "revision": self.revision,
            "instance": inst.hash,
            "kind": kind,
            "formulation": fname,
            "solver": solver,
            "time_limit_s": limit,
            "threads": config.threads,
        }
        if refine is not None:
            base["refine"] = refine.to_dict()
        template = KeyTemplate(base)
        for lam, w in objectives:
            if config.skip and config.skipped(fname, solver, set_name, inst.num_sensors, lam):
                continue
            for rep in range(config.repeats):
                key = template.key(lam, w, rep)
                if key not in self.cells:
                    self.cells[key] = Cell(
                        key, kind, set_name, inst, fname, solver, lam, w, rep, limit, config.threads, refine, info
                    )


def _check_refine(config: MatrixConfig, forms: dict[str, Any]) -> None:
    """The [refine] table names a loadable route (with its solver if it needs one) and known sets."""
    ref = config.refine
    if ref is None:
        return
    if ref.route not in forms or "error" in forms[ref.route]:
        raise UserError(f"[refine] route {ref.route!r} is not a loadable formulation")
    if forms[ref.route]["needs_solver"] and not ref.route_solver:
        raise UserError(f"[refine] route {ref.route!r} needs a solver: write it as {ref.route}/SOLVER")
    names = {s.name for s in config.instance_sets}
    unknown = [s for s in (ref.sets or ()) if s not in names]
    if unknown:
        raise UserError(f"[refine] names no instance set {unknown[0]!r}")


def _objectives_by_set(config: MatrixConfig) -> dict[str, list[Objective]]:
    out: dict[str, list[Objective]] = {}
    for iset in config.instance_sets:
        lambdas, weights = config.objectives_of(iset)
        out[iset.name] = [(lam, None) for lam in lambdas] + [(None, w) for w in weights]
    return out


def _add_refine_cells(
    cells: _CellSet, set_name: str, inst: InstanceRef, objectives: list[Objective], forms: dict[str, Any]
) -> None:
    """The SCA cells of the [refine] table on one instance (its own objectives, else the set's)."""
    config = cells.config
    ref = config.refine
    if ref is None or (ref.sets is not None and set_name not in ref.sets):
        return
    if ref.lambdas is not None or ref.weights is not None:
        objectives = [(lam, None) for lam in (ref.lambdas or ())] + [(None, w) for w in (ref.weights or ())]
    limit = ref.time_limit_s or config.time_limit_s
    info = {"kind": "refine", "mode": forms[ref.route]["mode"], "energy_only": False, "needs_solver": True}
    for conic in ref.solvers:
        refine = RefineRoute(route=ref.route, route_solver=ref.route_solver, solver=conic)
        cells.add("refine", set_name, inst, "sca", conic, objectives, limit, info, refine)


def plan_cells(
    config: MatrixConfig,
    probe: dict[str, Any],
    instances: list[tuple[str, InstanceRef]],
    revision: str,
    routes_by_set: dict[str, list[tuple[str, str]]] | None = None,
) -> tuple[list[Cell], list[str]]:
    """Every cell of the matrix (deduplicated by key), and notes for the user."""
    notes: list[str] = []
    forms = probe["formulations"]
    if routes_by_set is None:
        routes_by_set, notes = resolve_routes(config, probe)
    _check_refine(config, forms)
    objectives_by_set = _objectives_by_set(config)
    cells = _CellSet(config, revision)
    for set_name, inst in instances:
        objectives = objectives_by_set[set_name]
        for fname, solver in routes_by_set[set_name]:
            cells.add("solve", set_name, inst, fname, solver, objectives, config.time_limit_s, forms[fname])
        _add_refine_cells(cells, set_name, inst, objectives, forms)
    return list(cells.cells.values()), notes


def should_run(stored_status: str | None, rerun: str) -> bool:
    if stored_status is None or rerun == "all":
        return True
    return rerun == "failed" and stored_status in FAILED_STATUSES
