"""The parsed benchmark matrix: what a config file (see :mod:`uavbench.matrix.config`) becomes, as
frozen values that the planner expands into cells without making any instance first."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any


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
