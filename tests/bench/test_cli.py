"""The command line as a user meets it: real processes, one clear line on bad input, exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.reference_data import BENDERS_CASE

REFERENCE = BENDERS_CASE


def run(*args: str, check_code: int | None = 0) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=300)
    if check_code is not None:
        assert proc.returncode == check_code, (proc.returncode, proc.stdout, proc.stderr)
    return proc


def assert_one_clear_line(proc: subprocess.CompletedProcess[str], fragment: str) -> None:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "HiGHS" not in ln and "THIRD_PARTY" not in ln]
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


@pytest.fixture(scope="module")
def instance_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "k6.json"
    run("generate", "--sensors", "6", "--seed", "3", "-o", str(path))
    return path


def test_generate_is_deterministic(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    run("generate", "-K", "5", "--seed", "9", "--layout", "clustered", "--speed", "ME", "-o", str(a))
    run("generate", "-K", "5", "--seed", "9", "--layout", "clustered", "--speed", "ME", "-o", str(b))
    assert a.read_bytes() == b.read_bytes()
    assert json.loads(a.read_text())["layout"]["params"]["speed_mps"] == 10.2


def test_solve_json_contract(instance_file):
    proc = run(
        "solve", str(instance_file), "--formulation", "flow-strong", "--solver", "highs", "--lambda", "0.5", "--json"
    )
    data = json.loads(proc.stdout)  # stdout holds the JSON alone (no solver banner)
    for key in (
        "status",
        "objective",
        "bound",
        "gap",
        "energy_j",
        "avg_aoi_s",
        "trips",
        "solve_time_s",
        "build_time_s",
        "formulation",
        "solver",
        "normalisation",
    ):
        assert key in data
    assert data["status"] == "optimal"
    assert set(data["normalisation"]) >= {"e_min", "e_max", "a_min", "a_max"}
    assert sorted(s for t in data["trips"] for s in t) == list(range(1, 7))
    dp = json.loads(run("solve", str(instance_file), "-f", "dp", "--lambda", "0.5", "--json").stdout)
    assert dp["objective"] == pytest.approx(data["objective"], rel=1e-6)


def test_check_command_recomputes(instance_file):
    proc = run("solve", str(instance_file), "-f", "dp", "--weights", "1,30", "--json")
    data = json.loads(proc.stdout)
    trips = ";".join(",".join(map(str, t)) for t in data["trips"])
    checked = json.loads(run("check", str(instance_file), "--trips", trips).stdout)
    assert checked["energy_j"] == pytest.approx(data["energy_j"], rel=1e-12)


def test_import_dat_and_reference_optimum(tmp_path):
    out = tmp_path / "ref.json"
    run("import-dat", str(REFERENCE / "T_coef.dat"), str(REFERENCE / "E_coef.dat"), "-o", str(out))
    data = json.loads(run("solve", str(out), "-f", "flow-strong", "-s", "highs", "--weights", "1,1", "--json").stdout)
    assert data["objective"] == pytest.approx(895.2498744759, rel=1e-9)


def test_export_mps_solves_to_same_optimum(tmp_path, instance_file):
    import highspy

    mps = tmp_path / "m.mps"
    run("export-mps", str(instance_file), "-f", "flow", "--weights", "1,30", "-o", str(mps))
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.readModel(str(mps))
    h.run()
    dp = json.loads(run("solve", str(instance_file), "-f", "dp", "--weights", "1,30", "--json").stdout)
    assert h.getInfo().objective_function_value == pytest.approx(dp["objective"], rel=1e-6)


def test_solvers_listing():
    rows = json.loads(run("solvers", "--json").stdout)
    names = {r["name"]: r for r in rows}
    assert names["highs"]["available"] and "mip" in names["highs"]["capabilities"]
    assert "gurobi" in names


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["solve", "{inst}", "-f", "flow", "-s", "nosuch", "--lambda", "0.5"], "unknown solver 'nosuch'"),
        (["solve", "{inst}", "-f", "nosuch", "-s", "highs", "--lambda", "0.5"], "unknown formulation 'nosuch'"),
        (["solve", "{inst}", "-f", "flow", "-s", "highs", "--lambda", "1.5"], "lambda must lie in [0, 1]"),
        (["solve", "{inst}", "-f", "flow", "--lambda", "0.5"], "needs a solver"),
        (["solve", "{inst}", "-f", "flow", "-s", "highs", "--weights", "0,0"], "at least one objective weight"),
        (["solve", "/nonexistent.json", "-f", "dp", "--lambda", "0.5"], "cannot read instance file"),
        (["solve", "{bad}", "-f", "dp", "--lambda", "0.5"], "not square"),
        (["import-dat", "/nonexistent", "/nonexistent", "-o", "/tmp/x.json"], "cannot read coefficient file"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(tmp_path, instance_file, args, fragment):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"time_s": [[0, 1, 2], [1, 0, 1]], "energy_j": [[0, 1, 2], [1, 0, 1]]}))
    argv = [a.format(inst=instance_file, bad=bad) for a in args]
    proc = run(*argv, check_code=2)
    assert_one_clear_line(proc, fragment)


def test_dp_too_large_is_not_applicable(tmp_path):
    big = tmp_path / "k20.json"
    run("generate", "-K", "20", "-o", str(big))
    proc = run("solve", str(big), "-f", "dp", "--weights", "1,1", check_code=2)
    assert_one_clear_line(proc, "limited to K <= 16")


def test_time_limit_is_one_line_and_exit_3(tmp_path):
    big = tmp_path / "k25.json"
    run("generate", "-K", "25", "--seed", "1", "-o", str(big))
    proc = run(
        "solve", str(big), "-f", "flow", "-s", "highs", "--weights", "1,30", "--time-limit", "1", "--json", check_code=3
    )
    assert_one_clear_line(proc, "time limit of 1 s reached")
    data = json.loads(proc.stdout)
    assert data["status"] == "time_limit"
    assert data["trips"] is None or data["gap"] is not None


def test_demo_runs_and_routes_agree():
    proc = run("demo", "--sensors", "6")
    assert "exact routes agree: yes" in proc.stdout
