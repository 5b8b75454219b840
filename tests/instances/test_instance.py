"""The triangle-inequality check: row blocks in O(K^2) memory give the same answer (worst excess and
the same i, k, j) as the plain (K+1)^3 search."""

from __future__ import annotations

import numpy as np
import pytest

from uavbench.instances import instance as instance_module
from uavbench.instances.instance import triangle_violation


def _brute_force(matrix: np.ndarray, rtol: float = 1e-9) -> tuple[int, int, int, float] | None:
    """Every (i, k, j) at once: the reference."""
    n = matrix.shape[0]
    m = matrix.copy()
    np.fill_diagonal(m, 0.0)
    via = m[:, :, None] + m[None, :, :]
    idx = np.arange(n)
    via[idx, idx, :] = np.inf
    via[:, idx, idx] = np.inf
    excess = m[:, None, :] - via
    excess[idx, :, idx] = -np.inf
    worst = np.unravel_index(int(np.argmax(excess)), excess.shape)
    value = float(excess[worst])
    if value > rtol * max(1.0, float(np.abs(m).max())):
        return int(worst[0]), int(worst[1]), int(worst[2]), value
    return None


def _cases() -> list[np.ndarray]:
    rng = np.random.default_rng(13)
    out = []
    for n in (2, 3, 4, 5, 7, 11, 16):
        for _ in range(12):
            out.append(rng.random((n, n)) * 100)  # arbitrary: violations almost surely
            xy = rng.random((n, 2)) * 1000
            metric = np.sqrt(((xy[:, None, :] - xy[None, :, :]) ** 2).sum(-1))
            out.append(metric)  # a metric: no violation
            bent = metric.copy()
            a, b = rng.choice(n, size=2, replace=False) if n > 2 else (0, 1)
            bent[a, b] *= 3.0  # one long arc
            out.append(bent)
            out.append(rng.integers(0, 4, size=(n, n)).astype(float))  # many ties
    return out


@pytest.mark.parametrize("block_bytes", [1, 8 * 5 * 5 * 3, 1 << 30])
def test_row_blocks_match_the_brute_force_search(monkeypatch, block_bytes):
    monkeypatch.setattr(instance_module, "_TRIANGLE_BLOCK_BYTES", block_bytes)
    found = 0
    for m in _cases():
        expected = _brute_force(m)
        got = triangle_violation(m)
        if expected is None:
            assert got is None
        else:
            found += 1
            assert got is not None and got[:3] == expected[:3]
            assert got[3] == pytest.approx(expected[3], rel=1e-12, abs=0.0)
    assert found > 100  # the cases do exercise violations


def test_the_input_matrix_is_left_alone():
    m = np.array([[5.0, 1.0, 10.0], [1.0, 5.0, 1.0], [10.0, 1.0, 5.0]])
    before = m.copy()
    assert triangle_violation(m) == (0, 1, 2, 8.0)
    assert np.array_equal(m, before)
