"""The stored TSPLIB copies (bench/benchmarks/data/tsplib) are complete and unchanged, TSPLIB's rounding
rules are the documented ones, and the exact route proves berlin52's published optimum."""

from __future__ import annotations

import hashlib
import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from uavbench.instances.instance import make_instance
from uavbench.solve import run_solve

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location(
    "tsplib_instances", ROOT / "bench" / "benchmarks" / "tsplib_instances.py"
)
assert _spec is not None and _spec.loader is not None
tsplib = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(tsplib)

DATA = tsplib.DATA_DIR
SUMS = dict(reversed(line.split()) for line in (DATA / "SHA256SUMS").read_text().splitlines() if line.strip())


def test_every_stored_file_is_listed_with_its_sha256_and_in_the_provenance():
    assert sorted(p.name for p in DATA.glob("*.tsp")) == sorted(SUMS)
    assert len(SUMS) == 18
    provenance = (DATA / "PROVENANCE.md").read_text()
    for name, digest in SUMS.items():
        assert hashlib.sha256((DATA / name).read_bytes()).hexdigest() == digest, f"{name} was changed"
        stem = name.removesuffix(".tsp")
        row = re.search(rf"^\| {stem} \| (\d+) \| (\d+) \| `{digest}` \|", provenance, re.M)
        assert row is not None, f"PROVENANCE.md has no row for {stem} with its SHA-256"
        assert int(row.group(2)) == tsplib.TSPLIB_OPTIMA[stem]


@pytest.mark.parametrize("name", sorted(SUMS))
def test_stored_file_is_complete(name):
    lines = (DATA / name).read_text().splitlines()
    header = dict(line.split(" : ", 1) for line in lines[: lines.index("NODE_COORD_SECTION")])
    coords = lines[lines.index("NODE_COORD_SECTION") + 1 : -1]
    assert lines[-1] == "EOF"
    assert header["NAME"] == name.removesuffix(".tsp") and header["EDGE_WEIGHT_TYPE"] == "EUC_2D"
    n = int(header["DIMENSION"])
    assert [int(c.split()[0]) for c in coords] == list(range(1, n + 1))
    assert all(len(c.split()) == 3 for c in coords)
    _, d = tsplib.read_tsplib(DATA / name)
    assert d.shape == (n, n) and np.array_equal(d, d.T) and not d.diagonal().any()
    assert (d[~np.eye(n, dtype=bool)] >= 0).all() and np.array_equal(d, np.round(d))


def _write(tmp_path: Path, kind: str, xy: list[tuple[float, float]]) -> Path:
    path = tmp_path / "t.tsp"
    body = [f"{i} {x} {y}" for i, (x, y) in enumerate(xy, 1)]
    path.write_text(
        "\n".join([f"DIMENSION : {len(xy)}", f"EDGE_WEIGHT_TYPE : {kind}", "NODE_COORD_SECTION", *body, "EOF"])
    )
    return path


def test_tsplib_rounding_rules(tmp_path):
    # EUC_2D: nint(x) = (int)(x + 0.5), so a distance of exactly 2.5 is 3 (not 2, as round-half-even gives)
    assert tsplib.read_tsplib(_write(tmp_path, "EUC_2D", [(0, 0), (1.5, 2.0)]))[1][0, 1] == 3
    # ATT: r = sqrt(100 / 10) = 3.16, nint(r) = 3 < r, so the distance is 4
    assert tsplib.read_tsplib(_write(tmp_path, "ATT", [(0, 0), (10, 0)]))[1][0, 1] == 4
    assert tsplib.read_tsplib(_write(tmp_path, "CEIL_2D", [(0, 0), (3, 4.1)]))[1][0, 1] == 6
    # a file with fewer coordinate lines than its DIMENSION is refused in one line
    short = _write(tmp_path, "EUC_2D", [(0, 0), (1, 1)])
    short.write_text(short.read_text().replace("DIMENSION : 2", "DIMENSION : 3"))
    with pytest.raises(SystemExit, match="DIMENSION 3 but 2 coordinate lines"):
        tsplib.read_tsplib(short)


def test_fast_tsp_case_conversion_keeps_the_text_and_checks_the_optimum():
    case = b"426 511\n2\n37.0 52.0\n49.0 49.0\n"
    text = tsplib.fast_tsp_case_text("eil51", case)
    assert text.splitlines()[-3:] == ["1 37.0 52.0", "2 49.0 49.0", "EOF"]
    with pytest.raises(SystemExit, match="states optimum 425"):
        tsplib.fast_tsp_case_text("eil51", case.replace(b"426", b"425"))


def test_tsp_bc_proves_the_published_optimum_of_berlin52():
    _, d = tsplib.read_tsplib(DATA / "berlin52.tsp")
    res = run_solve(
        make_instance(d, d, name="berlin52", warn_triangle=False), "tsp-bc", "highs", weights=(1, 0), time_limit_s=60
    )
    assert res.status == "optimal", res.message
    assert res.checker["agrees"]
    assert res.trips is not None and len(res.trips) == 1 and sorted(res.trips[0]) == list(range(1, 52))
    assert tsplib.tour_length(d, [0, *res.trips[0]]) == res.energy_j == tsplib.TSPLIB_OPTIMA["berlin52"] == 7542
