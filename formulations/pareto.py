"""Energy-AoI Pareto fronts: the paper's weighted-sum sweep and exact methods, as drivers.

A front method calls a single-objective *oracle* repeatedly. The oracle is a MILP formulation with
a solver adapter handed in by the caller (this module never imports a particular solver), the
exact dynamic program, or any direct/decomposition formulation (weighted sum only).

Methods
-------
``weighted-sum``
    The paper's P2 sweep: lambda on a grid in [0, 1] (default step 0.01), each solved to
    optimality; duplicates merged and dominated points dropped. lambda = 0 and 1 make P2
    degenerate (one weight is zero, and ties on the other objective can return a weakly dominated
    point), so there the two exact lexicographic extremes are used, which P2 needs anyway for its
    normalisation. The grid is answered by bisection: when two grid values give the same point,
    so does every lambda between them (the set of lambdas at which a point is optimal is an
    interval, and an interior lambda of it has that point as its unique optimal point), so the
    point set equals that of solving every grid value; ``every_lambda=True`` solves them all.
    A weighted sum finds only supported points, so it never claims ``complete``.
``epsilon``
    The epsilon-constraint method: minimise energy subject to AoI sum <= eps, then minimise AoI
    subject to that energy (lexicographic, so no weakly dominated point slips in); start with
    eps = infinity and tighten to just below the last point's AoI until infeasible. Over a MILP
    formulation the two stages are two solves with cap rows; over the dynamic program each stage
    pair is one exact run of the constrained label program (:mod:`uavbench.formulations.pareto_dp`)
    pruned by the best supported point that satisfies the cap.
``pareto-dp``
    The bi-objective dynamic program: the whole front in one run of Pareto label sets with
    bound-set pruning (dynamic-program formulations only). It is the fastest exact method here.

Every point keeps its witnessing trips, and every point is recomputed by the independent checker
(:func:`uavbench.instances.evaluation.evaluate`); the front reports the checker's values.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from uavbench.formulations import (
    DecompositionFormulation,
    DirectFormulation,
    Formulation,
    FormulationError,
    MilpFormulation,
    get_formulation,
)
from uavbench.formulations.base import BuiltModel
from uavbench.formulations.dp import MAX_SENSORS, DPTimeLimit, solve_dp
from uavbench.formulations.model import Cut
from uavbench.formulations.pareto_dp import TOL, BiobjectiveDP, nondominated_indices
from uavbench.formulations.pareto_front import Front, FrontPoint
from uavbench.formulations.solvers.base import SolveOptions, SolverAdapter, Status
from uavbench.instances.evaluation import SolutionError, Trips, Weights, evaluate, relative_difference
from uavbench.instances.instance import Instance

METHODS = ("weighted-sum", "epsilon", "pareto-dp", "exact", "certified")
DP_FORMULATIONS = {"dp": "multi", "dp-hamiltonian": "single"}
DEFAULT_LAMBDA_STEP = 0.01
#: the epsilon cap is set this far (relative) below the last point's AoI sum, so points closer
#: than this in AoI are one point: above the feasibility tolerances of MILP solvers on the cap row
#: (HiGHS meets a cap 1e-7 below a point's AoI sum by that point itself), far below real gaps
EPS_STEP_RTOL = 1e-6
#: the energy cap of the second lexicographic stage, relative to the first stage's optimum
LEX_CAP_RTOL = 1e-9
CHECK_RTOL = 1e-6
ENERGY = Weights(1.0, 0.0)
AOI = Weights(0.0, 1.0)


class FrontTimeLimit(Exception):
    """The time limit of a front ran out (the driver returns what it has)."""


class FrontSolveError(RuntimeError):
    """A solve inside a front method failed (error status, checker mismatch, no progress)."""


# --------------------------------------------------------------------------------------------
# point bookkeeping


@dataclass
class _Found:
    energy: float
    aoi_sum: float
    trips: Trips
    lambdas: list[float] = field(default_factory=list)


def _checked(instance: Instance, trips: Trips, claimed: tuple[float, float] | None = None) -> _Found:
    """The checker's (energy, AoI sum) of trips; a claimed value it does not reproduce is an error."""
    try:
        ev = evaluate(instance, trips)
    except SolutionError as exc:
        raise FrontSolveError(f"a front point is not a valid route: {exc}") from None
    if claimed is not None:
        for name, mine, theirs in (("energy", ev.energy_j, claimed[0]), ("AoI sum", ev.aoi_sum_s, claimed[1])):
            if relative_difference(mine, theirs) > CHECK_RTOL:
                raise FrontSolveError(f"front point {name}: method claims {theirs:.12g}, checker gives {mine:.12g}")
    return _Found(ev.energy_j, ev.aoi_sum_s, ev.trips)


