"""The benchmark specs: what is run (instance, formulation, solver, objective) and what it measures.

Every spec runs one unit of the suite's real work through the library's own entry points and returns
a :class:`Measurement`: the *work counts* (integers that are deterministic on one thread for fixed
package versions: branch-and-bound nodes, simplex iterations, Benders iterations and cuts, SCA
iterations, model sizes) and a few *values* (objectives, recomputed figures) that must not move
either. Both gates use the same specs: the work-count gate compares a spec's Measurement with the
committed ``baselines/workcounts.json``; the timing gate times the same call with pytest-benchmark.

Instances are generated (:func:`uavbench.instances.generate.generate` is seeded and byte-for-byte
reproducible), except the authors' SCA reference pass, read with
:func:`uavbench.reference_case.load_reference_case` from the shared reference data when present.

:data:`SLOWER` holds deliberately slower variants of some specs under the same names (a looser
formulation, a separation without its subtour cuts): they exist to show that the gates trip.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from uavbench.instances.evaluation import Weights
from uavbench.instances.instance import Instance
from uavbench.matrix.sysinfo import versions_of

if TYPE_CHECKING:
    from uavbench.instances.trajectory import PassSpec

#: every solver runs on one thread; the time limit only stops a pathological regression
THREADS = 1
TIME_LIMIT_S = 300.0
#: the objective of the routing specs (``uavbench solve --weights 1,30``)
WEIGHTS = (1.0, 30.0)

#: the checkout this package is installed from (pip install -e); in an installed wheel, a folder without
#: tests/ (the reference spec is then skipped, and refresh refuses in one line)
REPO_ROOT = Path(__file__).resolve().parents[2]
#: where the authors' SCA case lives (a sibling of the repository, as for the core tests)
REFERENCE_ENV = "UAVBENCH_REFERENCE_DIR"
DEFAULT_REFERENCE = REPO_ROOT / "tests" / "data" / "reference" / "AoIEnergyUAVTraOpt"


class SpecUnavailable(RuntimeError):
    """The spec cannot run here (its data or package is missing); the gate skips it, saying why."""


@dataclass(frozen=True)
class Measurement:
    status: str
    counts: dict[str, int]
    values: dict[str, float]

    def to_dict(self) -> dict[str, object]:
        return {"status": self.status, "counts": dict(self.counts), "values": dict(self.values)}


@dataclass(frozen=True)
class BenchSpec:
    """One benchmark. ``kind`` picks the runner; the other fields say what it runs.

    * ``solve``: ``solve_with_weights`` (formulation -> adapter -> checker) on a generated instance;
    * ``build``: ``formulation.build`` -> LinearModel, no solver;
    * ``build-pyomo``: the same LinearModel rebuilt as a Pyomo model and loaded into Pyomo's
      persistent HiGHS interface (the build of ``pyomo_highs.py``, no solve);
    * ``check``: the independent checker on a fixed route through all sensors;
    * ``sca``: one pass refined by SCA (``refine_pass``, the compiled problem not cached).
    """

    name: str
    kind: str
    sensors: int = 0
    seed: int = 1
    formulation: str | None = None
    solver: str | None = None
    objective: tuple[float, float] = WEIGHTS
    #: keyword arguments of the formulation's class (e.g. ``sec=False``), none for the registered one
    formulation_options: tuple[tuple[str, object], ...] = ()
    #: ``SolveOptions.subproblem_solver`` (decompositions: None is the closed-form separation)
    subproblem_solver: str | None = None
    #: ``generated`` or ``reference`` (the authors' pass) for SCA specs
    source: str = "generated"
    #: distributions whose versions fix the work counts (a different version skips the comparison)
    packages: tuple[str, ...] = ()
    #: pytest-benchmark pedantic settings (each round is one call of the prepared run)
    rounds: int = 3
    warmup_rounds: int = 0
    #: how many times one run repeats its work (for work too short to time once: the checker)
    repeat: int = 1
    description: str = ""

    def describe(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "instance": self.instance_label(),
            "formulation": self.formulation,
            "solver": self.solver,
            "objective": list(self.objective) if self.kind in ("solve", "build", "build-pyomo") else "pass weights",
            "formulation_options": dict(self.formulation_options),
            "subproblem_solver": self.subproblem_solver,
            "description": self.description,
        }

    def instance_label(self) -> str:
        if self.kind == "sca" and self.source == "reference":
            return "authors' reference pass (AoIEnergyUAVTraOpt)"
        return f"generate({self.sensors}, seed={self.seed})"


def _solve(
    name: str,
    k: int,
    formulation: str,
    solver: str | None,
    packages: tuple[str, ...],
    *,
    rounds: int = 3,
    warmup: int = 0,
    description: str = "",
    **extra: Any,
) -> BenchSpec:
    return BenchSpec(
        name=name,
        kind="solve",
        sensors=k,
        formulation=formulation,
        solver=solver,
        packages=packages,
        rounds=rounds,
        warmup_rounds=warmup,
        description=description,
        **extra,
    )


SPECS: tuple[BenchSpec, ...] = (
    _solve("solve.flow.highs.k9", 9, "flow", "highs", ("highspy",), description="the paper's flow MILP under HiGHS"),
    _solve(
        "solve.flow-strong.highs.k9",
        9,
        "flow-strong",
        "highs",
        ("highspy",),
        description="the tightened flow MILP under HiGHS",
    ),
    _solve(
        "solve.position.highs.k9",
        9,
        "position",
        "highs",
        ("highspy",),
        rounds=5,
        warmup=1,
        description="the position formulation under HiGHS",
    ),
    _solve(
        "solve.benders-strong.highs.k7",
        7,
        "benders-strong",
        "highs",
        ("highspy",),
        description="classic Benders (Algorithm 1), HiGHS master, closed-form strengthened separation",
    ),
    _solve(
        "solve.benders-bc-strong.scip.k10",
        10,
        "benders-bc-strong",
        "scip",
        ("pyscipopt",),
        description="branch-and-cut Benders under SCIP, closed-form separation with Pareto and subtour cuts",
    ),
    _solve("solve.dp.k13", 13, "dp", None, (), rounds=5, warmup=1, description="exact dynamic programme"),
    BenchSpec(
        "build.flow.direct.k60",
        "build",
        60,
        formulation="flow",
        rounds=5,
        warmup_rounds=1,
        description="flow MILP build -> LinearModel, K = 60",
    ),
    BenchSpec(
        "build.flow-strong.direct.k60",
        "build",
        60,
        formulation="flow-strong",
        rounds=5,
        warmup_rounds=1,
        description="tightened flow MILP build -> LinearModel, K = 60",
    ),
    BenchSpec(
        "build.flow-strong.pyomo.k60",
        "build-pyomo",
        60,
        formulation="flow-strong",
        solver="pyomo-highs",
        packages=("pyomo", "highspy"),
        rounds=3,
        warmup_rounds=1,
        description="the K = 60 tightened flow model rebuilt through Pyomo and loaded into its HiGHS interface",
    ),
    BenchSpec(
        "check.route.k1000",
        "check",
        1000,
        rounds=10,
        repeat=20,
        warmup_rounds=1,
        description="the independent checker on one route over 1000 sensors (trips of 7), 20 times a run",
    ),
    BenchSpec(
        "sca.generated-pass.clarabel",
        "sca",
        5,
        solver="clarabel",
        packages=("cvxpy", "clarabel"),
        description="one SCA pass (middle sensor of trip 1-2-3 of generate(5)), Clarabel",
    ),
    BenchSpec(
        "sca.reference-pass.clarabel",
        "sca",
        solver="clarabel",
        source="reference",
        packages=("cvxpy", "clarabel"),
        description="the authors' SCA reference pass, Clarabel",
    ),
)

SPEC_BY_NAME: dict[str, BenchSpec] = {s.name: s for s in SPECS}

#: deliberately slower routes, under the names of the specs they replace (to show the gates trip)
SLOWER: dict[str, BenchSpec] = {
    "solve.flow-strong.highs.k9": dataclasses.replace(
        SPEC_BY_NAME["solve.flow-strong.highs.k9"],
        formulation="flow",
        description="SLOWER VARIANT: the looser flow MILP in place of flow-strong",
    ),
    "solve.benders-bc-strong.scip.k10": dataclasses.replace(
        SPEC_BY_NAME["solve.benders-bc-strong.scip.k10"],
        formulation_options=(("sec", False),),
        description="SLOWER VARIANT: branch-and-cut Benders with the subtour-elimination cuts turned off",
    ),
}


def spec_names() -> list[str]:
    return [s.name for s in SPECS]


def package_versions(names: tuple[str, ...]) -> dict[str, str | None]:
    return versions_of(names)


ALL_PACKAGES = ("numpy", "scipy", "highspy", "pyscipopt", "pyomo", "cvxpy", "clarabel", "pytest-benchmark")


# -- inputs (cached: built once per process, outside every timing) ----------------------------------


@cache
def instance_for(sensors: int, seed: int) -> Instance:
    from uavbench.instances.generate import generate

    return generate(sensors, seed=seed)


def reference_dir() -> Path:
    return Path(os.environ.get(REFERENCE_ENV, str(DEFAULT_REFERENCE)))


@cache
def _reference_spec() -> PassSpec:
    from uavbench.reference_case import load_reference_case

    root = reference_dir()
    if not root.is_dir():
        raise SpecUnavailable(f"the authors' reference .mat files are not in {root} (set {REFERENCE_ENV})")
    return load_reference_case(root).spec


@cache
def _generated_pass(sensors: int, seed: int) -> PassSpec:
    from uavbench.formulations.refinement.route import pass_specs

    layout = instance_for(sensors, seed).layout
    assert layout is not None
    return pass_specs(layout, [[1, 2, 3]], WEIGHTS[0], WEIGHTS[1])[1][1]


def _weights(spec: BenchSpec) -> Weights:
    return Weights(*spec.objective)


def _formulation(spec: BenchSpec) -> Any:
    from uavbench.formulations import get_formulation

    assert spec.formulation is not None
    registered = get_formulation(spec.formulation)
    if not spec.formulation_options:
        return registered
    return type(registered)(**dict(spec.formulation_options))


# -- runners: each returns a zero-argument callable (what is timed) and reads its Measurement ---------


def _available(solver: str) -> Any:
    from uavbench.formulations.solvers import get_solver

    adapter = get_solver(solver)
    probe = adapter.probe()
    if not probe.available:
        raise SpecUnavailable(f"solver {solver} is not available: {probe.reason}")
    return adapter


def _int(value: object) -> int | None:
    return int(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else None


def _prepare_solve(spec: BenchSpec) -> Callable[[], Measurement]:
    from uavbench.formulations.solvers import SolveOptions
    from uavbench.solve import solve_with_weights

    instance = instance_for(spec.sensors, spec.seed)
    weights = _weights(spec)
    adapter = _available(spec.solver) if spec.solver else None
    options = SolveOptions(time_limit_s=TIME_LIMIT_S, threads=THREADS, subproblem_solver=spec.subproblem_solver)

    def run() -> Measurement:
        result = solve_with_weights(instance, _formulation(spec), adapter, weights, options)
        extra = result.extra
        counts: dict[str, int] = {}
        if result.nodes is not None:
            counts["nodes"] = int(result.nodes)
        for key in (
            "simplex_iterations",
            "num_iterations",
            "separations",
            "optimality_cuts",
            "feasibility_cuts",
            "sec_cuts",
            "lazy_rows_added",
            "separator_calls",
            "incumbents_rejected",
        ):
            value = _int(extra.get(key))
            if value is not None:
                counts[key] = value
        values: dict[str, float] = {}
        if result.objective is not None:
            values["objective"] = float(result.objective)
        return Measurement(result.status, counts, values)

    return run


def _prepare_build(spec: BenchSpec) -> Callable[[], Measurement]:
    instance = instance_for(spec.sensors, spec.seed)
    weights = _weights(spec)
    formulation = _formulation(spec)

    def run() -> Measurement:
        model = formulation.build(instance, weights).model
        return Measurement(
            "built",
            {
                "variables": model.num_vars,
                "integer_variables": model.num_integer,
                "rows": model.num_rows,
                "nonzeros": int(model.matrix.nnz),
            },
            {},
        )

    return run


def _prepare_build_pyomo(spec: BenchSpec) -> Callable[[], Measurement]:
    """What ``PyomoHighsAdapter`` times as its build: the ConcreteModel, then the translation into
    Pyomo's persistent HiGHS interface (columns in the model's order); nothing is solved."""
    _available("pyomo-highs")
    import pyomo.core.expr as expr_mod
    import pyomo.environ as pyo
    from pyomo.contrib.solver.solvers.highs import Highs

    from uavbench.formulations.solvers.pyomo_highs import _pyomo_model, _translate

    model = _formulation(spec).build(instance_for(spec.sensors, spec.seed), _weights(spec)).model

    def run() -> Measurement:
        pm, empty = _pyomo_model(pyo, expr_mod, model)
        opt = Highs()
        _translate(opt, pm)
        counts = {"pyomo_variables": len(pm.x), "pyomo_constraints": len(pm.rows), "empty_rows": len(empty)}
        solver_model = getattr(opt, "_solver_model", None)
        if solver_model is not None:
            counts["highs_columns"] = int(solver_model.getNumCol())
            counts["highs_rows"] = int(solver_model.getNumRow())
            counts["highs_nonzeros"] = int(solver_model.getNumNz())
        return Measurement("built", counts, {})

    return run


def check_route(sensors: int) -> list[list[int]]:
    """Trips of seven consecutive sensors, in id order."""
    return [list(range(first, min(first + 7, sensors + 1))) for first in range(1, sensors + 1, 7)]


def _prepare_check(spec: BenchSpec) -> Callable[[], Measurement]:
    from uavbench.instances.evaluation import evaluate

    instance = instance_for(spec.sensors, spec.seed)
    trips = check_route(spec.sensors)

    def run() -> Measurement:
        for _ in range(spec.repeat - 1):
            evaluate(instance, trips)
        ev = evaluate(instance, trips)
        return Measurement(
            "checked",
            {"trips": len(ev.trips), "sensors": len(ev.sensor_aoi_s)},
            {"energy_j": ev.energy_j, "aoi_sum_s": ev.aoi_sum_s},
        )

    return run


def _prepare_sca(spec: BenchSpec) -> Callable[[], Measurement]:
    from uavbench.formulations.refinement.conic import conic_solver_info
    from uavbench.formulations.refinement.loop import refine_pass

    solver = spec.solver
    assert solver is not None
    info = conic_solver_info(solver)
    if not info.available:
        raise SpecUnavailable(f"conic solver {solver} is not available: {info.reason}")
    pass_spec = _reference_spec() if spec.source == "reference" else _generated_pass(spec.sensors, spec.seed)

    def run() -> Measurement:
        res = refine_pass(pass_spec, solver, cache=False)
        return Measurement(
            res.status,
            {"sca_iterations": res.iterations, "segments": res.discretisation.segments},
            {"objective": res.objective},
        )

    return run


PREPARERS: dict[str, Callable[[BenchSpec], Callable[[], Measurement]]] = {
    "solve": _prepare_solve,
    "build": _prepare_build,
    "build-pyomo": _prepare_build_pyomo,
    "check": _prepare_check,
    "sca": _prepare_sca,
}


def prepare(spec: BenchSpec) -> Callable[[], Measurement]:
    """Build the spec's inputs (untimed) and return the call to time; raises SpecUnavailable."""
    return PREPARERS[spec.kind](spec)


def measure(spec: BenchSpec) -> Measurement:
    return prepare(spec)()


def resolve(name: str, slower: bool = False) -> BenchSpec:
    """The spec registered under ``name``, or with ``slower`` its deliberately slower variant if any."""
    return SLOWER.get(name, SPEC_BY_NAME[name]) if slower else SPEC_BY_NAME[name]
