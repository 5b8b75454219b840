"""``bpc`` (branch-price-and-cut over trips): agreement with ``dp`` and ``position-rcf``, the
checker on every answer, and a dominance rule that an unsafe variant would break."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from uavbench.formulations.bpc import BranchPriceCut
from uavbench.formulations.bpc_master import separate_subset_rows
from uavbench.formulations.bpc_pricing import Duals, Pricer, TripCosts, grow, open_arcs, reduced_cost
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.instances.evaluation import Weights
from uavbench.instances.generate import generate
from uavbench.instances.instance import make_instance
from uavbench.solve import run_solve


def _solve(inst, route, weights=None, lam=None, limit=120):
    solver = None if route == "dp" else "highs"
    r = run_solve(inst, route, solver, weights=weights, lam=lam, time_limit_s=limit, threads=1)
    # run_solve re-checks the trips with the independent checker: a disagreement is "mismatch"
    assert r.status == "optimal", (route, r.status, r.message)
    assert r.checker is not None
    return r.optimised["cost"], r


@pytest.mark.parametrize(
    ("k", "seed", "weights"),
    [
        (6, 1, (1.0, 0.0)),
        (7, 2, (0.0, 1.0)),
        (8, 3, (1.0, 30.0)),
        (9, 4, (1.0, 1.0)),
        (10, 5, (7e-6, 1.5e-4)),
        (11, 6, (1.0, 30.0)),
        (12, 7, (3e-6, 2e-4)),
    ],
)
def test_bpc_agrees_with_dp(k, seed, weights):
    inst = generate(k, seed=seed, layout="clustered" if seed % 2 else "uniform")
    want, _ = _solve(inst, "dp", weights=weights)
    got, r = _solve(inst, "bpc", weights=weights)
    assert got == pytest.approx(want, rel=1e-7)
    assert r.bound is not None and r.extra["columns"] > 0
    assert "pricing_time_s" in r.extra and "cuts" in r.extra and r.nodes >= 1


def test_bpc_lambda_agrees_with_dp():
    inst = generate(10, seed=11)
    want, _ = _solve(inst, "dp", lam=0.5)
    got, _ = _solve(inst, "bpc", lam=0.5)
    assert got == pytest.approx(want, rel=1e-7)


@pytest.mark.parametrize(("seed", "layout", "weights"), [(3, "uniform", (1.0, 30.0)), (4, "clustered", (0.0, 1.0))])
def test_bpc_agrees_with_position_rcf(seed, layout, weights):
    inst = generate(18, seed=seed, layout=layout)
    want, _ = _solve(inst, "position-rcf", weights=weights)
    got, _ = _solve(inst, "bpc", weights=weights)
    assert got == pytest.approx(want, rel=1e-7)


def test_branching_reaches_dp_optimum_without_cuts_or_fixing(monkeypatch):
    """With cuts, ng growth and fixing switched off and a weak first incumbent, the tree itself
    (trip-count and arc branching) must still find and prove the optimum."""
    import uavbench.formulations.bpc as bpc

    monkeypatch.setattr(bpc, "ROOT_CUT_ROUNDS", 0)
    monkeypatch.setattr(bpc, "NG_ROUNDS", 0)
    monkeypatch.setattr(bpc, "ENUM_LABELS_PER_SENSOR", 0)  # no route enumeration: the tree must do it
    weights = Weights(1.0, 30.0)
    from uavbench.formulations.dp import solve_dp
    from uavbench.instances.evaluation import evaluate

    nodes = 0
    for seed in (1, 2, 3):
        inst = generate(10, seed=seed, layout="clustered")
        opt = evaluate(inst, solve_dp(inst, weights))
        want = weights.cost(opt.energy_j, opt.aoi_sum_s)
        solver = BranchPriceCut(inst, weights, get_solver("highs"), SolveOptions(time_limit_s=120))
        solver.pricer.ng[:] = [0] + [1 << j for j in range(1, 11)]  # ng = {j}: q-routes without 2-cycles
        solver.offer([[s] for s in inst.sensors])  # the star: a poor incumbent
        res = solver.run([])
        assert res.status == "optimal"
        assert res.objective == pytest.approx(want, rel=1e-7)
        ev = evaluate(inst, res.trips)
        assert weights.cost(ev.energy_j, ev.aoi_sum_s) == pytest.approx(res.objective, rel=1e-12)
        nodes += int(res.extra["nodes"])
    assert nodes > 3  # the tree was used


def _runs_from_the_star_against_dp(seeds=(1, 2, 3)):
    """bpc from the star (a poor incumbent) at K = 10, clustered: each result, checked against
    dp's optimum and re-evaluated from its trips."""
    from uavbench.formulations.dp import solve_dp
    from uavbench.instances.evaluation import evaluate

    weights = Weights(1.0, 30.0)
    for seed in seeds:
        inst = generate(10, seed=seed, layout="clustered")
        opt = evaluate(inst, solve_dp(inst, weights))
        solver = BranchPriceCut(inst, weights, get_solver("highs"), SolveOptions(time_limit_s=120))
        solver.offer([[s] for s in inst.sensors])
        res = solver.run([])
        assert res.status == "optimal"
        assert res.objective == pytest.approx(weights.cost(opt.energy_j, opt.aoi_sum_s), rel=1e-7)
        ev = evaluate(inst, res.trips)
        assert weights.cost(ev.energy_j, ev.aoi_sum_s) == pytest.approx(res.objective, rel=1e-12)
        yield res