def _scales(found: Sequence[_Found]) -> tuple[float, float]:
    e = max((abs(f.energy) for f in found), default=1.0)
    a = max((abs(f.aoi_sum) for f in found), default=1.0)
    return TOL * max(e, 1.0), TOL * max(a, 1.0)


def nondominated(found: Sequence[_Found]) -> list[_Found]:
    """Duplicates merged (their lambdas pooled) and dominated points dropped, sorted by energy."""
    if not found:
        return []
    tol_e, tol_a = _scales(found)
    e = np.array([f.energy for f in found])
    a = np.array([f.aoi_sum for f in found])
    keep = nondominated_indices(e, a, tol_e, tol_a)
    kept = [found[i] for i in keep]
    for f in found:  # pool the lambdas of merged duplicates
        for g in kept:
            if g is not f and abs(g.energy - f.energy) <= tol_e and abs(g.aoi_sum - f.aoi_sum) <= tol_a:
                g.lambdas.extend(f.lambdas)
    for g in kept:
        g.lambdas = sorted(set(g.lambdas))
    return kept


# --------------------------------------------------------------------------------------------
# oracles: what a front method asks of a formulation


class _Oracle:
    name = ""
    solver = "none"
    mode = "multi"

    def __init__(self, instance: Instance) -> None:
        self.instance = instance
        self.solves = 0

    def weighted(self, w: Weights, deadline: float | None) -> Trips:
        raise NotImplementedError

    def lexicographic(self, first: str, deadline: float | None) -> Trips:
        raise NotImplementedError

    def constrained(self, eps_aoi_sum: float, deadline: float | None) -> Trips | None:
        """Lexicographic minimum (energy, then AoI) subject to AoI sum <= eps; None if infeasible."""
        raise FormulationError(f"formulation {self.name!r} cannot take an AoI cap (epsilon method)")


def _remaining(deadline: float | None) -> float | None:
    if deadline is None:
        return None
    left = deadline - time.perf_counter()
    if left <= 0:
        raise FrontTimeLimit
    return left


class _MilpOracle(_Oracle):
    def __init__(
        self, instance: Instance, formulation: MilpFormulation, adapter: SolverAdapter, options: SolveOptions
    ) -> None:
        super().__init__(instance)
        self.name = formulation.info.name
        self.solver = adapter.name
        self.mode = formulation.info.mode
        if formulation.info.energy_only:
            raise FormulationError(f"formulation {self.name!r} optimises energy alone: it has no front")
        self.adapter, self.options = adapter, options
        self.built: BuiltModel = formulation.build(instance, Weights(1.0, 1.0))
        if self.built.aoi_coefs is None:
            raise FormulationError(f"formulation {self.name!r} cannot express AoI, so it has no front")
        reason = adapter.can_solve(self.built.model, lazy=self.built.separator is not None)
        if reason is not None:
            raise FormulationError(f"{adapter.name} cannot take {self.name!r}: {reason}")
        self.coefs = {"energy": np.asarray(self.built.energy_coefs), "aoi": np.asarray(self.built.aoi_coefs)}
        self.solve_log: list[dict[str, Any]] = []
        capped = self.built.model.with_rows([self._cap("energy", 1.0), self._cap("aoi", 1.0)])
        reason = adapter.can_solve(capped, lazy=self.built.separator is not None)
        if reason is not None:
            raise FormulationError(
                f"{adapter.name} cannot take the energy/AoI cap rows that front methods add to {self.name!r}: {reason}"
            )

    def _cap(self, which: str, upper: float) -> Cut:
        c = self.coefs[which]
        nz = np.nonzero(c)[0]
        return Cut(tuple(int(i) for i in nz), tuple(float(v) for v in c[nz]), upper=upper, kind=f"{which}_cap")

    def _solve(
        self, objective: np.ndarray, caps: list[Cut], deadline: float | None, start: np.ndarray | None, stage: str
    ) -> tuple[Status, np.ndarray | None, float | None]:
        left = _remaining(deadline)
        limit = left if self.options.time_limit_s is None else min(left or math.inf, self.options.time_limit_s)
        opts = SolveOptions(
            time_limit_s=None if limit in (None, math.inf) else limit,
            threads=self.options.threads,
            mip_rel_gap=self.options.mip_rel_gap,
            mip_abs_gap=self.options.mip_abs_gap,
            verbose=self.options.verbose,
            mip_start=start,
        )
        model = self.built.model.with_rows(caps).with_objective(objective)
        res = self.adapter.solve(model, opts, self.built.separator)
        self.solves += 1
        self.solve_log.append({"stage": stage, "status": res.status.value, "time_s": res.solve_time_s})
        if res.status == Status.TIME_LIMIT:
            raise FrontTimeLimit
        if res.status == Status.INFEASIBLE:
            return res.status, None, None
        if res.status != Status.OPTIMAL or res.x is None:
            raise FrontSolveError(f"{self.solver} ended '{res.status.value}' in a front solve: {res.message}")
        return res.status, np.asarray(res.x), res.objective

    def weighted(self, w: Weights, deadline: float | None) -> Trips:
        obj = w.energy * self.coefs["energy"] + w.aoi_sum * self.coefs["aoi"]
        _, x, _ = self._solve(obj, [], deadline, None, "weighted")
        assert x is not None
        return self.built.decode(x)

    def _lex(self, first: str, caps: list[Cut], deadline: float | None) -> Trips | None:
        second = "aoi" if first == "energy" else "energy"
        status, x1, best = self._solve(self.coefs[first], caps, deadline, None, f"min {first}")
        if x1 is None or best is None:
            return None
        cap = self._cap(first, best * (1 + LEX_CAP_RTOL) + LEX_CAP_RTOL)
        status, x2, _ = self._solve(self.coefs[second], [*caps, cap], deadline, x1, f"min {second}")
        # the first stage's solution satisfies the cap; an 'infeasible' second stage is a
        # numerical failure of the solver, for which the first stage's answer stands
        return self.built.decode(x2 if x2 is not None else x1)

    def lexicographic(self, first: str, deadline: float | None) -> Trips:
        trips = self._lex(first, [], deadline)
        if trips is None:
            raise FrontSolveError(f"{self.solver} calls the {self.name!r} model infeasible")
        return trips

    def constrained(self, eps_aoi_sum: float, deadline: float | None) -> Trips | None:
        return self._lex("energy", [self._cap("aoi", eps_aoi_sum)], deadline)


