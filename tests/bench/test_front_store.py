"""Fronts in the results store: tables made idempotently, a front round-trips point by point, and
a matrix config's [[fronts]] cells land in the store with the time of every point."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from uavbench.errors import UserError
from uavbench.formulations.pareto import build_front
from uavbench.instances.generate import generate
from uavbench.matrix.config import parse_config
from uavbench.matrix.front_store import ensure_tables, load_fronts, put_front, stored_keys
from uavbench.matrix.store import Store


def _row(front, key: str = "k1") -> dict:
    return {
        "front_key": key,
        "run_id": "r",
        "config_name": "c",
        "code_revision": "rev",
        "instance_set": "s",
        "instance_name": front.instance,
        "instance_hash": "h",
        "num_sensors": front.num_sensors,
        "method": front.method,
        "route": front.formulation,
        "solver": front.solver,
        "time_limit_s": 10.0,
        "threads": 1,
        "status": front.status,
        "complete": front.complete,
        "time_s": front.time_s,
        "points": len(front.points),
        "hv_gap": front.hv_gap,
        "lower_bound_set": front.lower_bound_set,
        "message": front.message,
        "extra": front.extra,
    }


def test_a_stored_front_round_trips(tmp_path: Path) -> None:
    inst = generate(6, seed=2)
    front = build_front(inst, "certified", "dp", None, time_limit_s=3.0)
    store = Store(tmp_path / "r.db")
    ensure_tables(store)
    ensure_tables(store)  # idempotent
    points = [p.to_dict() for p in front.points]
    assert put_front(store, _row(front), points)
    assert not put_front(store, _row(front), points)  # stored once
    store.close()
    again = Store(tmp_path / "r.db")  # a re-open migrates nothing twice
    (got,) = load_fronts(again)
    assert got["method"] == "certified" and got["complete"] is False
    assert got["hv_gap"] == pytest.approx(front.hv_gap)
    assert got["lower_bound_set"] == front.lower_bound_set
    assert len(got["points"]) == len(front.points)
    for mine, theirs in zip(got["points"], sorted(points, key=lambda p: (p["energy_j"], p["avg_aoi_s"])), strict=True):
        assert mine["energy_j"] == theirs["energy_j"] and mine["avg_aoi_s"] == theirs["avg_aoi_s"]
        assert mine["trips"] == theirs["trips"] and mine["found_s"] == theirs["found_s"]
    assert stored_keys(again) == {"k1": "certified"}
    again.close()


def test_an_old_store_without_front_tables_reads_as_no_fronts(tmp_path: Path) -> None:
    Store(tmp_path / "old.db").close()
    db = sqlite3.connect(tmp_path / "old.db")
    assert load_fronts(db) == [] and stored_keys(db) == {}


def test_fronts_table_of_a_config_is_checked() -> None:
    base = 'name = "x"\n[[instances]]\nname = "u"\nsensors = [5]\n'
    cfg = parse_config(
        base + '[[fronts]]\nmethods = ["exact", "weighted-sum"]\nroute = "dp"\ntime_limit_s = 30\n', "x.toml", Path(".")
    )
    (spec,) = cfg.fronts
    assert spec.methods == ("exact", "weighted-sum") and spec.route == "dp" and spec.time_limit_s == 30
    with pytest.raises(UserError, match="unknown front method"):
        parse_config(base + '[[fronts]]\nmethods = ["magic"]\n', "x.toml", Path("."))
    with pytest.raises(UserError, match="unknown key"):
        parse_config(base + "[[fronts]]\nwhat = 1\n", "x.toml", Path("."))


def test_matrix_front_cells_are_stored_point_by_point(tmp_path: Path) -> None:
    from uavbench.matrix.runner import RunOptions, run_matrix

    cfg_text = (
        'name = "fronts"\nroutes = []\ngrace_s = 30\n[[instances]]\nname = "u"\nsensors = [5]\nseeds = [1]\n'
        '[[fronts]]\nmethods = ["exact", "weighted-sum"]\nroute = "dp"\ntime_limit_s = 60\n'
    )
    cfg = parse_config(cfg_text, str(tmp_path / "f.toml"), tmp_path)
    db = tmp_path / "f.db"
    run_matrix(cfg, db, RunOptions(progress=False))
    fronts = {f["method"]: f for f in load_fronts(sqlite3.connect(db))}
    assert set(fronts) == {"exact", "weighted-sum"}
    exact = build_front(generate(5, seed=1), "pareto-dp", "dp").objective_array()
    got = [(p["energy_j"], p["avg_aoi_s"]) for p in fronts["exact"]["points"]]
    assert fronts["exact"]["complete"] and got == pytest.approx([tuple(r) for r in exact], rel=1e-9)
    assert all(p["found_s"] is not None for f in fronts.values() for p in f["points"])
    run_matrix(cfg, db, RunOptions(progress=False))  # a re-run stores nothing twice
    assert len(load_fronts(sqlite3.connect(db))) == 2
