"""Command output as strict JSON (bench/result.py): no Infinity or NaN, numpy values as numbers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from uavbench.result import finite_json, json_text


def _strict(token: str) -> float:
    raise AssertionError(f"{token} is not JSON")


def test_non_finite_values_become_null():
    data = {
        "a": math.inf,
        "b": [1.0, -math.inf, math.nan],
        "c": (np.float64(np.inf), np.float32(2.5)),
        "d": np.array([1.0, np.nan]),
        "e": np.int64(7),
        "f": "x",
    }
    text = json_text(data)
    back = json.loads(text, parse_constant=_strict)
    assert back == {"a": None, "b": [1.0, None, None], "c": [None, 2.5], "d": [1.0, None], "e": 7, "f": "x"}
    assert finite_json([1.5, {"z": math.nan}]) == [1.5, {"z": None}]


def test_plain_values_pass_unchanged():
    data = {"status": "optimal", "objective": 895.2498744759, "trips": [[1, 2], [3]], "gap": None}
    assert json.loads(json_text(data)) == data
    with pytest.raises(TypeError):
        json_text({"x": object()})