class _DPOracle(_Oracle):
    """The exact dynamic program; the AoI-capped subproblem by the constrained label program."""

    def __init__(self, instance: Instance, name: str) -> None:
        super().__init__(instance)
        self.name = name
        self.mode = DP_FORMULATIONS[name]
        limit = MAX_SENSORS[self.mode]
        if instance.num_sensors > limit:
            raise FormulationError(
                f"the dynamic program in {self.mode} mode is limited to K <= {limit}; this instance has "
                f"K = {instance.num_sensors}: use a MILP --formulation with a --solver"
            )
        self._labels: BiobjectiveDP | None = None

    def weighted(self, w: Weights, deadline: float | None) -> Trips:
        self.solves += 1
        try:
            return solve_dp(self.instance, w, None, self.mode, time_limit_s=_remaining(deadline))
        except DPTimeLimit:
            raise FrontTimeLimit from None

    def lexicographic(self, first: str, deadline: float | None) -> Trips:
        self.solves += 1
        primary, secondary = (ENERGY, AOI) if first == "energy" else (AOI, ENERGY)
        try:
            return solve_dp(self.instance, primary, secondary, self.mode, time_limit_s=_remaining(deadline))
        except DPTimeLimit:
            raise FrontTimeLimit from None

    def labels(self, deadline: float | None) -> BiobjectiveDP:
        if self._labels is None:
            try:
                self._labels = BiobjectiveDP(self.instance, self.mode, time_limit_s=_remaining(deadline))
            except DPTimeLimit:
                raise FrontTimeLimit from None
        return self._labels

    def constrained(self, eps_aoi_sum: float, deadline: float | None) -> Trips | None:
        dp = self.labels(deadline)
        sup = dp.supported
        feasible = sup[sup[:, 1] <= eps_aoi_sum]
        if len(feasible) == 0:
            # no supported point meets the cap; the AoI-optimal one is supported, so none does
            return None
        incumbent_e = float(feasible[:, 0].min())
        self.solves += 1
        try:
            found = dp.run(np.array([[incumbent_e, eps_aoi_sum]]), time_limit_s=_remaining(deadline))
        except DPTimeLimit:
            raise FrontTimeLimit from None
        found = [p for p in found if p[1] <= eps_aoi_sum]
        if not found:
            return None
        best = min(found, key=lambda p: (p[0], p[1]))
        return best[2]


