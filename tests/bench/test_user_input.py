"""The documented ranges of user input (bench/user_input.py), checked directly."""

from __future__ import annotations

import math

import pytest

from uavbench.errors import UserError
from uavbench.user_input import (
    MAX_WEIGHT,
    check_output_path,
    check_seed,
    check_threads,
    check_weights,
    machine_cores,
)


def test_threads_between_one_and_the_cores():
    cores = machine_cores()
    assert cores >= 1 and check_threads(1) == 1 and check_threads(cores) == cores
    for bad in (0, -1, cores + 1, 100000):
        with pytest.raises(UserError, match=rf"1\.\.{cores}"):
            check_threads(bad)


def test_seeds_and_weights():
    assert check_seed(0) == 0 and check_seed(2**40) == 2**40
    with pytest.raises(UserError, match=">= 0"):
        check_seed(-1)
    assert check_weights(0.0, MAX_WEIGHT) == (0.0, MAX_WEIGHT)
    for a, b in ((1e308, 1e308), (MAX_WEIGHT * 1.01, 1.0), (-1.0, 1.0), (math.nan, 1.0), (math.inf, 0.0)):
        with pytest.raises(UserError, match="must lie in"):
            check_weights(a, b)
    with pytest.raises(UserError, match="at least one"):
        check_weights(0.0, 0.0)


def test_output_paths(tmp_path):
    check_output_path(tmp_path / "new.json")
    (tmp_path / "old.json").write_text("{}")
    check_output_path(tmp_path / "old.json")
    with pytest.raises(UserError, match="does not exist"):
        check_output_path(tmp_path / "missing" / "x.json")
    with pytest.raises(UserError, match="it is a folder"):
        check_output_path(tmp_path)
