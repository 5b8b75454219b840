"""Fronts and trajectories computed on request, on instances rebuilt from the store's description."""

from __future__ import annotations

import pytest

from tests.reports.small_store import small_store
from uavbench.reports import tables as T
from uavbench.reports.recompute import compute_fronts, compute_trajectories, rebuild_instance
from uavbench.reports.store_data import read_store


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory):
    return read_store(small_store(tmp_path_factory.getbasetemp() / "small-matrix"))


def test_rebuild_checks_the_hash(data) -> None:
    row = data.cells.iloc[0]
    instance, why = rebuild_instance(row["instance_spec"], row["instance_hash"], row["instance_name"])
    assert instance is not None and why == ""
    instance, why = rebuild_instance(row["instance_spec"], "0" * 64, row["instance_name"])
    assert instance is None and "differs from the stored one" in why
    instance, why = rebuild_instance({"file": "/nonexistent.json"}, "x", "gone")
    assert instance is None and "no longer there" in why


def test_fronts(data) -> None:
    result = compute_fronts(T.solve_cells(data.cells))
    q = result.quality
    assert set(q["instance"]) == set(data.cells["instance_name"]) and set(q["mode"]) == {"multi", "single"}
    exact = q[q["method"].str.contains("exact")]
    assert (exact["share_of_exact"] == 1.0).all()
    assert exact["hypervolume_ratio"].tolist() == pytest.approx([1.0] * len(exact))
    eps = q[q["method"].str.startswith("epsilon")]
    assert (eps["share_of_exact"] == 1.0).all()  # the epsilon-constraint method is exact too
    ws = q[q["method"].str.startswith("weighted-sum")]
    assert (ws["points"] <= ws["exact_points"]).all() and (ws["hypervolume_ratio"] <= 1.0 + 1e-12).all()
    matrix = q[q["origin"].str.startswith("stored")]
    assert "matrix: dp" in set(matrix["method"]) and (matrix["points"] >= 1).all()
    assert len(result.panels) == 4


def test_trajectories(data) -> None:
    rc = T.refinement_cells(data.cells)
    trajectories, notes = compute_trajectories(rc)
    assert notes == [] and len(trajectories) == 1
    t = trajectories[0]
    assert t.stored_objective == pytest.approx(t.recomputed_objective, rel=1e-6)
    assert set(t.passes) == {1, 2, 3} and all(len(p) > 10 for p in t.passes.values())