class _DirectOracle(_Oracle):
    """A direct or decomposition formulation: weighted sums only."""

    def __init__(
        self, instance: Instance, formulation: Formulation, adapter: SolverAdapter | None, options: SolveOptions
    ) -> None:
        super().__init__(instance)
        self.formulation = formulation
        self.name = formulation.info.name
        self.mode = formulation.info.mode
        self.adapter, self.options = adapter, options
        if formulation.info.energy_only:
            raise FormulationError(f"formulation {self.name!r} optimises energy alone: it has no front")
        if isinstance(formulation, DecompositionFormulation):
            if adapter is None:
                raise FormulationError(f"formulation {self.name!r} needs a solver")
            self.solver = adapter.name
        self._extremes: _Oracle | None = None
        self.extremes_route = ""

    def weighted(self, w: Weights, deadline: float | None) -> Trips:
        left = _remaining(deadline)
        self.solves += 1
        if isinstance(self.formulation, DecompositionFormulation):
            opts = SolveOptions(time_limit_s=left, threads=self.options.threads)
            assert self.adapter is not None, "a decomposition route is built with its adapter"
            res = self.formulation.solve(self.instance, w, self.adapter, opts)
        else:
            assert isinstance(self.formulation, DirectFormulation)
            res = self.formulation.solve(self.instance, w, left)
        if res.status == "time_limit":
            raise FrontTimeLimit
        if res.status != "optimal" or res.trips is None:
            raise FrontSolveError(
                f"formulation {self.name!r} ended '{res.status}' on a weighted sum (a front needs proven optima)"
            )
        return res.trips

    def lexicographic(self, first: str, deadline: float | None) -> Trips:
        """The extremes (which P2 needs) from another exact route of the same mode: the dynamic
        program for small K, else the flow MILP with this formulation's adapter."""
        if self._extremes is None:
            k = self.instance.num_sensors
            if k <= 12:
                self._extremes = _DPOracle(self.instance, "dp" if self.mode == "multi" else "dp-hamiltonian")
            elif self.adapter is not None:
                milp = get_formulation("flow-strong" if self.mode == "multi" else "hamiltonian")
                assert isinstance(milp, MilpFormulation)
                self._extremes = _MilpOracle(self.instance, milp, self.adapter, self.options)
            else:
                raise FormulationError(
                    f"formulation {self.name!r} cannot solve lexicographically and K = {k} is too large for "
                    "the dynamic program: give a --solver for the extremes"
                )
            self.extremes_route = self._extremes.name
        trips = self._extremes.lexicographic(first, deadline)
        self.solves += 1
        return trips


def make_oracle(
    instance: Instance, formulation: Formulation, adapter: SolverAdapter | None, options: SolveOptions
) -> _Oracle:
    name = formulation.info.name
    if name in DP_FORMULATIONS:
        return _DPOracle(instance, name)
    if isinstance(formulation, MilpFormulation):
        if adapter is None:
            raise FormulationError(f"formulation {name!r} needs a MILP solver")
        return _MilpOracle(instance, formulation, adapter, options)
    return _DirectOracle(instance, formulation, adapter, options)


# --------------------------------------------------------------------------------------------
# methods


def p2_weights(lam: float, lo: _Found, hi: _Found, num_sensors: int) -> Weights:
    """The paper's P2 at lambda, normalised by the lexicographic extremes lo = (E_min, A_max) and
    hi = (E_max, A_min); the same weights as ``uavbench.solve.Normalisation.weights``."""
    e_range = (hi.energy - lo.energy) or 1.0
    a_range = ((lo.aoi_sum - hi.aoi_sum) / num_sensors) or 1.0
    a_min = hi.aoi_sum / num_sensors
    return Weights(
        energy=(1.0 - lam) / e_range,
        aoi_sum=lam / (num_sensors * a_range),
        constant=-lam * a_min / a_range - (1.0 - lam) * lo.energy / e_range,
    )


def lambda_grid(step: float) -> list[float]:
    if not (0 < step <= 1) or math.isnan(step):
        raise FormulationError(f"the lambda step must lie in (0, 1], got {step}")
    n = int(round(1.0 / step))
    if abs(n * step - 1.0) > 1e-9:
        raise FormulationError(f"the lambda step must divide 1 (0.01, 0.05, 0.1, ...), got {step}")
    return [round(i / n, 12) for i in range(n + 1)]


