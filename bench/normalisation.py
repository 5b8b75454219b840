"""The exact lexicographic extremes of the energy-AoI front, which define the P2 scalarisation.

The paper normalises with A_min from the star and (E_min, A_max) from "the TSP solution". Both are
ambiguous as stated: a tour and its reverse have the same energy but different AoI, several
min-energy solutions can exist, and matrices that break the triangle inequality make the star and
the single tour no longer extreme. The well-defined version is lexicographic: (A_min, E_max) =
minimise AoI, then energy among AoI-optimal solutions; (E_min, A_max) = minimise energy, then AoI.
These two points are the ends of the Pareto front, so P2's terms both lie in [0, 1] on it.

How they are obtained (``Normalisation.method``, and ``exact``):

* K <= 14: the exact lexicographic dynamic program;
* larger K, ``exact`` (the default): the AoI end in closed form (star, or a matching over tight arcs;
  :func:`uavbench.formulations.extremes.aoi_extreme`) and the energy end by DFJ branch-and-cut with
  a no-good re-solve proving the tour unique up to orientation
  (:func:`uavbench.formulations.extremes.energy_extreme`), on the given MILP adapter;
* ``approx`` (``--normalisation approx``): the heuristic's minimum-energy route, no proof; every
  output then carries ``exact: false`` and a method starting with ``approx``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from uavbench.errors import UserError
from uavbench.formulations import Formulation, MilpFormulation, get_formulation
from uavbench.formulations.dp import solve_dp
from uavbench.formulations.model import Cut
from uavbench.formulations.solvers import SolveOptions, SolverAdapter, Status
from uavbench.instances.evaluation import Trips, Weights, evaluate
from uavbench.instances.instance import Instance

#: up to this K the extremes come from the exact dynamic program (about 2 s at K = 14)
DP_NORMALISATION_MAX_K = 14
ENERGY = Weights(1.0, 0.0)
AOI = Weights(0.0, 1.0)


@dataclass(frozen=True)
class Normalisation:
    """The lexicographic extremes of the front, which fix the paper's P2 scalarisation.

    (a_min, e_max): minimum average AoI, then minimum energy among those; (e_min, a_max): minimum
    energy, then minimum AoI among those. A range of 0 (K = 1, say) is replaced by 1.
    """

    e_min: float
    e_max: float
    a_min: float
    a_max: float
    method: str = ""
    time_s: float = 0.0
    #: False for ``--normalisation approx`` (extremes not proven)
    exact: bool = True
    #: how the extremes were proven (certificates of the stages), for the JSON output
    details: dict[str, object] = field(default_factory=dict)

    def weights(self, lam: float, num_sensors: int) -> Weights:
        if not 0.0 <= lam <= 1.0 or math.isnan(lam):
            raise UserError(f"lambda must lie in [0, 1], got {lam}")
        e_range = (self.e_max - self.e_min) or 1.0
        a_range = (self.a_max - self.a_min) or 1.0
        return Weights(
            energy=(1.0 - lam) / e_range,
            aoi_sum=lam / (num_sensors * a_range),
            constant=-lam * self.a_min / a_range - (1.0 - lam) * self.e_min / e_range,
        )

    def to_dict(self) -> dict[str, object]:
        return {
            "e_min": self.e_min,
            "e_max": self.e_max,
            "a_min": self.a_min,
            "a_max": self.a_max,
            "method": self.method,
            "time_s": self.time_s,
            "exact": self.exact,
            "details": self.details,
        }


def _lexicographic_milp(
    instance: Instance, formulation: MilpFormulation, adapter: SolverAdapter, first: str, options: SolveOptions
) -> Trips:
    built = formulation.build(instance, Weights(1.0, 1.0))
    if built.aoi_coefs is None:
        raise UserError(f"formulation {formulation.info.name!r} cannot express AoI, so it cannot normalise")
    coefs = {"energy": built.energy_coefs, "aoi": built.aoi_coefs}
    second = "aoi" if first == "energy" else "energy"
    stage1 = adapter.solve(built.model.with_objective(coefs[first]), options)
    if stage1.status == Status.TIME_LIMIT:
        raise UserError(
            f"normalisation (the exact lexicographic extremes) hit the time limit while minimising {first} "
            f"with {formulation.info.name}/{adapter.name}: raise --time-limit, or use --weights"
        )
    if stage1.status != Status.OPTIMAL or stage1.objective is None:
        raise UserError(f"normalisation failed: minimising {first} ended '{stage1.status.value}' {stage1.message}")
    best = stage1.objective
    nz = np.nonzero(coefs[first])[0]
    cap = Cut(tuple(int(i) for i in nz), tuple(float(v) for v in coefs[first][nz]), upper=best * (1 + 1e-9) + 1e-9)
    stage2 = adapter.solve(built.model.with_rows([cap]).with_objective(coefs[second]), options)
    if stage2.status == Status.TIME_LIMIT:
        raise UserError(
            f"normalisation (the exact lexicographic extremes) hit the time limit while minimising {second} "
            f"at the best {first} with {formulation.info.name}/{adapter.name}: raise --time-limit, or use --weights"
        )
    if stage2.status != Status.OPTIMAL or stage2.x is None:
        raise UserError(f"normalisation failed: minimising {second} at best {first} ended '{stage2.status.value}'")
    return built.decode(stage2.x)


NORMALISATION_METHODS = ("exact", "approx")


def _time_limit_error(stage: str) -> UserError:
    return UserError(
        f"normalisation (the exact lexicographic extremes) hit the time limit while {stage}: raise --time-limit, "
        "use --weights, or --normalisation approx"
    )


def _exact_at_scale(
    instance: Instance, formulation: Formulation | None, adapter: SolverAdapter, options: SolveOptions
) -> tuple[Trips, Trips, str, dict[str, object]]:
    """Both extremes at any K: AoI end in closed form (or a lexicographic MILP when the time matrix
    breaks ``T_ij + T_j0 >= T_i0``), energy end by DFJ branch-and-cut with a uniqueness proof."""
    from uavbench.formulations.extremes import ExtremeTimeLimit, aoi_extreme, energy_extreme

    details: dict[str, object] = {}
    start = time.perf_counter()
    closed = aoi_extreme(instance)
    if closed is not None:
        a_trips, details["aoi_end"] = closed
        aoi_method = "tight-arc matching" if not closed[1]["star"] else "star"
    else:
        milp = formulation
        if not (isinstance(milp, MilpFormulation) and milp.info.mode == "multi" and not milp.info.energy_only):
            milp = get_formulation("position")
        assert isinstance(milp, MilpFormulation)
        a_trips = _lexicographic_milp(instance, milp, adapter, "aoi", options)
        aoi_method = f"lexicographic {milp.info.name}"
    limit = options.time_limit_s
    rest = options if limit is None else replace(options, time_limit_s=max(1e-3, limit - (time.perf_counter() - start)))
    try:
        e_trips, details["energy_end"] = energy_extreme(instance, adapter, rest)
    except ExtremeTimeLimit as exc:
        raise _time_limit_error(str(exc)) from None
    method = f"exact: AoI end by {aoi_method}, energy end by tsp-bc branch-and-cut/{adapter.name}"
    return a_trips, e_trips, method, details


def _approximate(instance: Instance, options: SolveOptions) -> tuple[Trips, Trips, str]:
    """Heuristic energy end (no proof), closed-form AoI end when available, else the star."""
    from uavbench.formulations.extremes import aoi_extreme
    from uavbench.formulations.heuristic import solve_heuristic

    closed = aoi_extreme(instance)
    a_trips = closed[0] if closed is not None else [[s] for s in instance.sensors]
    budget = 10.0 if options.time_limit_s is None else min(10.0, 0.25 * options.time_limit_s)
    e_trips, _, _ = solve_heuristic(instance, ENERGY, deadline=time.perf_counter() + budget, seed=0)
    aoi_note = "closed form" if closed is not None else "star (not proven extreme: T breaks the triangle inequality)"
    return a_trips, e_trips, f"approx: energy end by the heuristic (not proven), AoI end by {aoi_note}"


def compute_normalisation(
    instance: Instance,
    formulation: Formulation | None,
    adapter: SolverAdapter | None,
    options: SolveOptions,
    method: str = "exact",
) -> Normalisation:
    """The lexicographic extremes that fix P2 (module docstring).

    ``exact``: by dynamic programming for K <= DP_NORMALISATION_MAX_K, else the AoI end in closed
    form and the energy end by DFJ branch-and-cut on ``adapter`` (any MILP adapter). ``approx``: the
    heuristic's minimum-energy route and the closed-form AoI end, flagged ``exact: False``."""
    if method not in NORMALISATION_METHODS:
        raise UserError(f"unknown normalisation {method!r}: choose one of {', '.join(NORMALISATION_METHODS)}")
    start = time.perf_counter()
    details: dict[str, object] = {}
    exact = True
    if method == "approx":
        a_trips, e_trips, how = _approximate(instance, options)
        exact = False
    elif instance.num_sensors <= DP_NORMALISATION_MAX_K:
        a_trips = solve_dp(instance, AOI, ENERGY, "multi")
        e_trips = solve_dp(instance, ENERGY, AOI, "multi")
        how = "dp"
    else:
        if adapter is None:
            raise UserError(
                f"K = {instance.num_sensors} is too large for exact normalisation by dynamic programming "
                f"(K <= {DP_NORMALISATION_MAX_K}): give a MILP --solver, or --normalisation approx"
            )
        a_trips, e_trips, how, details = _exact_at_scale(instance, formulation, adapter, options)
    a_ev, e_ev = evaluate(instance, a_trips), evaluate(instance, e_trips)
    return Normalisation(
        e_min=e_ev.energy_j,
        e_max=a_ev.energy_j,
        a_min=a_ev.avg_aoi_s,
        a_max=e_ev.avg_aoi_s,
        method=how,
        time_s=time.perf_counter() - start,
        exact=exact,
        details=details,
    )
