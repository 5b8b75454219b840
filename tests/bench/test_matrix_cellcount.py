"""Counting a matrix's cells before expanding it: the count equals the planned cells, a billion-cell
config is counted (and refused in one line) without being materialised, and the fast cell keys are
the keys resumes have always used."""

from __future__ import annotations

import subprocess
import sys
import time
import tracemalloc

import pytest

from uavbench.errors import UserError
from uavbench.matrix.cellcount import DEFAULT_MAX_CELLS, check_cap, count_cells
from uavbench.matrix.config import LambdaRange, parse_config
from uavbench.matrix.planning import KEY_VERSION, expand_instances, plan_cells, resolve_routes
from uavbench.matrix.planning import KeyTemplate as _KeyTemplate
from uavbench.matrix.planning import cell_key as _cell_key
from uavbench.matrix.tasks import ProbeTask
from uavbench.matrix.worker import probe as run_probe

MIXED = """
name = "mixed"
time_limit_s = 5
repeats = 2
lambdas = [0.0, 0.25, 0.5, 1.0]
weights = [[1.0, 30.0]]
routes = ["dp", "flow-strong/highs", "star", "dp-tsp"]

[[instances]]
name = "small"
sensors = [3, 4, 5]
seeds = "1..2"
layout = ["uniform", "clustered"]

[[instances]]
name = "own"
sensors = 4
seeds = [7]
lambdas = {start = 0, stop = 1, step = 0.125}
routes = ["dp", "flow-strong/highs"]

[[skip]]
formulation = "star"
sensors_above = 3

[[skip]]
formulation = "dp"
set = "small"
lambda = [0.25, 1.0]

[[skip]]
solver = "highs"
sensors_below = 4

[refine]
route = "dp"
solvers = ["clarabel", "ecos"]
lambdas = [0.5, 0.25]
sets = ["small"]

[[skip]]
formulation = "sca"
solver = "ecos"
lambda = 0.25
"""

HUGE = """
name = "huge"
repeats = 1000000000
lambdas = {start = 0, stop = 1, step = 1e-9}
routes = ["dp", "flow-strong/highs"]

[[instances]]
name = "many"
sensors = [4, 6]
seeds = "0..999999"
"""


@pytest.fixture(scope="module")
def probe() -> dict:
    """The real probe of this machine's solvers and formulations (what the runner asks a worker)."""
    answer = run_probe(ProbeTask(conic_solvers=("clarabel", "ecos")))
    assert answer["solvers"]["highs"]["available"] and "dp" in answer["formulations"]
    return answer


def test_count_equals_the_planned_cells_with_skips_overrides_refine_and_repeats(tmp_path, probe):
    cfg = parse_config(MIXED, "mixed.toml", tmp_path)
    routes, _ = resolve_routes(cfg, probe)
    counted = count_cells(cfg, routes)
    plan, _ = plan_cells(cfg, probe, expand_instances(cfg), "rev", routes)
    assert counted == len(plan)
    # by hand: set "small" has 12 instances (3 sizes x 2 layouts x 2 seeds), 5 objectives, 2 repeats;
    # dp loses 2 lambdas, star runs at K = 3 only, highs from K = 4 on; refine: 2 x 2 objectives minus ecos at 0.25
    small_per_size = {3: 3 + 0 + 5 + 5 + 2 + 1, 4: 3 + 5 + 0 + 5 + 2 + 1, 5: 3 + 5 + 0 + 5 + 2 + 1}
    own = 9 + 9  # its own 9 lambdas replace the matrix's objectives (weights too), dp and flow-strong/highs
    assert counted == 2 * (4 * sum(small_per_size.values()) + own)


