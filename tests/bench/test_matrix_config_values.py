"""The checked values of a matrix config's keys, one function each: what they accept, and the one
line they raise (naming where the value stands) for what they do not."""

from __future__ import annotations

import pytest

from uavbench.errors import UserError
from uavbench.matrix.config_model import LambdaRange
from uavbench.matrix.config_values import (
    LAZY_LAMBDAS,
    checked_number,
    int_range,
    lambda_values,
    names_or_all,
    route_list,
    weight_pairs,
)


def test_whole_number_ranges_stay_lazy_and_include_their_end() -> None:
    assert int_range("here", "seeds", "1..3") == range(1, 4)
    assert int_range("here", "seeds", {"start": 0, "stop": 10**12}) == range(0, 10**12 + 1)
    assert int_range("here", "seeds", [4, 2.0]) == [4, 2]
    assert int_range("here", "seeds", 7) == [7]
    for bad, fragment in [("1-3", "'A..B'"), ("3..1", "is empty"), ({"start": 1}, "needs 'start' and 'stop'")]:
        with pytest.raises(UserError, match=fragment) as info:
            int_range("set 'a'", "seeds", bad)
        assert str(info.value).startswith("set 'a': ")


def test_numbers_are_finite_and_whole_where_asked() -> None:
    assert checked_number("here", "k", 3.0, integer=True) == 3 and isinstance(checked_number("h", "k", 3), float)
    for value, kwargs, fragment in [
        (True, {}, "must be a number"),
        (float("inf"), {}, "must be finite"),
        (2.5, {"integer": True}, "whole number"),
        (0, {"positive": True}, "must be positive"),
    ]:
        with pytest.raises(UserError, match=fragment):
            checked_number("here", "k", value, **kwargs)


def test_lambdas_listed_stepped_or_lazy() -> None:
    assert lambda_values("here", [0.5, 0.0, 0.5]) == (0.5, 0.0)  # repeats dropped, order kept
    assert lambda_values("here", {"start": 0, "stop": 0.3, "step": 0.1}) == (0.0, 0.1, 0.2, 0.3)
    many = lambda_values("here", {"start": 0, "stop": 1, "step": 1e-6})
    assert isinstance(many, LambdaRange) and len(many) == 10**6 + 1 and many[-1] == 1.0
    with pytest.raises(UserError, match=f"at most {LAZY_LAMBDAS}"):
        lambda_values("here", {"start": 0, "stop": 1, "step": 1e-6}, lazy=False)
    with pytest.raises(UserError, match=r"lie in \[0, 1\]"):
        lambda_values("here", [1.5])


def test_weights_names_and_routes() -> None:
    assert weight_pairs("here", [[1, 30], [1, 30.0], [0, 1]]) == ((1.0, 30.0), (0.0, 1.0))
    with pytest.raises(UserError, match=r"\[a, b\] pairs"):
        weight_pairs("here", [[1, 2, 3]])
    assert names_or_all("here", "solvers", "*") is None
    assert names_or_all("here", "solvers", ["cbc", "highs", "cbc"]) == ("cbc", "highs")
    assert route_list("here", ["dp", "flow-strong/highs"]) == (("dp", None), ("flow-strong", "highs"))
    with pytest.raises(UserError, match="'routes' entries"):
        route_list("here", ["a/b/c"])
