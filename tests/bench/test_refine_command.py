"""``uavbench refine`` end to end, through the real command line (subprocess) and its run()."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tests.reference_data import SCA_CASE
from uavbench.instances.fileformat import save
from uavbench.instances.generate import generate
from uavbench.instances.physics import UAVParams
from uavbench.instances.trajectory import PassSpec, verify_pass

REFERENCE = SCA_CASE
needs_reference = pytest.mark.skipif(not REFERENCE.is_dir(), reason="the authors' reference .mat files are absent")


def cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavbench.cli", "refine", *args], capture_output=True, text=True, timeout=300
    )


@needs_reference
def test_reference_case_json(tmp_path: Path) -> None:
    figure = tmp_path / "pass.png"
    out = cli("--reference-case", str(REFERENCE), "--solver", "ecos", "--json", "--plot", str(figure))
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in (
        "waypoints",
        "durations_s",
        "objective",
        "energy_j",
        "time_s",
        "iterations",
        "wall_time_s",
        "compile_time_s",
        "solve_time_s",
        "discretisation",
        "loose_stop",
    ):
        assert key in data
    assert data["discretisation"]["segments"] == len(data["durations_s"]) == len(data["waypoints"]) - 1
    assert data["compile_time_s"] + data["solve_time_s"] <= data["wall_time_s"]
    # recompute from the printed numbers alone, with the parameters of the .mat files
    from uavbench.reference_case import load_reference_case

    spec = load_reference_case(REFERENCE).spec
    check = verify_pass(spec, data["waypoints"], data["durations_s"])
    assert check.ok, check.failures
    assert check.objective == pytest.approx(data["objective"], rel=1e-12)
    assert check.time_s == pytest.approx(data["time_s"], rel=1e-12)
    assert figure.stat().st_size > 10_000


@needs_reference
def test_osqp_is_reported_not_applicable() -> None:
    out = cli("--reference-case", str(REFERENCE), "--solver", "osqp")
    assert out.returncode == 2
    assert "not applicable" in out.stderr and "second-order cone" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


def test_bad_inputs_are_one_line_errors(tmp_path: Path) -> None:
    for args in (
        ["--reference-case", str(tmp_path / "nowhere"), "--solver", "clarabel"],
        ["--reference-case", str(tmp_path), "--solver", "clarabel"],  # exists, no .mat files
        ["--reference-case", str(REFERENCE), "--solver", "nosuch"],
        [str(tmp_path / "missing.json"), "-f", "dp", "--lambda", "0.5", "--conic-solver", "clarabel"],
    ):
        out = cli(*args)
        assert out.returncode == 2, (args, out.stderr)
        assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr


def test_route_json(tmp_path: Path) -> None:
    inst = generate(4, seed=2)
    path = tmp_path / "k4.json"
    save(inst, path)
    figure = tmp_path / "route.png"
    out = cli(
        str(path),
        "--formulation",
        "dp",
        "--lambda",
        "0.5",
        "--conic-solver",
        "clarabel",
        "--json",
        "--plot",
        str(figure),
    )
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert {"energy_j", "avg_aoi_s"} <= set(data["before"]) and {"energy_j", "avg_aoi_s"} <= set(data["after"])
    assert data["before"]["energy_j"] == pytest.approx(data["route"]["energy_j"])
    assert data["after"]["energy_j"] < data["before"]["energy_j"]
    assert sorted(p["sensor"] for p in data["passes"]) == [1, 2, 3, 4]
    layout = inst.layout
    for p in data["passes"]:
        s = p["sensor"]
        spec = PassSpec(
            tuple(layout.sensors_xy[s - 1]),
            tuple(p["waypoints"][0]),
            tuple(p["waypoints"][-1]),
            float(layout.data_bits[s - 1]),
            UAVParams.from_dict(layout.params.to_dict()),
        )
        assert verify_pass(spec, p["waypoints"], p["durations_s"]).ok
    assert figure.stat().st_size > 10_000


def test_run_lists_conic_solvers(capsys: pytest.CaptureFixture[str]) -> None:
    from uavbench import refine_command

    parser = argparse.ArgumentParser()
    refine_command.add_arguments(parser)
    assert refine_command.run(parser.parse_args(["--list-conic-solvers", "--json"])) == 0
    rows = {r["name"]: r for r in json.loads(capsys.readouterr().out)}
    assert rows["clarabel"]["available"] and rows["ecos"]["available"] and rows["scs"]["available"]
    assert not rows["osqp"]["applicable"]
    assert np.all([isinstance(r["reason"], str) for r in rows.values()])
