"""The fork server starts in a neutral directory with a clean sys.path: a folder named ``uavbench``
in the user's working directory is not imported by the workers in place of the installed package."""

from __future__ import annotations

import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from uavbench.matrix import sysinfo

CONFIG = """
name = "cwd"
time_limit_s = 20
grace_s = 5
lambdas = [0.5]
routes = ["dp", "flow-strong/highs"]

[[instances]]
name = "tiny"
sensors = 4
seeds = [1, 2]
"""


def _console_script() -> str | None:
    """The installed ``uavbench`` command: unlike ``python -m``, it does not put the working
    directory on the runner's own sys.path, as a user's shell would run it."""
    here = Path(sys.executable).with_name("uavbench")
    return str(here) if here.is_file() else shutil.which("uavbench")


def test_a_uavbench_folder_in_the_working_directory_does_not_reach_the_workers(tmp_path):
    script = _console_script()
    if script is None:
        pytest.skip("the uavbench console script is not installed")
    (tmp_path / "uavbench").mkdir()  # an empty folder: a namespace package if cwd were on sys.path
    (tmp_path / "small.toml").write_text(CONFIG)
    proc = subprocess.run(
        [script, "run", "small.toml", "--db", "cwd.db", "-q"], cwd=tmp_path, capture_output=True, text=True, timeout=180
    )
    assert proc.returncode == 0, proc.stderr
    assert "differs" not in proc.stdout + proc.stderr and "warning" not in proc.stderr.lower()
    con = sqlite3.connect(tmp_path / "cwd.db")
    try:
        got = con.execute(
            "SELECT formulation, instance_name, status, objective, worker_code_revision FROM cells"
        ).fetchall()
    finally:
        con.close()
    assert len(got) == 4
    assert {rev for *_, rev in got} == {sysinfo.code_revision()}  # the workers ran this very source
    assert {status for _, _, status, _, _ in got} == {"optimal"}
    by_instance: dict[str, dict[str, float]] = {}
    for form, name, _, objective, _ in got:
        by_instance.setdefault(name, {})[form] = objective
    for objectives in by_instance.values():  # the exact DP and the MILP agree
        assert objectives["dp"] == pytest.approx(objectives["flow-strong"], rel=1e-6)
