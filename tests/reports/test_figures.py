"""Each figure of the report draws from hand-made frames and is written as PNG and SVG."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from tests.reports.hand_cells import cell, frame, timing_cells
from uavbench.reports import figures as F
from uavbench.reports import tables as T
from uavbench.reports.profiles import performance_profile
from uavbench.reports.recompute import FrontPanel


def check(figure: F.FigureFile) -> None:
    assert figure.png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and figure.png.stat().st_size > 5000
    assert b"<svg" in figure.svg.read_bytes()[:2000]


def test_profile_and_time_versus_k(tmp_path: Path) -> None:
    rp = T.route_problem(T.solve_cells(timing_cells()))
    prof = performance_profile(T.time_matrix(rp, "multi-return"), floor=1e-3)
    fig = F.profile_figure([("multi-return", prof, ["flow/highs", "flow/cbc"])], "log2 tau", "profiles")
    check(F.save(fig, tmp_path, "profile", "Profile", ""))
    check(F.save(F.time_vs_k_figure(rp, "multi-return"), tmp_path, "time-k", "Time vs K", ""))


def test_benders_and_sca_figures(tmp_path: Path) -> None:
    trace = [
        {"iteration": i, "lower_bound": 1.0 + i / 10, "upper_bound": 3.0 - i / 10, "best_upper_bound": 3.0 - i / 10}
        for i in range(1, 6)
    ]
    sc = T.solve_cells(frame([cell("a", "benders", "highs", "P1", "optimal", 1.0, trace=trace)]))
    check(F.save(F.benders_figure(T.benders_iterations(sc)), tmp_path, "benders", "Benders", ""))
    history = pd.DataFrame(
        {
            "cell_key": ["k"] * 3,
            "problem": ["P1"] * 3,
            "conic_solver": ["clarabel"] * 3,
            "sensor": [1, 1, 1],
            "iteration": [1, 2, 3],
            "stage": ["fine"] * 3,
            "true_objective": [1.0, 0.9, 0.89],
            "relative_change": [None, 0.1, 0.011],
        }
    )
    check(F.save(F.sca_convergence_figure(history), tmp_path, "sca", "SCA", ""))


def test_fronts_figure(tmp_path: Path) -> None:
    exact = np.array([[40e3, 120.0], [50e3, 90.0], [60e3, 70.0]])
    panel = FrontPanel("inst", "multi", exact, exact[[0, 2]], {"dp": exact[[1]]})
    check(F.save(F.fronts_figure([panel], "multi"), tmp_path, "fronts", "Fronts", ""))
