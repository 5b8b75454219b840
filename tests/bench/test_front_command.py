"""``uavbench front`` as a user meets it: the JSON contract, exit codes, one clear line on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from uavbench.instances.evaluation import evaluate
from uavbench.instances.fileformat import load


def run(*args: str, code: int | None = 0) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=300)
    if code is not None:
        assert proc.returncode == code, (proc.returncode, proc.stdout, proc.stderr)
    return proc


def error_line(proc: subprocess.CompletedProcess[str]) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "HiGHS" not in ln and "THIRD_PARTY" not in ln]
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture(scope="module")
def k6(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("front") / "k6.json"
    run("generate", "-K", "6", "--seed", "2", "-o", str(path))
    return path


def check_contract(data: dict, instance_path: Path) -> None:
    for key in ("method", "complete", "time_s", "points", "status", "formulation", "solver"):
        assert key in data
    inst = load(instance_path)
    energies = [p["energy_j"] for p in data["points"]]
    assert energies == sorted(energies)
    aois = [p["avg_aoi_s"] for p in data["points"]]
    assert aois == sorted(aois, reverse=True)  # a front: AoI falls as energy rises
    for p in data["points"]:
        ev = evaluate(inst, p["trips"])
        assert ev.energy_j == pytest.approx(p["energy_j"], rel=1e-9)
        assert ev.avg_aoi_s == pytest.approx(p["avg_aoi_s"], rel=1e-9)


def test_epsilon_and_weighted_sum_json(k6):
    exact = json.loads(run("front", str(k6), "--method", "epsilon", "--json").stdout)
    check_contract(exact, k6)
    assert exact["method"] == "epsilon" and exact["complete"] is True and exact["formulation"] == "dp"
    ws = json.loads(run("front", str(k6), "--method", "weighted-sum", "--json").stdout)
    check_contract(ws, k6)
    assert ws["complete"] is False
    assert 1 < len(ws["points"]) < len(exact["points"])
    exact_pts = {(round(p["energy_j"], 6), round(p["avg_aoi_s"], 6)) for p in exact["points"]}
    assert {(round(p["energy_j"], 6), round(p["avg_aoi_s"], 6)) for p in ws["points"]} <= exact_pts


def test_epsilon_over_milp_matches_dp(k6):
    milp = json.loads(run("front", str(k6), "-m", "epsilon", "-f", "flow-strong", "-s", "highs", "--json").stdout)
    dp = json.loads(run("front", str(k6), "-m", "pareto-dp", "--json").stdout)
    assert milp["complete"] and dp["complete"] and milp["solver"] == "highs"
    assert [p["energy_j"] for p in milp["points"]] == pytest.approx([p["energy_j"] for p in dp["points"]], rel=1e-7)
    assert [p["avg_aoi_s"] for p in milp["points"]] == pytest.approx([p["avg_aoi_s"] for p in dp["points"]], rel=1e-7)


def test_time_limit_prints_partial_front_and_exits_3(tmp_path):
    path = tmp_path / "k8.json"
    run("generate", "-K", "8", "--seed", "1", "-o", str(path))
    proc = run("front", str(path), "-m", "epsilon", "-f", "flow", "--time-limit", "1", "--json", code=3)
    data = json.loads(proc.stdout)
    assert data["complete"] is False and data["status"] == "time_limit"
    check_contract(data, path)
    assert "time limit" in error_line(proc)


def test_text_output_and_plot(k6, tmp_path):
    png = tmp_path / "front.png"
    proc = run("front", str(k6), "-m", "weighted-sum", "--lambda-step", "0.1", "--plot", str(png))
    assert "weighted-sum front over dp" in proc.stdout
    assert png.stat().st_size > 1000


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["-f", "nosuch"], "unknown formulation"),
        (["-f", "tsp-mtz"], "energy alone"),
        (["-m", "pareto-dp", "-f", "flow"], "dynamic program only"),
        (["-f", "dp", "-s", "highs"], "needs no solver"),
        (["-m", "weighted-sum", "--lambda-step", "0.3"], "divide 1"),
        (["-f", "flow", "-s", "nosuch"], "unknown solver"),
    ],
)
def test_bad_input_is_one_line(k6, args, fragment):
    proc = run("front", str(k6), *args, code=2)
    assert fragment in error_line(proc)


def test_missing_file(tmp_path):
    proc = run("front", str(tmp_path / "none.json"), code=2)
    error_line(proc)


def test_method_exact_keeps_the_contract_and_claims_completeness(k6: Path) -> None:
    data = json.loads(run("front", str(k6), "--method", "exact", "--json").stdout)
    check_contract(data, k6)
    assert data["method"] == "exact" and data["complete"] is True
    assert data["extra"]["exact_route"] == "pareto-dp"
    assert "lower_bound_set" not in data and "hv_gap" not in data


def test_method_exact_cut_short_above_the_dp_says_how_far_it_is(tmp_path: Path) -> None:
    path = tmp_path / "k16.json"
    run("generate", "-K", "16", "--seed", "1", "--preset", "paper", "-o", str(path))
    proc = run("front", str(path), "--method", "exact", "--time-limit", "8", "--json", code=3)
    data = json.loads(proc.stdout)
    check_contract(data, path)
    assert data["complete"] is False and data["extra"]["exact_route"] == "two-phase"
    assert "time limit" in error_line(proc)
    if len(data["points"]) >= 2:  # both extremes found: exact where closed, bounded where open
        assert 0.0 < data["hv_gap"] < 1.0 and data["extra"]["open_stretches"] >= 1
        verts = data["lower_bound_set"]
        assert [v[0] for v in verts] == sorted(v[0] for v in verts)
        ends = data["points"][0], data["points"][-1]
        assert verts[0] == pytest.approx([ends[0]["energy_j"], ends[0]["avg_aoi_s"]])
        assert verts[-1] == pytest.approx([ends[1]["energy_j"], ends[1]["avg_aoi_s"]])
    else:
        assert "hv_gap" not in data


def test_method_certified_at_small_k_is_the_exact_front_with_gap_zero(k6: Path) -> None:
    data = json.loads(run("front", str(k6), "--method", "certified", "--time-limit", "20", "--json").stdout)
    check_contract(data, k6)
    assert data["method"] == "certified" and data["status"] == "certified"
    assert data["formulation"] == "two-phase + fill" and data["complete"] is True
    assert data["hv_gap"] == pytest.approx(0.0, abs=1e-9)
    exact = json.loads(run("front", str(k6), "--method", "pareto-dp", "--json").stdout)
    got = [[p["energy_j"], p["avg_aoi_s"]] for p in data["points"]]
    assert len(got) == len(exact["points"])
    for mine, ref in zip(got, exact["points"], strict=True):
        assert mine == pytest.approx([ref["energy_j"], ref["avg_aoi_s"]], rel=1e-7)
    assert data["solver"] == "highs"  # the default MILP solver of its exact stage


def test_method_certified_above_the_exact_stage_adds_the_lower_bound_set_and_gap(tmp_path: Path) -> None:
    path = tmp_path / "k30.json"
    run("generate", "-K", "30", "--seed", "1", "--preset", "paper", "-o", str(path))
    data = json.loads(run("front", str(path), "--method", "certified", "--time-limit", "4", "--json").stdout)
    check_contract(data, path)
    assert data["method"] == "certified" and data["complete"] is False and data["status"] == "certified"
    assert data["formulation"] == "heuristic"
    if "hv_gap" in data:
        assert isinstance(data["hv_gap"], float) and 0.0 <= data["hv_gap"] < 1.0
        verts = data["lower_bound_set"]
        assert verts and all(len(v) == 2 for v in verts)
        assert [v[0] for v in verts] == sorted(v[0] for v in verts)
    else:  # a loaded machine: the bounds at both ends did not finish in 4 s
        assert "no lower bound set" in data["message"]
    assert data["time_s"] <= 4.0 + 3.0


def test_certified_on_a_solver_without_integer_programs_is_one_line(k6: Path) -> None:
    line = error_line(run("front", str(k6), "--method", "certified", "--time-limit", "3", "-s", "clarabel", code=2))
    assert "certified" in line and "integer programs" in line


def test_exact_with_a_formulation_is_one_line(k6: Path) -> None:
    line = error_line(run("front", str(k6), "--method", "exact", "-f", "flow", code=2))
    assert "drop --formulation" in line
