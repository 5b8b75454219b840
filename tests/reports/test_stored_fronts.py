"""The report draws stored fronts from the store: quality against the stored exact front, anytime
curves, figures; nothing recomputed."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from uavbench.formulations.pareto import build_front
from uavbench.instances.generate import generate
from uavbench.matrix.front_store import put_front
from uavbench.matrix.store import Store
from uavbench.reports.report import build_report


def _store_front(store: Store, front, key: str) -> None:
    row = {
        "front_key": key,
        "instance_name": front.instance,
        "instance_hash": "h6",
        "num_sensors": 6,
        "method": front.method,
        "route": front.formulation,
        "solver": front.solver,
        "status": front.status,
        "complete": front.complete,
        "time_s": front.time_s,
        "points": len(front.points),
        "hv_gap": front.hv_gap,
        "lower_bound_set": front.lower_bound_set,
        "extra": {},
    }
    put_front(store, row, [p.to_dict() for p in front.points])


def test_report_reads_fronts_from_the_store(tmp_path: Path) -> None:
    inst = generate(6, seed=2)
    exact = build_front(inst, "pareto-dp", "dp")
    ws = build_front(inst, "weighted-sum", "dp", lambda_step=0.1)
    for i, p in enumerate(ws.points):
        p.found_s = float(i)  # a known order of discovery
    store = Store(tmp_path / "r.db")
    _store_front(store, exact, "a")
    _store_front(store, ws, "b")
    store.close()
    result = build_report(tmp_path / "r.db", tmp_path / "rep")
    q = pd.read_csv(tmp_path / "rep" / "tables" / "fronts-quality.csv").set_index("method")
    assert q.loc["pareto-dp", "share_of_exact"] == 1.0
    # the weighted sum finds supported points only, each one a point of the exact front
    assert q.loc["weighted-sum", "share_of_exact"] == len(ws.points) / len(exact.points)
    assert q.loc["weighted-sum", "hypervolume_ratio"] <= 1.0
    any_t = pd.read_csv(tmp_path / "rep" / "tables" / "fronts-anytime.csv")
    mine = any_t[any_t["method"] == "weighted-sum"].sort_values("points")
    assert list(mine["time_s"]) == [float(i) for i in range(len(ws.points))]
    assert mine["hypervolume_ratio"].is_monotonic_increasing
    assert mine["hypervolume_ratio"].iloc[-1] == q.loc["weighted-sum", "hypervolume_ratio"]
    names = {f.path.stem if hasattr(f, "path") else str(f) for f in result.figures}
    assert any("fronts-anytime" in n for n in names) and any("fronts-stored" in n for n in names)
