"""P2 normalisation: exact extremes at scale equal dp's, approx is flagged, a given solver normalises."""

from __future__ import annotations

import pytest

import uavbench.normalisation as normalisation
from uavbench.errors import UserError
from uavbench.formulations.solvers import SolveOptions, get_solver
from uavbench.instances.generate import generate
from uavbench.solve import run_solve


@pytest.mark.parametrize(
    ("k", "seed", "layout"), [(5, 1, "uniform"), (8, 2, "clustered"), (11, 3, "uniform"), (12, 4, "clustered")]
)
def test_branch_and_cut_extremes_equal_dp(monkeypatch, k, seed, layout):
    inst = generate(k, seed=seed, layout=layout)
    dp = normalisation.compute_normalisation(inst, None, None, SolveOptions())
    monkeypatch.setattr(normalisation, "DP_NORMALISATION_MAX_K", 0)
    bc = normalisation.compute_normalisation(inst, None, get_solver("highs"), SolveOptions(time_limit_s=60))
    assert dp.method == "dp" and bc.method.startswith("exact")
    assert bc.exact and bc.details["energy_end"]["unique_up_to_orientation"]
    for key in ("e_min", "e_max", "a_min", "a_max"):
        assert getattr(bc, key) == pytest.approx(getattr(dp, key), rel=1e-9)


def test_heuristic_with_a_solver_normalises_above_the_dp_range():
    inst = generate(16, seed=5)
    res = run_solve(inst, "heuristic", "highs", lam=0.5, time_limit_s=30)
    assert res.checker["agrees"]
    assert res.normalisation["exact"] is True and "branch-and-cut" in res.normalisation["method"]


def test_no_solver_above_the_dp_range_is_one_clear_error():
    inst = generate(16, seed=5)
    with pytest.raises(UserError, match="--normalisation approx"):
        run_solve(inst, "heuristic", None, lam=0.5, time_limit_s=10)


def test_approx_is_reported_as_approximate():
    inst = generate(16, seed=6)
    res = run_solve(inst, "heuristic", None, lam=0.5, time_limit_s=10, normalisation_method="approx")
    assert res.normalisation["exact"] is False and res.normalisation["method"].startswith("approx")
    assert res.to_dict()["normalisation"]["exact"] is False
    exact = normalisation.compute_normalisation(inst, None, get_solver("highs"), SolveOptions(time_limit_s=60))
    assert res.normalisation["a_min"] == pytest.approx(exact.a_min)  # the AoI end is closed-form either way
    assert res.normalisation["e_min"] >= exact.e_min * (1 - 1e-12)


def test_unknown_method_is_bad_input():
    with pytest.raises(UserError, match="unknown normalisation"):
        normalisation.compute_normalisation(generate(3, seed=1), None, None, SolveOptions(), "guess")