def test_route_enumeration_proves_the_dp_optimum(monkeypatch):
    """Without cuts and from the star, the root gap is open; enumerating every route within it and
    solving the set partition over them must give dp's optimum without branching."""
    import uavbench.formulations.bpc as bpc

    monkeypatch.setattr(bpc, "ROOT_CUT_ROUNDS", 0)
    proved = 0
    for res in _runs_from_the_star_against_dp():
        if res.extra.get("enumeration") == "MIP optimal":
            proved += 1
            assert res.extra["nodes"] == 1 and res.extra["enumerated_routes"] >= len(res.trips)
    assert proved >= 1


def test_node_enumeration_closes_subtrees_at_the_dp_optimum(monkeypatch):
    """With the root's enumeration skipped (so the tree starts), a node whose gap is small enough
    is closed by enumerating the routes within its gap under its own duals and arcs: the answer
    must still be dp's optimum, and some node must have been closed that way."""
    import uavbench.formulations.bpc as bpc

    monkeypatch.setattr(bpc, "ROOT_CUT_ROUNDS", 0)
    monkeypatch.setattr(bpc, "NODE_ENUM_RETRY_SHARE", 1.0)
    original = BranchPriceCut.enumerate_and_solve

    def skip_at_root(self, value, duals, allowed=None):
        return False if allowed is None else original(self, value, duals, allowed)

    monkeypatch.setattr(BranchPriceCut, "enumerate_and_solve", skip_at_root)
    closed = 0
    for res in _runs_from_the_star_against_dp():
        closed += int(res.extra.get("nodes_closed_by_enumeration", 0))
    assert closed >= 1


# -- pricing ---------------------------------------------------------------------------------------


def _brute_min(costs, duals, k):
    return min(
        (reduced_cost(costs, r, duals), r)
        for n in range(1, k + 1)
        for sub in itertools.combinations(range(1, k + 1), n)
        for r in itertools.permutations(sub)
    )


def _triangle_breaking_case():
    """Sensor 2's direct return to the depot is slow (100 s) but 2 -> 3 -> 0 takes 2 s. Labels
    A = 0 -> 2 (1 visit) and B = 0 -> 1 -> 2 (2 visits, sensor 1 pays a large dual) meet at 2.
    From 2, B pays one more unit of b T on every later arc than A, i.e. at least rho(2) = 2 more,
    not 100: B is not dominated, and its completion 2 -> 3 -> 0 gives the best trip 1, 2, 3."""
    t = np.full((4, 4), 10.0)
    np.fill_diagonal(t, 0.0)
    t[2, 0], t[2, 3], t[3, 0] = 100.0, 1.0, 1.0
    e = np.ones((4, 4))
    np.fill_diagonal(e, 0.0)
    inst = make_instance(t, e, warn_triangle=False)
    costs = TripCosts(inst, Weights(1.0, 1.0))
    return costs, Duals(np.array([0.0, 60.0, 10.0, 10.0]))


def test_dominance_keeps_the_optimum_an_unsafe_rule_loses():
    costs, duals = _triangle_breaking_case()
    best_rc, best_route = _brute_min(costs, duals, 3)
    assert best_route == (1, 2, 3)
    ng = [0] + [0b1110] * 3  # full memory: ng-routes are elementary here
    everything = 1e9  # no completion-bound pruning: only dominance decides
    safe = Pricer(costs, ng).price(duals, open_arcs(3), threshold=everything, max_columns=100)
    assert safe.columns[0][0] == pytest.approx(best_rc) and safe.columns[0][1] == [1, 2, 3]
    # unsafe: the remaining b-weighted time bounded by the direct return (false without the
    # triangle inequality); the label 0 -> 1 -> 2 is wrongly dominated and the optimum is lost
    unsafe = Pricer(costs, ng, rho=costs.bt[:, 0].copy()).price(
        duals, open_arcs(3), threshold=everything, max_columns=100
    )
    assert unsafe.columns[0][0] > best_rc + 1.0
    assert [1, 2, 3] not in [c for _rc, c in unsafe.columns]


