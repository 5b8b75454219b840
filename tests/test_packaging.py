"""The wheel holds the package and its data, and no tests: built once from a copy of the checkout
(``pip wheel --no-deps --no-build-isolation``, about half a minute), then installed into a folder
of its own that a child interpreter reads first (``PYTHONPATH``), away from any checkout."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", ".*_cache", ".benchmarks", "out")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "src"
    shutil.copytree(ROOT, source, symlinks=True, ignore=SKIP)  # no stale build/ of the checkout
    cmd = [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", str(source), "-w", str(tmp)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    (built,) = tmp.glob("uavbench-*.whl")
    return built


def _names(wheel: Path) -> list[str]:
    with zipfile.ZipFile(wheel) as archive:
        return archive.namelist()


def test_the_wheel_holds_no_tests_and_no_perf_gates(wheel: Path) -> None:
    names = _names(wheel)
    assert not [n for n in names if Path(n).name.startswith("test_") or Path(n).name == "conftest.py"]
    assert not [n for n in names if n.startswith(("tests/", "examples/", "uavbench/benchmarks/"))]


def test_the_wheel_holds_every_module_the_tools_see_once_and_the_data(wheel: Path) -> None:
    names = _names(wheel)
    assert len(names) == len(set(names))
    modules = {n for n in names if n.endswith(".py")}
    # the uavbench/ symlink tree that mypy and IDEs read is the package, file for file
    tree = {
        (Path(folder) / name).relative_to(ROOT).as_posix()
        for folder, subfolders, files in os.walk(ROOT / "uavbench", followlinks=True)
        if "benchmarks" not in Path(folder).parts
        for name in files
        if name.endswith(".py")
    }
    assert modules == tree
    data = {n for n in names if n.startswith("uavbench/") and not n.endswith(".py")}
    matrices = {f"uavbench/{p.name}" for p in (ROOT / "bench").glob("*.toml")}
    assert matrices and matrices <= data
    assert {"uavbench/perf/baselines/workcounts.json", "uavbench/perf/baselines/timings.json"} <= data
    assert any(n.endswith(".dist-info/entry_points.txt") for n in names)


def test_checkout_commands_refuse_in_one_line_from_the_installed_wheel(wheel: Path, tmp_path: Path) -> None:
    site = tmp_path / "site"
    cmd = [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)]
    assert subprocess.run(cmd, capture_output=True, check=False).returncode == 0
    env = dict(os.environ, PYTHONPATH=str(site))

    def run(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, *args], cwd=tmp_path, env=env, capture_output=True, text=True)

    where = run("-c", "import uavbench.formulations.solvers as s, uavbench.matrix as m; print(s.__file__, m.__file__)")
    assert where.returncode == 0 and where.stdout.count(str(site)) == 2
    for args in (("-m", "uavbench.selftest"), ("-m", "uavbench.perf.refresh", "--reason", "x")):
        proc = run(*args)
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "checkout" in proc.stderr, proc.stderr
