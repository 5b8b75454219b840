"""Hand-made store cells for the report tests: one routing cell with every column a table reads, and
the six cells of the timing example worked out by hand in test_timing_tables."""

from __future__ import annotations

import pandas as pd


def cell(key: str, formulation: str, solver: str, problem: str, status: str, solve_s: float, **kw: object) -> dict:
    row = {
        "cell_key": key,
        "kind": "solve",
        "formulation": formulation,
        "solver": solver,
        "mode": "multi",
        "energy_only": False,
        "formulation_kind": "milp",
        "status": status,
        "run_status": status,
        "solve_time_s": solve_s,
        "build_time_s": 0.5,
        "time_limit_s": 100.0,
        "group_key": problem,
        "instance_name": problem,
        "instance_hash": problem,
        "num_sensors": 5,
        "lam": 0.5,
        "weight_a": None,
        "weight_b": None,
        "nodes": 10,
        "optimised_cost": None,
        "optimised_bound": None,
        "objective": None,
        "bound": None,
        "gap": None,
        "message": "",
        "checker": {},
        "cross_check": {},
        "extra": {},
        "trace": None,
        "wall_time_s": solve_s + 1.0,
        "code_revision": "r1",
    }
    row.update(kw)
    return row


def frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(rows)


def timing_cells() -> pd.DataFrame:
    # two problems, time limit 100 s; route A solves both (10 s, 40 s); route B solves P1 in 5 s and
    # reaches the time limit on P2; route C cannot take either problem
    return frame(
        [
            cell("a1", "flow", "highs", "P1", "optimal", 10.0),
            cell("a2", "flow", "highs", "P2", "optimal", 40.0),
            cell("b1", "flow", "cbc", "P1", "optimal", 5.0, build_time_s=2.0),
            cell("b2", "flow", "cbc", "P2", "time_limit", 100.02, build_time_s=2.0),
            cell("c1", "flow", "osqp", "P1", "not_applicable", 0.0),
            cell("c2", "flow", "osqp", "P2", "not_applicable", 0.0),
        ]
    )