def test_a_billion_cells_are_counted_without_being_made(tmp_path):
    cfg = parse_config(HUGE, "huge.toml", tmp_path)
    assert isinstance(cfg.lambdas, LambdaRange) and len(cfg.lambdas) == 1_000_000_001
    probe = {
        "formulations": {"dp": {"needs_solver": False}, "flow-strong": {"needs_solver": True}},
        "solvers": {"highs": {"available": True}},
    }  # the two routes' entries of a real probe
    routes, _ = resolve_routes(cfg, probe)
    tracemalloc.start()
    t0 = time.perf_counter()
    counted = count_cells(cfg, routes)
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert counted == 2 * 1_000_000 * 2 * 1_000_000_001 * 1_000_000_000
    assert peak < 1_000_000 and elapsed < 1.0  # nothing proportional to the cells was made
    with pytest.raises(UserError) as err:
        check_cap(cfg, counted, None)
    message = str(err.value)
    assert "\n" not in message and f"{DEFAULT_MAX_CELLS:,}" in message and f"--max-cells {counted}" in message
    check_cap(cfg, 5, 5)  # at the cap: allowed


def test_lazy_lambdas_match_the_listed_ones(tmp_path):
    lazy = parse_config(HUGE.replace("1e-9", "0.00005"), "a.toml", tmp_path).lambdas
    assert isinstance(lazy, LambdaRange) and len(lazy) == 20_001
    listed = [round(i * 0.00005, 12) for i in range(20_001)]
    assert list(lazy) == listed and lazy[-1] == 1.0 and lazy[123] == listed[123]
    assert lazy.indices_near(0.5) == {10_000}
    small = parse_config(HUGE.replace("1e-9", "0.25"), "b.toml", tmp_path).lambdas
    assert small == (0.0, 0.25, 0.5, 0.75, 1.0)
    with pytest.raises(UserError, match="step must be at least"):
        parse_config(HUGE.replace("1e-9", "1e-13"), "c.toml", tmp_path)


@pytest.mark.parametrize("extra", [{}, {"refine": {"route": "dp", "route_solver": None, "solver": "clarabel"}}])
def test_fast_cell_keys_are_the_keys_of_earlier_releases(extra):
    base = {
        "v": KEY_VERSION,
        "revision": "r1",
        "instance": "abc",
        "kind": "solve",
        "formulation": "dp",
        "solver": "none",
        "time_limit_s": 60.0,
        "threads": 1,
        **extra,
    }
    template = _KeyTemplate(base)
    assert template.parts is not None
    for lam, w, rep in [
        (0.5, None, 0),
        (None, (1.0, 30.0), 3),
        (1e-05, None, 12),
        (0.1 + 0.2, None, 1),
        (0.0, None, 0),
        (1.0, None, 999),
    ]:
        assert template.key(lam, w, rep) == _cell_key(dict(base, lam=lam, weights=w, repeat=rep))
    mark = "\x00lam\x00"
    odd = _KeyTemplate(dict(base, revision=mark))  # a name holding the placeholder: the plain way
    assert odd.parts is None
    assert odd.key(0.5, None, 0) == _cell_key(dict(base, revision=mark, lam=0.5, weights=None, repeat=0))


def _cli(*args: str, cwd) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=180, cwd=cwd
    )


def test_cli_refuses_an_oversized_matrix_in_one_line_and_max_cells_lets_it_through(tmp_path):
    (tmp_path / "huge.toml").write_text(HUGE)
    t0 = time.monotonic()
    huge = _cli("run", "huge.toml", "--db", "huge.db", cwd=tmp_path)
    assert huge.returncode == 2, huge.stderr
    assert huge.stderr.strip().count("\n") == 0 and "more than the limit of 100,000" in huge.stderr
    assert "Traceback" not in huge.stderr and time.monotonic() - t0 < 120
    (tmp_path / "small.toml").write_text(
        HUGE.replace("1000000000", "1")
        .replace("0..999999", "0..2")
        .replace("{start = 0, stop = 1, step = 1e-9}", "[0.5]")
    )
    refused = _cli("run", "small.toml", "--db", "s.db", "--dry-run", "--max-cells", "11", cwd=tmp_path)
    assert refused.returncode == 2 and "has 12 cells, more than the limit of 11" in refused.stderr
    allowed = _cli("run", "small.toml", "--db", "s.db", "--dry-run", "--max-cells", "12", cwd=tmp_path)
    assert allowed.returncode == 0, allowed.stderr
    assert "12 cells" in allowed.stdout
