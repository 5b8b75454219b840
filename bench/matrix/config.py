"""The benchmark matrix as a declarative TOML file, and its expansion into instances.

A matrix names instance sets, formulations, solvers, objectives (lambdas and/or raw weights),
limits and repeats; every combination is one *cell* (one solve). Example::

    name = "example"
    time_limit_s = 30         # the solver's own limit
    grace_s = 10              # hard wall-clock kill this much later
    memory_mb = 4096          # address-space cap of each cell's process
    threads = 1               # 1 up to the cores of this machine
    repeats = 1
    lambdas = [0.0, 0.5, 1.0]               # or {start = 0, stop = 1, step = 0.01}; not empty
    weights = [[1.0, 30.0]]                 # raw a * energy + b * sum of AoI, each in [0, 1e6] (optional)
    formulations = "*"                      # every registered formulation, or a list
    solvers = "*"                           # every installed solver, or a list
    # routes = ["dp", "flow-strong/highs"]  # or exactly these routes instead of the cross product

    [[instances]]
    name = "uniform"
    sensors = [6, 8]
    seeds = "1..3"                          # or a list; whole numbers >= 0
    layout = "uniform"                      # or a list; also depot, speed, side_m, data_mbit, ...
    # lambdas, weights, routes, formulations and solvers may be set per set too

    [[instances]]
    name = "mine"
    files = ["k10.json", "cases/*.json"]    # relative to this file

    [[skip]]                                # leave combinations out of the matrix
    formulation = "hamiltonian"
    sensors_above = 7

    [refine]                                # SCA trajectory refinement of a base route
    route = "dp"
    solvers = ["clarabel"]
    lambdas = [0.5]                         # default: each set's objectives
    sets = ["uniform"]                      # default: every set

    [[fronts]]                              # Pareto fronts as results (one cell per instance)
    methods = ["exact", "certified", "weighted-sum"]
    route = "dp"                            # weighted-sum/epsilon: formulation[/solver]; exact: /solver
    time_limit_s = 600                      # the whole front's budget
    sets = ["uniform"]                      # default: every set

    [extra_solvers]                         # more adapters by "module:Class" or "file.py:Class"
    mine = "mypackage.adapters:MyAdapter"

Formulations that need no solver (the dynamic programs, the star) run once per objective with the
solver ``none``; the others are crossed with every listed solver.

This module reads the tables of a file; what they become is in :mod:`uavbench.matrix.config_model`
(importable from here too), how each value is checked in :mod:`uavbench.matrix.config_values`.
"""

from __future__ import annotations

