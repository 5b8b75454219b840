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
"""

from __future__ import annotations

import glob
import math
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from uavbench.errors import UserError
from uavbench.user_input import check_threads, check_weights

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


@dataclass(frozen=True)
class GeneratorSpec:
    """Arguments of :func:`uavbench.instances.generate.generate` for one instance."""

    sensors: int
    seed: int
    layout: str = "uniform"
    depot: str = "centre"
    speed: str | float = "MR"
    side_m: float = 1000.0
    data_mbit: float | tuple[float, float] = 500.0
    hover_power: str = "table"
    clusters: int = 3

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensors": self.sensors,
            "seed": self.seed,
            "layout": self.layout,
            "depot": self.depot,
            "speed": self.speed,
            "side_m": self.side_m,
            "data_mbit": list(self.data_mbit) if isinstance(self.data_mbit, tuple) else self.data_mbit,
            "hover_power": self.hover_power,
            "clusters": self.clusters,
        }

    def build(self) -> Any:
        from uavbench.instances.generate import generate

        return generate(
            self.sensors,
            seed=self.seed,
            layout=self.layout,
            side_m=self.side_m,
            depot=self.depot,
            speed=self.speed,
            data_mbit=self.data_mbit,
            hover_power_source=self.hover_power,
            clusters=self.clusters,
        )


def sequence_size(values: Sequence[Any]) -> int:
    """len() that also holds for ranges beyond sys.maxsize."""
    if isinstance(values, range) and values.step == 1:
        return max(0, values.stop - values.start)
    if isinstance(values, LambdaRange):
        return values.size
    return len(values)


@dataclass(frozen=True)
class GeneratorGrid:
    """Every combination of an instance set's generator arguments, made on demand (sensors outermost,
    then layout, depot, speed, seed), with its size known without making any."""

    sensors: Sequence[int]
    layouts: tuple[str, ...]
    depots: tuple[str, ...]
    speeds: tuple[str | float, ...]
    seeds: Sequence[int]
    side_m: float = 1000.0
    data_mbit: float | tuple[float, float] = 500.0
    hover_power: str = "table"
    clusters: int = 3

    def per_size(self) -> int:
        """Instances for one value of ``sensors``."""
        return len(self.layouts) * len(self.depots) * len(self.speeds) * sequence_size(self.seeds)

    def size(self) -> int:
        return sequence_size(self.sensors) * self.per_size()

    def __len__(self) -> int:
        return self.size()

    def __bool__(self) -> bool:
        return self.size() > 0

    def __iter__(self) -> Iterator[GeneratorSpec]:
        for k in self.sensors:
            for layout in self.layouts:
                for depot in self.depots:
                    for speed in self.speeds:
                        for seed in self.seeds:
                            yield GeneratorSpec(
                                k,
                                seed,
                                layout,
                                depot,
                                speed,
                                self.side_m,
                                self.data_mbit,
                                self.hover_power,
                                self.clusters,
                            )


@dataclass(frozen=True)
class Routes:
    """Which (formulation, solver) pairs run: an explicit list of routes, or formulations x solvers
    (None meaning every registered formulation / every installed solver)."""

    routes: tuple[tuple[str, str | None], ...] | None = None
    formulations: tuple[str, ...] | None = None
    solvers: tuple[str, ...] | None = None


@dataclass(frozen=True)
class InstanceSet:
    name: str
    generators: GeneratorGrid | tuple[GeneratorSpec, ...] = ()
    files: tuple[str, ...] = ()
    #: overrides of the matrix's objectives and routes for this set's cells (None: the matrix's)
    lambdas: Sequence[float] | None = None
    weights: tuple[tuple[float, float], ...] | None = None
    routes: Routes | None = None


@dataclass(frozen=True)
class SkipRule:
    formulations: tuple[str, ...] = ()
    solvers: tuple[str, ...] = ()
    sets: tuple[str, ...] = ()
    sensors_above: int | None = None
    sensors_below: int | None = None
    lambdas: tuple[float, ...] = ()

    def matches(self, formulation: str, solver: str, set_name: str, num_sensors: int, lam: float | None) -> bool:
        if self.formulations and formulation not in self.formulations:
            return False
        if self.solvers and solver not in self.solvers:
            return False
        if self.sets and set_name not in self.sets:
            return False
        if self.sensors_above is not None and not num_sensors > self.sensors_above:
            return False
        if self.sensors_below is not None and not num_sensors < self.sensors_below:
            return False
        if self.lambdas and (lam is None or not any(abs(lam - v) < 1e-12 for v in self.lambdas)):
            return False
        return True


@dataclass(frozen=True)
class RefineSpec:
    """SCA refinement (problem P9) of the trips of a base route, one cell per conic solver."""

    route: str = "dp"
    route_solver: str | None = None
    solvers: tuple[str, ...] = ("clarabel",)
    lambdas: Sequence[float] | None = None
    weights: tuple[tuple[float, float], ...] | None = None
    time_limit_s: float | None = None
    sets: tuple[str, ...] | None = None  # only these instance sets (None: all)


@dataclass(frozen=True)
class FrontSpec:
    """Front cells: each method on each instance of the sets, with one time limit for the front."""

    methods: tuple[str, ...]
    route: str | None = None  # formulation (weighted-sum, epsilon, pareto-dp); None: the method's default
    solver: str | None = None
    time_limit_s: float = 600.0
    sets: tuple[str, ...] | None = None
    lambda_step: float = 0.01


@dataclass(frozen=True)
class MatrixConfig:
    name: str
    source: str  # path of the file, or "embedded:NAME"
    text: str  # the TOML as read, stored with the run
    instance_sets: tuple[InstanceSet, ...]
    formulations: tuple[str, ...] | None  # None: every registered one
    solvers: tuple[str, ...] | None  # None: every installed one
    routes: tuple[tuple[str, str | None], ...] | None = None  # explicit routes instead of the cross product
    lambdas: Sequence[float] = ()
    weights: tuple[tuple[float, float], ...] = ()
    time_limit_s: float = 60.0
    grace_s: float = 10.0
    memory_mb: int = 4096
    threads: int = 1
    repeats: int = 1
    normalisation_solver: str = "highs"
    normalisation_time_limit_s: float = 300.0
    #: "exact" (dp, or branch-and-cut at larger K) or "approx" (heuristic energy end, flagged)
    normalisation_method: str = "exact"
    check_rtol: float = 1e-6
    description: str = ""
    skip: tuple[SkipRule, ...] = ()
    refine: RefineSpec | None = None
    extra_solvers: dict[str, str] = field(default_factory=dict)
    jobs: int | None = None
    fronts: tuple[FrontSpec, ...] = ()

    def routes_of(self, iset: InstanceSet) -> Routes:
        return iset.routes or Routes(self.routes, self.formulations, self.solvers)

    def objectives_of(self, iset: InstanceSet) -> tuple[Sequence[float], tuple[tuple[float, float], ...]]:
        if iset.lambdas is None and iset.weights is None:
            return self.lambdas, self.weights
        return iset.lambdas or (), iset.weights or ()

    def skipped(self, formulation: str, solver: str, set_name: str, num_sensors: int, lam: float | None) -> bool:
        return any(rule.matches(formulation, solver, set_name, num_sensors, lam) for rule in self.skip)


# --------------------------------------------------------------------------- parsing helpers


def _fail(where: str, message: str) -> UserError:
    return UserError(f"{where}: {message}")


def _check_keys(where: str, table: dict[str, Any], allowed: set[str]) -> None:
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise _fail(where, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(allowed))})")


def _number(where: str, key: str, value: Any, *, positive: bool = False, integer: bool = False) -> Any:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(where, f"'{key}' must be a number, got {value!r}")
    if integer and not (isinstance(value, int) or float(value).is_integer()):
        raise _fail(where, f"'{key}' must be a whole number, got {value!r}")
    if not math.isfinite(value):
        raise _fail(where, f"'{key}' must be finite, got {value!r}")
    if positive and not value > 0:
        raise _fail(where, f"'{key}' must be positive, got {value!r}")
    return int(value) if integer else float(value)


def _threads(where: str, value: Any) -> int:
    threads = _number(where, "threads", value, positive=True, integer=True)
    try:
        return check_threads(threads, "'threads'")
    except UserError as exc:
        raise _fail(where, str(exc)) from None


def _as_list(value: Any) -> list[Any]:
    return list(value) if isinstance(value, list) else [value]


def _int_range(where: str, key: str, value: Any) -> Sequence[int]:
    """A whole number, a list of them, "A..B" (inclusive), or {start = A, stop = B} (inclusive); a
    range stays a lazy ``range`` (a million seeds cost nothing until the matrix is planned)."""
    if isinstance(value, str):
        parts = value.split("..")
        if len(parts) != 2:
            raise _fail(where, f"'{key}' as text must look like 'A..B', got {value!r}")
        try:
            low, high = int(parts[0]), int(parts[1])
        except ValueError:
            raise _fail(where, f"'{key}' as text must look like 'A..B', got {value!r}") from None
        if high < low:
            raise _fail(where, f"'{key}' range {value!r} is empty")
        return range(low, high + 1)
    if isinstance(value, dict):
        _check_keys(f"{where} '{key}'", value, {"start", "stop"})
        if "start" not in value or "stop" not in value:
            raise _fail(where, f"'{key}' as a table needs 'start' and 'stop'")
        low = _number(where, key, value["start"], integer=True)
        high = _number(where, key, value["stop"], integer=True)
        if high < low:
            raise _fail(where, f"'{key}' range is empty")
        return range(low, high + 1)
    return [_number(where, key, v, integer=True) for v in _as_list(value)]


class LambdaRange(Sequence[float]):
    """{start, stop, step} lambdas (stop included), each rounded to 12 decimals, computed on demand:
    a range of a billion values costs nothing until cells are planned (and the cell cap refuses it)."""

    def __init__(self, start: float, step: float, count: int) -> None:
        self.start, self.step, self.size = start, step, count

    def __len__(self) -> int:
        return self.size

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(self.size)))
        if index < 0:
            index += self.size
        if not 0 <= index < self.size:
            raise IndexError("lambda index out of range")
        return round(self.start + index * self.step, 12)

    def __iter__(self) -> Iterator[float]:
        start, step = self.start, self.step
        return (round(start + i * step, 12) for i in range(self.size))

    def __eq__(self, other: object) -> bool:
        if isinstance(other, LambdaRange):
            return (self.start, self.step, self.size) == (other.start, other.step, other.size)
        return isinstance(other, tuple) and len(other) == self.size and tuple(self) == other

    def __hash__(self) -> int:
        return hash((self.start, self.step, self.size))

    def indices_near(self, value: float, tol: float = 1e-12) -> set[int]:
        """The indices whose lambda lies within ``tol`` of ``value`` (at most a few)."""
        centre = round((value - self.start) / self.step)
        return {i for i in range(centre - 1, centre + 2) if 0 <= i < self.size and abs(self[i] - value) < tol}

    def __repr__(self) -> str:
        return f"LambdaRange(start={self.start}, step={self.step}, count={self.size})"


#: a {start, stop, step} range of more lambdas than this stays lazy (a LambdaRange)
LAZY_LAMBDAS = 10_000
#: the finest lambda step (lambdas are kept to 12 decimals: finer steps would repeat values)
MIN_LAMBDA_STEP = 1e-11


def _lambdas(where: str, value: Any, lazy: bool = True) -> Sequence[float]:
    """A list of numbers in [0, 1], or {start, stop, step} (stop included)."""
    if isinstance(value, dict):
        _check_keys(f"{where} 'lambdas'", value, {"start", "stop", "step"})
        try:
            start, stop, step = (float(value[k]) for k in ("start", "stop", "step"))
        except (KeyError, TypeError, ValueError):
            raise _fail(where, "'lambdas' as a table needs numbers 'start', 'stop' and 'step'") from None
        if not step > 0 or stop < start:
            raise _fail(where, "'lambdas' needs step > 0 and stop >= start")
        if not all(math.isfinite(v) for v in (start, stop, step)):
            raise _fail(where, "'lambdas' start, stop and step must be finite")
        if step < MIN_LAMBDA_STEP and stop > start:
            raise _fail(where, f"'lambdas' step must be at least {MIN_LAMBDA_STEP:g} (lambdas keep 12 decimals)")
        ratio = (stop - start) / step
        count = int(math.floor(ratio + 1e-9 * max(1.0, ratio))) + 1  # relative slack: stop stays in
        if count > LAZY_LAMBDAS:
            if not lazy:
                raise _fail(where, f"'lambdas' here may hold at most {LAZY_LAMBDAS} values, got {count}")
            values_range = LambdaRange(start, step, count)
            for v in (values_range[0], values_range[-1]):
                if not 0.0 <= v <= 1.0:
                    raise _fail(where, f"every lambda must lie in [0, 1], got {v}")
            return values_range
        values = [round(start + i * step, 12) for i in range(count)]
    else:
        values = [_number(where, "lambdas", v) for v in _as_list(value)]
    if not values:
        raise _fail(where, "'lambdas' is empty: give at least one lambda in [0, 1] (or leave the key out)")
    for v in values:
        if not 0.0 <= v <= 1.0:
            raise _fail(where, f"every lambda must lie in [0, 1], got {v}")
    return tuple(dict.fromkeys(values))


def _weights(where: str, value: Any) -> tuple[tuple[float, float], ...]:
    out = []
    pairs = _as_list(value)
    if not pairs:
        raise _fail(where, "'weights' is empty: give at least one [a, b] pair (or leave the key out)")
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2:
            raise _fail(where, f"'weights' entries must be [a, b] pairs, got {pair!r}")
        a, b = (_number(where, "weights", v) for v in pair)
        try:
            check_weights(a, b, "'weights'")
        except UserError as exc:
            raise _fail(where, str(exc)) from None
        out.append((a, b))
    return tuple(dict.fromkeys(out))


def _names(where: str, key: str, value: Any) -> tuple[str, ...] | None:
    if value == "*":
        return None
    names = _as_list(value)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise _fail(where, f"'{key}' must be \"*\" or a list of names, got {value!r}")
    return tuple(dict.fromkeys(names))


def _strings(where: str, key: str, value: Any) -> tuple[str, ...]:
    names = _as_list(value)
    if not all(isinstance(n, str) for n in names):
        raise _fail(where, f"'{key}' must be a name or a list of names, got {value!r}")
    return tuple(names)


def _route_list(where: str, value: Any) -> tuple[tuple[str, str | None], ...]:
    """["dp", "flow-strong/highs", ...]: a formulation alone (it needs no solver, or with every
    solver of the matrix) or formulation/solver."""
    out = []
    for item in _as_list(value):
        if not isinstance(item, str) or not item or item.count("/") > 1:
            raise _fail(where, f'\'routes\' entries look like "dp" or "flow-strong/highs", got {item!r}')
        form, _, solver = item.partition("/")
        out.append((form, solver or None))
    return tuple(dict.fromkeys(out))


def _routes(where: str, raw: dict[str, Any]) -> Routes | None:
    if "routes" in raw and ("formulations" in raw or "solvers" in raw):
        raise _fail(where, "give either 'routes' or 'formulations'/'solvers', not both")
    if "routes" in raw:
        return Routes(routes=_route_list(where, raw["routes"]))
    if "formulations" in raw or "solvers" in raw:
        return Routes(
            formulations=_names(where, "formulations", raw.get("formulations", "*")),
            solvers=_names(where, "solvers", raw.get("solvers", "*")),
        )
    return None


def _overrides(where: str, raw: dict[str, Any]) -> dict[str, Any]:
    return {
        "lambdas": _lambdas(where, raw["lambdas"]) if "lambdas" in raw else None,
        "weights": _weights(where, raw["weights"]) if "weights" in raw else None,
        "routes": _routes(where, raw),
    }


def _speed(where: str, value: Any) -> str | float:
    if isinstance(value, str):
        return value
    return _number(where, "speed", value, positive=True)


def _data(where: str, value: Any) -> float | tuple[float, float]:
    if isinstance(value, list):
        if len(value) != 2:
            raise _fail(where, f"'data_mbit' as a range must be [low, high], got {value!r}")
        low, high = (_number(where, "data_mbit", v) for v in value)
        return (low, high)
    return _number(where, "data_mbit", value)


def _instance_set(index: int, raw: Any, base: Path) -> InstanceSet:
    where = f"[[instances]] #{index + 1}"
    if not isinstance(raw, dict):
        raise _fail(where, "must be a table")
    name = raw.get("name")
    if not isinstance(name, str) or not name:
        raise _fail(where, "needs a 'name'")
    where = f"instance set {name!r}"
    if "files" in raw:
        _check_keys(where, raw, FILE_KEYS)
        files: list[str] = []
        for pattern in _strings(where, "files", raw["files"]):
            full = pattern if Path(pattern).is_absolute() else str(base / pattern)
            matched = sorted(glob.glob(full)) if glob.has_magic(full) else [full]
            if not matched:
                raise _fail(where, f"no file matches {pattern!r}")
            for path in matched:
                if not Path(path).is_file():
                    raise _fail(where, f"instance file {pattern!r} not found")
                files.append(str(Path(path).resolve()))
        return InstanceSet(name, files=tuple(dict.fromkeys(files)), **_overrides(where, raw))
    _check_keys(where, raw, GENERATOR_KEYS)
    if "sensors" not in raw:
        raise _fail(where, "needs 'sensors' (or 'files')")
    sensors = _int_range(where, "sensors", raw["sensors"])
    if any(k < 1 for k in sensors):
        raise _fail(where, "'sensors' must be >= 1")
    seeds = _int_range(where, "seeds", raw.get("seeds", [0]))
    if not seeds:
        raise _fail(where, "'seeds' is empty")
    if any(seed < 0 for seed in seeds):
        raise _fail(where, f"'seeds' must be whole numbers >= 0, got {min(seeds)}")
    layouts = _strings(where, "layout", raw.get("layout", "uniform"))
    depots = _strings(where, "depot", raw.get("depot", "centre"))
    speeds = [_speed(where, s) for s in _as_list(raw.get("speed", "MR"))]
    side = _number(where, "side_m", raw.get("side_m", 1000.0), positive=True)
    data = _data(where, raw.get("data_mbit", 500.0))
    hover = raw.get("hover_power", "table")
    if hover not in ("table", "model"):
        raise _fail(where, f"'hover_power' must be 'table' or 'model', got {hover!r}")
    clusters = _number(where, "clusters", raw.get("clusters", 3), positive=True, integer=True)
    gens = GeneratorGrid(_frozen(sensors), layouts, depots, tuple(speeds), _frozen(seeds), side, data, hover, clusters)
    return InstanceSet(name, generators=gens, **_overrides(where, raw))


def _frozen(values: Sequence[int]) -> Sequence[int]:
    return values if isinstance(values, range) else tuple(values)


def _skip(index: int, raw: Any) -> SkipRule:
    where = f"[[skip]] #{index + 1}"
    if not isinstance(raw, dict):
        raise _fail(where, "must be a table")
    _check_keys(where, raw, SKIP_KEYS)
    above = raw.get("sensors_above")
    below = raw.get("sensors_below")
    return SkipRule(
        formulations=_strings(where, "formulation", raw["formulation"]) if "formulation" in raw else (),
        solvers=_strings(where, "solver", raw["solver"]) if "solver" in raw else (),
        sets=_strings(where, "set", raw["set"]) if "set" in raw else (),
        sensors_above=None if above is None else _number(where, "sensors_above", above, integer=True),
        sensors_below=None if below is None else _number(where, "sensors_below", below, integer=True),
        lambdas=tuple(_lambdas(where, raw["lambda"], lazy=False)) if "lambda" in raw else (),
    )


def _refine(raw: Any) -> RefineSpec:
    where = "[refine]"
    if not isinstance(raw, dict):
        raise _fail(where, "must be a table")
    _check_keys(where, raw, REFINE_KEYS)
    route = raw.get("route", "dp")
    if not isinstance(route, str) or not route:
        raise _fail(where, '\'route\' must name a formulation, e.g. "dp" or "flow-strong/highs"')
    form, _, solver = route.partition("/")
    solvers = _strings(where, "solvers", raw.get("solvers", raw.get("solver", "clarabel")))
    limit = raw.get("time_limit_s")
    return RefineSpec(
        route=form,
        route_solver=solver or None,
        solvers=tuple(s.lower() for s in solvers),
        lambdas=_lambdas(where, raw["lambdas"]) if "lambdas" in raw else None,
        weights=_weights(where, raw["weights"]) if "weights" in raw else None,
        time_limit_s=None if limit is None else _number(where, "time_limit_s", limit, positive=True),
        sets=_strings(where, "sets", raw["sets"]) if "sets" in raw else None,
    )


def _front(index: int, raw: Any) -> FrontSpec:
    where = f"[[fronts]] #{index + 1}"
    if not isinstance(raw, dict):
        raise _fail(where, "must be a table")
    _check_keys(where, raw, FRONT_KEYS)
    methods = _strings(where, "methods", raw.get("methods", raw.get("method", "exact")))
    for m in methods:
        if m not in FRONT_METHODS:
            raise _fail(where, f"unknown front method {m!r} (known: {', '.join(FRONT_METHODS)})")
    route = raw.get("route")
    if route is not None and (not isinstance(route, str) or route.count("/") > 1):
        raise _fail(where, f'\'route\' looks like "dp", "position/highs" or "/highs", got {route!r}')
    form, _, solver = (route or "").partition("/")
    step = _number(where, "lambda_step", raw.get("lambda_step", 0.01), positive=True)
    return FrontSpec(
        methods=tuple(dict.fromkeys(methods)),
        route=form or None,
        solver=solver or None,
        time_limit_s=_number(where, "time_limit_s", raw.get("time_limit_s", 600.0), positive=True),
        sets=_strings(where, "sets", raw["sets"]) if "sets" in raw else None,
        lambda_step=step,
    )


def parse_config(text: str, source: str, base: Path) -> MatrixConfig:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source} is not valid TOML: {exc}") from None
    where = source
    _check_keys(where, raw, TOP_KEYS)
    name = raw.get("name", Path(source).stem)
    sets_raw = raw.get("instances")
    if not isinstance(sets_raw, list) or not sets_raw:
        raise _fail(where, "needs at least one [[instances]] table")
    sets = tuple(_instance_set(i, s, base) for i, s in enumerate(sets_raw))
    names = [s.name for s in sets]
    if len(set(names)) != len(names):
        raise _fail(where, "instance set names must be unique")
    lambdas = _lambdas(where, raw["lambdas"]) if "lambdas" in raw else ()
    weights = _weights(where, raw["weights"]) if "weights" in raw else ()
    if not lambdas and not weights:
        lambdas = (0.5,)
    top_routes = _routes(where, raw)
    extra = raw.get("extra_solvers", {})
    if not isinstance(extra, dict) or not all(isinstance(v, str) and ":" in v for v in extra.values()):
        raise _fail(where, '[extra_solvers] maps names to "module:Class" or "file.py:Class"')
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
        time_limit_s=_number(where, "time_limit_s", raw.get("time_limit_s", 60.0), positive=True),
        grace_s=_number(where, "grace_s", raw.get("grace_s", 10.0), positive=True),
        memory_mb=_number(where, "memory_mb", raw.get("memory_mb", 4096), positive=True, integer=True),
        threads=_threads(where, raw.get("threads", 1)),
        repeats=_number(where, "repeats", raw.get("repeats", 1), positive=True, integer=True),
        normalisation_solver=str(raw.get("normalisation_solver", "highs")),
        normalisation_time_limit_s=_number(
            where, "normalisation_time_limit_s", raw.get("normalisation_time_limit_s", 300.0), positive=True
        ),
        normalisation_method=_normalisation_method(where, raw.get("normalisation_method", "exact")),
        check_rtol=_number(where, "check_rtol", raw.get("check_rtol", 1e-6), positive=True),
        description=str(raw.get("description", "")),
        skip=tuple(_skip(i, s) for i, s in enumerate(_as_list(raw.get("skip", [])))),
        refine=_refine(raw["refine"]) if "refine" in raw else None,
        extra_solvers=dict(extra),
        jobs=None if jobs is None else _number(where, "jobs", jobs, positive=True, integer=True),
        fronts=tuple(_front(i, f) for i, f in enumerate(_as_list(raw.get("fronts", [])))),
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