def _weighted_sum(
    oracle: _Oracle, instance: Instance, step: float, every: bool, deadline: float | None, log: dict[str, Any]
) -> tuple[list[_Found], bool]:
    grid = lambda_grid(step)
    k = instance.num_sensors
    found: list[_Found] = []
    try:
        lo = _checked(instance, oracle.lexicographic("energy", deadline))
        hi = _checked(instance, oracle.lexicographic("aoi", deadline))
        log["extremes"] = {"e_min": lo.energy, "a_max": lo.aoi_sum / k, "e_max": hi.energy, "a_min": hi.aoi_sum / k}
        lo.lambdas, hi.lambdas = [0.0], [1.0]
        found.extend([lo, hi])
        answer: dict[int, _Found] = {0: lo, len(grid) - 1: hi}
        tol_e, tol_a = _scales([lo, hi])

        def point(i: int) -> _Found:
            if i not in answer:
                f = _checked(instance, oracle.weighted(p2_weights(grid[i], lo, hi, k), deadline))
                f.lambdas = [grid[i]]
                answer[i] = f
                found.append(f)
            return answer[i]

        def same(a: _Found, b: _Found) -> bool:
            return abs(a.energy - b.energy) <= tol_e and abs(a.aoi_sum - b.aoi_sum) <= tol_a

        if every:
            for i in range(1, len(grid) - 1):
                point(i)
        else:
            stack = [(0, len(grid) - 1)]
            while stack:
                i, j = stack.pop()
                if j - i < 2:
                    continue
                if same(point(i), point(j)):
                    for m in range(i + 1, j):  # the interval property: the same point throughout
                        point_i = answer[i]
                        point_i.lambdas.append(grid[m])
                        answer[m] = point_i
                    continue
                mid = (i + j) // 2
                point(mid)
                stack.extend([(mid, j), (i, mid)])
        log["grid_size"] = len(grid)
        return found, True
    except FrontTimeLimit:
        return found, False


def _epsilon(
    oracle: _Oracle, instance: Instance, deadline: float | None, log: dict[str, Any]
) -> tuple[list[_Found], bool]:
    found: list[_Found] = []
    eps = math.inf
    retries = 0
    try:
        while True:
            trips = oracle.lexicographic("energy", deadline) if eps == math.inf else oracle.constrained(eps, deadline)
            if trips is None:
                return found, True
            f = _checked(instance, trips)
            if found and f.aoi_sum >= found[-1].aoi_sum * (1 - EPS_STEP_RTOL / 10):
                # no progress (the solver met the cap only within its tolerance): cap harder
                retries += 1
                log["cap_retries"] = log.get("cap_retries", 0) + 1
                if retries > 4:
                    raise FrontSolveError(
                        f"the epsilon-constraint method made no progress below AoI sum {found[-1].aoi_sum:.12g} s"
                    )
                eps = found[-1].aoi_sum * (1 - EPS_STEP_RTOL * 10**retries)
                continue
            retries = 0
            found.append(f)
            eps = f.aoi_sum * (1 - EPS_STEP_RTOL)
    except FrontTimeLimit:
        return found, False


def _pareto_dp(
    oracle: _Oracle, instance: Instance, deadline: float | None, log: dict[str, Any]
) -> tuple[list[_Found], bool]:
    if not isinstance(oracle, _DPOracle):
        raise FormulationError(
            "method 'pareto-dp' runs over the dynamic program only: use --formulation dp or dp-hamiltonian"
        )
    try:
        dp = oracle.labels(deadline)
        oracle.solves += 1
        pts = dp.run(time_limit_s=_remaining(deadline))
    except (FrontTimeLimit, DPTimeLimit):
        return [], False
    log["dp_stats"] = {k: v for k, v in asdict(dp.stats).items() if k != "extra"}
    return [_checked(instance, trips, (e, a)) for e, a, trips in pts], True


def resolve_formulation_name(instance: Instance, method: str, formulation: str | None, solver: str | None) -> str:
    """The default formulation: the dynamic program where it fits, else ``flow-strong``."""
    if formulation is not None:
        return formulation
    if instance.num_sensors <= MAX_SENSORS["multi"] and (solver is None or method == "pareto-dp"):
        return "dp"
    return "flow-strong"


