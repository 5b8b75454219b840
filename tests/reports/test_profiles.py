"""Dolan-Moré performance profiles on a hand-made table, with the ratios and shares worked out by hand."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from uavbench.reports.profiles import performance_profile, performance_ratios

INF = float("inf")


def costs() -> pd.DataFrame:
    # P3 is solved by no one; C fails P1, B fails P4
    return pd.DataFrame(
        {"A": [1.0, 4.0, INF, 3.0], "B": [2.0, 2.0, INF, INF], "C": [INF, 3.0, np.nan, 1.5]},
        index=["P1", "P2", "P3", "P4"],
    )


def test_ratios_by_hand() -> None:
    r = performance_ratios(costs())
    # P1: best 1 -> A 1, B 2, C inf; P2: best 2 -> A 2, B 1, C 1.5; P3: all inf; P4: best 1.5 -> A 2, B inf, C 1
    expected = pd.DataFrame(
        {"A": [1.0, 2.0, INF, 2.0], "B": [2.0, 1.0, INF, INF], "C": [INF, 1.5, INF, 1.0]},
        index=["P1", "P2", "P3", "P4"],
    )
    pd.testing.assert_frame_equal(r, expected)


def test_profile_by_hand() -> None:
    prof = performance_profile(costs())
    # the breakpoints are the distinct finite ratios, from 1
    assert prof.taus.tolist() == [1.0, 1.5, 2.0]
    # rho_A: tau 1 -> P1 (1/4); 1.5 -> still 1/4; 2 -> P1, P2, P4 (3/4)
    # rho_B: tau 1 -> P2 (1/4); 1.5 -> 1/4; 2 -> P1, P2 (2/4)
    # rho_C: tau 1 -> P4 (1/4); 1.5 -> P2, P4 (2/4); 2 -> 2/4
    assert prof.rho["A"].tolist() == [0.25, 0.25, 0.75]
    assert prof.rho["B"].tolist() == [0.25, 0.25, 0.5]
    assert prof.rho["C"].tolist() == [0.25, 0.5, 0.5]
    # P3, solved by no one, stays in the count: no curve reaches 1
    assert prof.at("A", 1e9) == 0.75
    assert prof.at("C", 1.49) == 0.25 and prof.at("C", 1.5) == 0.5


def test_zero_times_need_a_floor() -> None:
    times = pd.DataFrame({"A": [0.0, 2.0], "B": [0.004, 1.0]})
    with pytest.raises(ValueError):
        performance_ratios(times)
    # floor 1e-3: P1 -> A 1e-3, B 4e-3 (ratio 4); P2 -> A 2, B 1
    r = performance_ratios(times, floor=1e-3)
    assert r["A"].tolist() == [1.0, 2.0]
    assert r["B"].tolist() == pytest.approx([4.0, 1.0])