import glob
import sys
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from uavbench.errors import UserError
from uavbench.matrix.config_model import (
    FrontSpec,
    GeneratorGrid,
    GeneratorSpec,
    InstanceSet,
    LambdaRange,
    MatrixConfig,
    RefineSpec,
    Routes,
    SkipRule,
    sequence_size,
)
from uavbench.matrix.config_values import (
    LAZY_LAMBDAS,
    MIN_LAMBDA_STEP,
    as_list,
    check_keys,
    checked_number,
    checked_threads,
    config_error,
    int_range,
    lambda_values,
    names_or_all,
    route_list,
    string_list,
    weight_pairs,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

#: configurations shipped with the package (bench/NAME.toml)
EMBEDDED = ("default", "smoke", "paper")


def _normalisation_method(where: str, value: object) -> str:
    if value not in ("exact", "approx"):
        raise UserError(f"{where}: normalisation_method must be 'exact' or 'approx', not {value!r}")
    return str(value)


TOP_KEYS = {
    "name",
    "description",
    "time_limit_s",
    "grace_s",
    "memory_mb",
    "threads",
    "repeats",
    "lambdas",
    "weights",
    "formulations",
    "solvers",
    "normalisation_solver",
    "normalisation_time_limit_s",
    "normalisation_method",
    "check_rtol",
    "instances",
    "skip",
    "refine",
    "extra_solvers",
    "jobs",
    "routes",
    "fronts",
}
#: what an instance set may override for its own cells
SET_OVERRIDES = {"lambdas", "weights", "routes", "formulations", "solvers"}
GENERATOR_KEYS = {
    "name",
    "sensors",
    "seeds",
    "layout",
    "depot",
    "speed",
    "side_m",
    "data_mbit",
    "hover_power",
    "clusters",
} | SET_OVERRIDES
FILE_KEYS = {"name", "files"} | SET_OVERRIDES
SKIP_KEYS = {"formulation", "solver", "set", "sensors_above", "sensors_below", "lambda"}
REFINE_KEYS = {"route", "solver", "solvers", "lambdas", "weights", "time_limit_s", "sets"}
FRONT_KEYS = {"methods", "method", "route", "time_limit_s", "sets", "lambda_step"}
FRONT_METHODS = ("weighted-sum", "epsilon", "pareto-dp", "exact", "certified")


def _routes(where: str, raw: dict[str, Any]) -> Routes | None:
    if "routes" in raw and ("formulations" in raw or "solvers" in raw):
        raise config_error(where, "give either 'routes' or 'formulations'/'solvers', not both")
    if "routes" in raw:
        return Routes(routes=route_list(where, raw["routes"]))
    if "formulations" in raw or "solvers" in raw:
        return Routes(
            formulations=names_or_all(where, "formulations", raw.get("formulations", "*")),
            solvers=names_or_all(where, "solvers", raw.get("solvers", "*")),
        )
    return None


def _overrides(where: str, raw: dict[str, Any]) -> dict[str, Any]:
    return {
        "lambdas": lambda_values(where, raw["lambdas"]) if "lambdas" in raw else None,
        "weights": weight_pairs(where, raw["weights"]) if "weights" in raw else None,
        "routes": _routes(where, raw),
    }


def _speed(where: str, value: Any) -> str | float:
    if isinstance(value, str):
        return value
    return checked_number(where, "speed", value, positive=True)


def _data(where: str, value: Any) -> float | tuple[float, float]:
    if isinstance(value, list):
        if len(value) != 2:
            raise config_error(where, f"'data_mbit' as a range must be [low, high], got {value!r}")
        low, high = (checked_number(where, "data_mbit", v) for v in value)
        return (low, high)
    return checked_number(where, "data_mbit", value)


def _instance_set(index: int, raw: Any, base: Path) -> InstanceSet:
    where = f"[[instances]] #{index + 1}"
    if not isinstance(raw, dict):
        raise config_error(where, "must be a table")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise config_error(where, "needs a 'name'")
    where = f"instance set {name!r}"
    if "files" in raw:
        check_keys(where, raw, FILE_KEYS)
        files: list[str] = []
        for pattern in string_list(where, "files", raw["files"]):
            full = pattern if Path(pattern).is_absolute() else str(base / pattern)
            matched = sorted(glob.glob(full)) if glob.has_magic(full) else [full]
            if not matched:
                raise config_error(where, f"no file matches {pattern!r}")
            for path in matched:
                if not Path(path).is_file():
                    raise config_error(where, f"instance file {pattern!r} not found")
                files.append(str(Path(path).resolve()))
        return InstanceSet(name, files=tuple(dict.fromkeys(files)), **_overrides(where, raw))
    check_keys(where, raw, GENERATOR_KEYS)
    if "sensors" not in raw:
        raise config_error(where, "needs 'sensors' (or 'files')")
    sensors = int_range(where, "sensors", raw["sensors"])
    if any(k < 1 for k in sensors):
        raise config_error(where, "'sensors' must be >= 1")
    seeds = int_range(where, "seeds", raw.get("seeds", [0]))
    if not seeds:
        raise config_error(where, "'seeds' is empty")
    if any(seed < 0 for seed in seeds):
        raise config_error(where, f"'seeds' must be whole numbers >= 0, got {min(seeds)}")
    layouts = string_list(where, "layout", raw.get("layout", "uniform"))
    depots = string_list(where, "depot", raw.get("depot", "centre"))
    speeds = [_speed(where, s) for s in as_list(raw.get("speed", "MR"))]
    side = checked_number(where, "side_m", raw.get("side_m", 1000.0), positive=True)
    data = _data(where, raw.get("data_mbit", 500.0))
    hover = raw.get("hover_power", "table")
    if hover not in ("table", "model"):
        raise config_error(where, f"'hover_power' must be 'table' or 'model', got {hover!r}")
    clusters = checked_number(where, "clusters", raw.get("clusters", 3), positive=True, integer=True)
    gens = GeneratorGrid(_frozen(sensors), layouts, depots, tuple(speeds), _frozen(seeds), side, data, hover, clusters)
    return InstanceSet(name, generators=gens, **_overrides(where, raw))


def _frozen(values: Sequence[int]) -> Sequence[int]:
    return values if isinstance(values, range) else tuple(values)


def _skip(index: int, raw: Any) -> SkipRule:
    where = f"[[skip]] #{index + 1}"
    if not isinstance(raw, dict):
        raise config_error(where, "must be a table")
    check_keys(where, raw, SKIP_KEYS)
    above = raw.get("sensors_above")
    below = raw.get("sensors_below")
    return SkipRule(
        formulations=string_list(where, "formulation", raw["formulation"]) if "formulation" in raw else (),
        solvers=string_list(where, "solver", raw["solver"]) if "solver" in raw else (),
        sets=string_list(where, "set", raw["set"]) if "set" in raw else (),
        sensors_above=None if above is None else checked_number(where, "sensors_above", above, integer=True),
        sensors_below=None if below is None else checked_number(where, "sensors_below", below, integer=True),
        lambdas=tuple(lambda_values(where, raw["lambda"], lazy=False)) if "lambda" in raw else (),
    )


def _refine(raw: Any) -> RefineSpec:
    where = "[refine]"
    if not isinstance(raw, dict):
        raise config_error(where, "must be a table")
    check_keys(where, raw, REFINE_KEYS)
    route = raw.get("route", "dp")
    if not isinstance(route, str) or not route:
        raise config_error(where, '\'route\' must name a formulation, e.g. "dp" or "flow-strong/highs"')
    form, _, solver = route.partition("/")
    solvers = string_list(where, "solvers", raw.get("solvers", raw.get("solver", "clarabel")))
    limit = raw.get("time_limit_s")
    return RefineSpec(
        route=form,
        route_solver=solver or None,
        solvers=tuple(s.lower() for s in solvers),
        lambdas=lambda_values(where, raw["lambdas"]) if "lambdas" in raw else None,
        weights=weight_pairs(where, raw["weights"]) if "weights" in raw else None,
        time_limit_s=None if limit is None else checked_number(where, "time_limit_s", limit, positive=True),
        sets=string_list(where, "sets", raw["sets"]) if "sets" in raw else None,
    )


def _front(index: int, raw: Any) -> FrontSpec:
    where = f"[[fronts]] #{index + 1}"
    if not isinstance(raw, dict):
        raise config_error(where, "must be a table")
    check_keys(where, raw, FRONT_KEYS)
    methods = string_list(where, "methods", raw.get("methods", raw.get("method", "exact")))
    for m in methods:
        if m not in FRONT_METHODS:
            raise config_error(where, f"unknown front method {m!r} (known: {', '.join(FRONT_METHODS)})")
    route = raw.get("route")
    if route is not None and (not isinstance(route, str) or route.count("/") > 1):
        raise config_error(where, f'\'route\' looks like "dp", "position/highs" or "/highs", got {route!r}')
    form, _, solver = (route or "").partition("/")
    step = checked_number(where, "lambda_step", raw.get("lambda_step", 0.01), positive=True)
    return FrontSpec(
        methods=tuple(dict.fromkeys(methods)),
        route=form or None,
        solver=solver or None,
        time_limit_s=checked_number(where, "time_limit_s", raw.get("time_limit_s", 600.0), positive=True),
        sets=string_list(where, "sets", raw["sets"]) if "sets" in raw else None,
        lambda_step=step,
    )


def parse_config(text: str, source: str, base: Path) -> MatrixConfig:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source} is not valid TOML: {exc}") from None
    where = source
    check_keys(where, raw, TOP_KEYS)
    name = raw.get("name", Path(source).stem)
    sets_raw = raw.get("instances")
    if not isinstance(sets_raw, list) or not sets_raw:
        raise config_error(where, "needs at least one [[instances]] table")
    sets = tuple(_instance_set(i, s, base) for i, s in enumerate(sets_raw))
    names = [s.name for s in sets]
    if len(set(names)) != len(names):
        raise config_error(where, "instance set names must be unique")
    lambdas = lambda_values(where, raw["lambdas"]) if "lambdas" in raw else ()
    weights = weight_pairs(where, raw["weights"]) if "weights" in raw else ()
    if not lambdas and not weights:
        lambdas = (0.5,)
    top_routes = _routes(where, raw)
    extra = raw.get("extra_solvers", {})
    if not isinstance(extra, dict) or not all(isinstance(v, str) and ":" in v for v in extra.values()):
        raise config_error(where, '[extra_solvers] maps names to "module:Class" or "file.py:Class"')
    extra = {
        k: (
            v
            if not v.split(":")[0].endswith(".py") or Path(v.split(":")[0]).is_absolute()
            else str((base / v.split(":")[0]).resolve()) + ":" + v.split(":", 1)[1]
        )
        for k, v in extra.items()
    }
    jobs = raw.get("jobs")
    return MatrixConfig(
        name=str(name),
        source=source,
        text=text,
        instance_sets=sets,
        formulations=top_routes.formulations if top_routes else None,
        solvers=top_routes.solvers if top_routes else None,
        routes=top_routes.routes if top_routes else None,
        lambdas=lambdas,
        weights=weights,
        time_limit_s=checked_number(where, "time_limit_s", raw.get("time_limit_s", 60.0), positive=True),
        grace_s=checked_number(where, "grace_s", raw.get("grace_s", 10.0), positive=True),
        memory_mb=checked_number(where, "memory_mb", raw.get("memory_mb", 4096), positive=True, integer=True),
        threads=checked_threads(where, raw.get("threads", 1)),
        repeats=checked_number(where, "repeats", raw.get("repeats", 1), positive=True, integer=True),
        normalisation_solver=str(raw.get("normalisation_solver", "highs")),
        normalisation_time_limit_s=checked_number(
            where, "normalisation_time_limit_s", raw.get("normalisation_time_limit_s", 300.0), positive=True
        ),
        normalisation_method=_normalisation_method(where, raw.get("normalisation_method", "exact")),
        check_rtol=checked_number(where, "check_rtol", raw.get("check_rtol", 1e-6), positive=True),
        description=str(raw.get("description", "")),
        skip=tuple(_skip(i, s) for i, s in enumerate(as_list(raw.get("skip", [])))),
        refine=_refine(raw["refine"]) if "refine" in raw else None,
        extra_solvers=dict(extra),
        jobs=None if jobs is None else checked_number(where, "jobs", jobs, positive=True, integer=True),
        fronts=tuple(_front(i, f) for i, f in enumerate(as_list(raw.get("fronts", [])))),
    )


def load_config(name_or_path: str) -> MatrixConfig:
    """A config file, or the name of an embedded one (``default``, ``smoke``, ``paper``)."""
    path = Path(name_or_path)
    if path.is_file():
        try:
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise UserError(f"cannot read config {name_or_path!r}: {exc}") from None
        return parse_config(text, str(path), path.resolve().parent)
    stem = name_or_path[:-5] if name_or_path.endswith(".toml") else name_or_path
    if stem in EMBEDDED and "/" not in name_or_path:
        text = resources.files("uavbench").joinpath(f"{stem}.toml").read_text()
        return parse_config(text, f"embedded:{stem}", Path.cwd())
    raise UserError(f"config {name_or_path!r} not found (a TOML file, or one of: {', '.join(EMBEDDED)})")


__all__ = [
    "EMBEDDED",
    "LAZY_LAMBDAS",
    "MIN_LAMBDA_STEP",
    "FrontSpec",
    "GeneratorGrid",
    "GeneratorSpec",
    "InstanceSet",
    "LambdaRange",
    "MatrixConfig",
    "RefineSpec",
    "Routes",
    "SkipRule",
    "load_config",
    "parse_config",
    "sequence_size",
]
