"""Quiet output: without --verbose nothing but uavbench's own lines reaches the terminal, with
--verbose what the solvers print shows on stderr. The real CLI, each command in a fresh process
(HiGHS prints its banner only on the first Highs() of a process)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

#: what the solvers print from native code when nothing captures it (seen before issue 12)
SOLVER_NOISE = re.compile(
    r"Running HiGHS|THIRD_PARTY_NOTICES|Hessian has dimension|SCIPcatchEvent|ERROR|HighsSparseMatrix"
)


def uavbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("UAVBENCH_SOLVER_OUTPUT", "UAVBENCH_DEBUG")}
    return subprocess.run(
        [sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, cwd=cwd, timeout=300, env=env
    )


def assert_only_uavbench(proc: subprocess.CompletedProcess[str]) -> None:
    assert not SOLVER_NOISE.search(proc.stdout), proc.stdout
    assert not SOLVER_NOISE.search(proc.stderr), proc.stderr
    foreign = [line for line in proc.stderr.splitlines() if line.strip() and not line.startswith("uavbench:")]
    assert foreign == [], proc.stderr


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("quiet")
    proc = uavbench("generate", "--sensors", "5", "--seed", "1", "-o", "k5.json", cwd=path)
    assert proc.returncode == 0, proc.stderr
    assert_only_uavbench(proc)
    return path


# each of these printed a solver's banner, "Hessian ..." or MathOpt's ERROR lines before
QUIET_CASES = {
    "export-mps": ["export-mps", "k5.json", "-f", "flow-strong", "--lambda", "0.5", "-o", "k5.mps"],
    "solve highs --json": ["solve", "k5.json", "-f", "flow-strong", "-s", "highs", "--weights", "1,30", "--json"],
    "solve position-rcf": ["solve", "k5.json", "-f", "position-rcf", "-s", "highs", "--weights", "1,30"],
    "solve pyomo-highs": ["solve", "k5.json", "-f", "flow-strong", "-s", "pyomo-highs", "--weights", "1,30"],
    "solve mathopt-scip lazy": ["solve", "k5.json", "-f", "benders-bc", "-s", "mathopt-scip", "--weights", "1,30"],
}


@pytest.mark.parametrize("case", list(QUIET_CASES))
def test_command_prints_only_uavbench_output(case: str, workdir: Path) -> None:
    proc = uavbench(*QUIET_CASES[case], cwd=workdir)
    assert proc.returncode == 0, proc.stderr
    assert_only_uavbench(proc)
    if "--json" in QUIET_CASES[case]:
        assert json.loads(proc.stdout)["status"] == "optimal"


def test_verbose_shows_the_solver_output_on_stderr(workdir: Path) -> None:
    # a solve logs in every highspy version (the banner on Highs() alone went away in 1.16.1)
    proc = uavbench(
        "--verbose", "solve", "k5.json", "-f", "flow-strong", "-s", "highs", "--weights", "1,30", "--json", cwd=workdir
    )
    assert proc.returncode == 0
    assert "Running HiGHS" in proc.stderr and "Running HiGHS" not in proc.stdout
    assert json.loads(proc.stdout)["status"] == "optimal"
    proc = uavbench(
        "solve",
        "k5.json",
        "-f",
        "benders-bc",
        "-s",
        "mathopt-scip",
        "--weights",
        "1,30",
        "--verbose",
        "--json",
        cwd=workdir,
    )
    assert proc.returncode == 0
    assert "SCIPcatchEvent" in proc.stderr
    assert json.loads(proc.stdout)["status"] == "optimal"  # stdout stays the result alone
