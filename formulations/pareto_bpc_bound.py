"""Box bounds for the two-phase front from the root of branch-price-and-cut (:mod:`uavbench.formulations.bpc`).

The trips a box of the front can use are those of reduced cost <= U - LB under duals for which no
trip has a negative reduced cost (:mod:`uavbench.formulations.pareto_columns`). The q-route duals
(:mod:`uavbench.formulations.walk_bound`) leave a wide gap where trips are long (the energy end);
the converged root of ``bpc`` (ng-route column generation, optionally subset-row cuts) is tighter.

Validity. The root's master has partition rows (duals u_j), a trip-count row ``0 <= n <= K``
(dual mu) and subset-row cuts ``sum_t floor(|t & S_r| / 2) x_t <= 1`` (duals sigma_r <= 0; the
cut is valid for every integer solution). For any solution, a set of n <= K elementary trips,

    w.z = sum_t c(t) = sum_j u_j + mu n + sum_r sigma_r lhs_r + sum_t rc(t),
    rc(t) = c(t) - u(t) - mu - sum_r sigma_r floor(|t & S_r| / 2),

and with sigma_r <= 0, 0 <= lhs_r <= 1: sigma_r lhs_r >= sigma_r. The converged pricing proved
rc >= -eps for every ng-route, hence every elementary trip (eps the pricing tolerance). With
mu' = mu - eps the shifted reduced cost rc'(t) = rc(t) + eps is >= 0 for every trip and

    w.z >= LB + sum_t rc'(t),   LB = sum_j u_j + min(mu', K mu') + sum_r sigma_r,

so LB is a lower bound and a solution with w.z <= U flies only trips of rc' <= U - LB: exactly the
contract of the q-route duals, with ``mu`` and the cut penalties (-sigma_r) carried along
(:func:`uavbench.formulations.pareto_columns.enumerate_trips`). LB is recomputed here from the
duals actually priced, not taken from the LP's reported value, so LP round-off cannot break it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from uavbench.instances.evaluation import Trips, Weights
from uavbench.instances.instance import Instance

#: extra slack on the pricing tolerance, relative to |LB| per sensor (float noise in the labelling)
PRICE_SLACK_RTOL = 1e-10


@dataclass
class BpcBound:
    """A box bound with duals in the form :class:`~uavbench.formulations.pareto_columns.ColumnRegion`
    takes: ``duals`` per sensor (0-based), ``mu`` per trip, ``cuts`` ((bitmask, bit i - 1 for
    sensor i), penalty -sigma >= 0); rc' = c - u - mu + penalties >= 0 for every trip."""

    value: float | None
    duals: np.ndarray | None
    mu: float = 0.0
    cuts: list[tuple[int, float]] = field(default_factory=list)
    converged: bool = True
    method: str = "bpc root (ng-routes, subset-row cuts)"
    time_s: float = 0.0
    stats: dict[str, object] = field(default_factory=dict)


def bpc_box_bound(
    instance: Instance,
    weights: Weights,
    incumbents: Sequence[Trips],
    pool: Sequence[Sequence[int]] = (),
    *,
    time_limit_s: float | None = None,
    cut_rounds: int = 0,
) -> BpcBound | None:
    """The converged ``bpc`` root at ``weights`` as a box bound (module docstring), None if it
    did not converge in the time given. ``incumbents``: feasible solutions (the box's ends; the
    best caps the cut rounds), ``pool``: starting columns."""
    from uavbench.formulations.bpc import BranchPriceCut, Node, _Stopped
    from uavbench.formulations.bpc_master import Master
    from uavbench.formulations.solvers.base import SolveOptions

    start = time.perf_counter()
    k = instance.num_sensors
    bpc = BranchPriceCut(instance, weights, None, SolveOptions(time_limit_s=time_limit_s, threads=1))  # type: ignore[arg-type]
    for trips in incumbents:
        bpc.offer(trips)
    master = Master(k, 10 * max(abs(bpc.ub), 1.0) if np.isfinite(bpc.ub) else 1e9)
    bpc.master = master
    for j in range(1, k + 1):
        master.add(bpc.costs.cost([j]), [j])
    for route in [*pool, *(t for trips in incumbents for t in trips)]:
        master.add(bpc.costs.cost(route), route)
    try:
        _value, _x, duals = bpc.solve_node(Node(-np.inf, 0), root=True, cut_rounds=cut_rounds)
    except _Stopped:
        return None
    # the pricing tolerance of bpc's column generation (no column below -eps was left)
    eps = 1e-9 * max(abs(bpc.ub), 1e-9) / k if np.isfinite(bpc.ub) else 1e-12
    u = np.asarray(duals.u[1:], dtype=float)
    sigma = [min(float(s), 0.0) for _m, s in duals.cuts]
    lb0 = float(u.sum()) + float(sum(sigma))
    eps_t = 2 * eps + PRICE_SLACK_RTOL * max(abs(lb0), 1.0) / k
    mu = float(duals.mu) - eps_t
    value = lb0 + min(mu, k * mu)
    # cut masks: bpc's bit s for sensor s -> bit s - 1
    cuts = [(int(m) >> 1, -s) for (m, _s), s in zip(duals.cuts, sigma, strict=True) if s < 0]
    stats: dict[str, object] = {
        k_: bpc.stats[k_]
        for k_ in ("pricing_rounds", "cuts", "cut_rounds", "ng_grown", "qroute_rounds", "root_bound")
        if k_ in bpc.stats
    }
    return BpcBound(value, u, mu, cuts, True, time_s=time.perf_counter() - start, stats=stats)