def test_pricing_is_exact_against_enumeration_with_cuts():
    """Random duals and subset-row cut duals on K = 6: the labelling's best column equals the
    enumerated least reduced cost (full ng memory), and every column's reported reduced cost is
    its true one."""
    rng = np.random.default_rng(5)
    for seed in range(4):
        inst = generate(6, seed=seed, layout="clustered" if seed % 2 else "uniform")
        costs = TripCosts(inst, Weights(1.0, 30.0))
        star = np.array([0.0] + [costs.cost([j]) for j in range(1, 7)])
        u = star * rng.uniform(0.6, 1.4, size=7)
        cuts = [((1 << 1) | (1 << 2) | (1 << 3), -0.2 * star[1]), ((1 << 2) | (1 << 4) | (1 << 6), -0.1 * star[2])]
        duals = Duals(u, 0.0, cuts)
        ng = [0] + [0b1111110] * 6
        res = Pricer(costs, ng).price(duals, open_arcs(6), threshold=0.0, max_columns=500)
        want, _route = _brute_min(costs, duals, 6)
        if want < 0:
            assert res.columns and res.columns[0][0] == pytest.approx(want, rel=1e-9, abs=1e-9)
        else:
            assert not res.columns
        for rc, route in res.columns:
            assert rc == pytest.approx(reduced_cost(costs, route, duals), rel=1e-9, abs=1e-6)


def test_ng_growth_and_subset_rows():
    ng = [0, 0b10, 0b100, 0b1000]
    assert grow(ng, [(1, 2, 1)]) == 1 and ng[2] >> 1 & 1
    routes = [(1, 2), (2, 3), (1, 3)]
    x = np.array([0.5, 0.5, 0.5])  # the classic fractional triangle: lhs 1.5 > 1
    cuts = separate_subset_rows(routes, x, 3, set(), 5)
    assert cuts == [0b1110]
    assert separate_subset_rows(routes, x, 3, {0b1110}, 5) == []


def test_time_limit_is_honoured_with_a_checked_answer():
    # K = 100 near lambda 0.5: the root alone takes 17-36 s on one core (session 6), far beyond the
    # 1 s limit (K = 60 clustered at weights 1, 30 was proven within 1 s on an idle machine)
    inst = generate(100, seed=2)
    r = run_solve(inst, "bpc", "highs", weights=(1.0, 4.5), time_limit_s=1.0, threads=1)
    assert r.status == "time_limit"  # the checker agreed with the incumbent (else "mismatch")
    assert r.solve_time_s < 5.0  # the heuristic's first descent does not look at the clock
    assert r.trips and sorted(s for t in r.trips for s in t) == list(inst.sensors)


def test_root_trip_range_keeps_the_optimum():
    """A root restricted to a range of trip counts that holds the optimum's (as position-bc's
    hand-over passes it) still reaches dp's optimum, from the star."""
    from uavbench.formulations.dp import solve_dp
    from uavbench.instances.evaluation import evaluate

    for weights in (Weights(1.0, 0.3), Weights(1.0, 30.0)):
        inst = generate(9, seed=2, layout="clustered")
        best = solve_dp(inst, weights)
        opt = evaluate(inst, best)
        t = len(best)
        solver = BranchPriceCut(inst, weights, get_solver("highs"), SolveOptions(time_limit_s=120))
        solver.offer([[s] for s in inst.sensors])
        res = solver.run([], trips=(t, t + 1))
        assert res.status == "optimal"
        assert res.objective == pytest.approx(weights.cost(opt.energy_j, opt.aoi_sum_s), rel=1e-7)
        assert t <= len(res.trips) <= t + 1


def test_restricted_mip_subset_row_rows_keep_the_dp_optimum():
    """Every subset-row cut is valid for every integer solution: the set partition over all
    elementary routes (cheapest order per set) with every three-sensor cut as a row still has
    dp's optimum, and its cut rows are there."""
    from uavbench.formulations.bpc_master import restricted_mip
    from uavbench.formulations.dp import solve_dp
    from uavbench.instances.evaluation import evaluate

    k = 7
    inst = generate(k, seed=8, layout="clustered")
    weights = Weights(1.0, 30.0)
    costs = TripCosts(inst, weights)
    pool = [
        min((costs.cost(p), p) for p in itertools.permutations(sub))
        for n in range(1, k + 1)
        for sub in itertools.combinations(range(1, k + 1), n)
    ]
    cuts = [(1 << a) | (1 << b) | (1 << c) for a, b, c in itertools.combinations(range(1, k + 1), 3)]
    opt = evaluate(inst, solve_dp(inst, weights))
    want = weights.cost(opt.energy_j, opt.aoi_sum_s)
    adapter = get_solver("highs")
    for rows in ((), cuts):
        model = restricted_mip([r for _c, r in pool], [c for c, _r in pool], k, rows)
        assert model.matrix.shape[0] == k + len(rows)
        res = adapter.solve(model, SolveOptions(time_limit_s=60))
        assert res.objective == pytest.approx(want, rel=1e-7)