def build_front(
    instance: Instance,
    method: str = "epsilon",
    formulation: str | Formulation = "dp",
    adapter: SolverAdapter | None = None,
    *,
    time_limit_s: float | None = None,
    threads: int = 1,
    lambda_step: float = DEFAULT_LAMBDA_STEP,
    every_lambda: bool = False,
    options: SolveOptions | None = None,
) -> Front:
    """Build the energy-AoI front of an instance with one method over one formulation (and solver).

    On a time limit the points found so far are returned with ``complete=False`` and status
    ``time_limit``. Raises :class:`FormulationError` for a request that cannot run.
    """
    if method not in METHODS:
        raise FormulationError(f"unknown front method {method!r}: choose one of {', '.join(METHODS)}")
    if time_limit_s is not None and not time_limit_s > 0:
        raise FormulationError(f"the time limit must be positive, got {time_limit_s}")
    if method in ("exact", "certified"):
        from uavbench.formulations.pareto_large import certified

        if method == "certified":
            return certified(instance, time_limit_s, adapter=adapter)
        return exact_front(instance, adapter, time_limit_s=time_limit_s, threads=threads)
    form = get_formulation(formulation) if isinstance(formulation, str) else formulation
    start = time.perf_counter()
    deadline = None if time_limit_s is None else start + time_limit_s
    opts = options or SolveOptions(threads=threads)
    oracle = make_oracle(instance, form, adapter, opts)
    log: dict[str, Any] = {}
    if method == "weighted-sum":
        found, finished = _weighted_sum(oracle, instance, lambda_step, every_lambda, deadline, log)
        log["lambda_step"] = lambda_step
        log["every_lambda"] = every_lambda
        complete = False
        status = "finished" if finished else "time_limit"
    elif method == "epsilon":
        found, finished = _epsilon(oracle, instance, deadline, log)
        log["algorithm"] = "epsilon-constraint over " + (
            "the constrained label DP" if isinstance(oracle, _DPOracle) else f"{oracle.name}/{oracle.solver}"
        )
        complete = finished
        status = "exact" if finished else "time_limit"
    else:
        found, finished = _pareto_dp(oracle, instance, deadline, log)
        log["algorithm"] = "bi-objective label DP with bound-set pruning"
        complete = finished
        status = "exact" if finished else "time_limit"
    kept = nondominated(found)
    k = instance.num_sensors
    points = [FrontPoint(f.energy, f.aoi_sum / k, f.aoi_sum, f.trips, list(f.lambdas)) for f in kept]
    if isinstance(oracle, _MilpOracle):
        log["solve_times_s"] = [round(s["time_s"], 4) for s in oracle.solve_log]
    return Front(
        method=method,
        formulation=oracle.name,
        solver=oracle.solver,
        instance=instance.name,
        num_sensors=k,
        mode=oracle.mode,
        complete=complete,
        status=status,
        time_s=time.perf_counter() - start,
        points=points,
        solves=oracle.solves,
        message="" if finished else "time limit reached: the points found so far",
        extra=log,
    )


# --------------------------------------------------------------------------------------------
# the methods past the dynamic program (``exact``, ``certified``; re-exported by pareto_methods)

#: the dynamic program answers ``exact`` up to this K; above, the two-phase method (with the label
#: program at the energy end it is the faster from K = 13: paper preset, seeds 0-2, 1.9-3.0 s
#: against 4.4-5.0 s at K = 13, 5.8-7.7 against 11.1-13.5 at K = 14, 10.9-15.9 against 33-45 at
#: K = 15, the same fronts point for point; fronts-2026-12-17-s8)
EXACT_DP_MAX_K = 12
LARGE_METHODS = ("exact", "certified")


def exact_route(num_sensors: int) -> str:
    return "pareto-dp" if num_sensors <= EXACT_DP_MAX_K else "two-phase"


def exact_front(
    instance: Instance,
    adapter: SolverAdapter | None,
    *,
    time_limit_s: float | None = None,
    threads: int = 1,
    energy_extreme: Any = None,
    force_route: str | None = None,
) -> Front:
    """The exact front by the fastest exact route for K (module docstring)."""
    k = instance.num_sensors
    route = force_route or exact_route(k)
    if route == "pareto-dp":
        front = build_front(instance, "pareto-dp", "dp", None, time_limit_s=time_limit_s)
        front.method = "exact"
        front.extra["exact_route"] = "pareto-dp"
        for p in front.points:
            p.found_s = front.time_s
        return front
    if adapter is None:
        raise FormulationError(f"method 'exact' at K = {k} solves MILPs: it needs a --solver")
    from uavbench.formulations.pareto_large import two_phase_exact_front

    return two_phase_exact_front(
        instance, adapter, time_limit_s=time_limit_s, threads=threads, energy_extreme=energy_extreme
    )
