"""Solvers and formulations from other installed packages (entry points, ``uavbench.formulations.plugins``).

The example plugin ``examples/plugin-solver`` (a real package: an adapter over ``scipy.optimize.milp``)
is installed with pip into a temporary folder, which child interpreters put first on ``sys.path``
(``PYTHONPATH``; no ``.pth`` file and no change to this environment): there its entry point makes
the solver conformance suite and ``uavbench solve -s scipy-milp`` find it. A broken plugin is an
installed distribution's metadata (a ``.dist-info`` folder, what pip writes) naming modules that do
not exist: it costs one clear line, never a traceback.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "plugin-solver"


def _run(args: list[str], site: Path, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(site))
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True, text=True, check=False)


@pytest.fixture(scope="module")
def plugin_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The example plugin installed (pip, no dependencies, no build isolation) into a folder of its own."""
    tmp = tmp_path_factory.mktemp("plugin")
    source = tmp / "plugin-solver"
    shutil.copytree(EXAMPLE, source, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    site = tmp / "site"
    cmd = [
        sys.executable,
        "-m",
        "pip",
        "install",
        "-q",
        "--no-deps",
        "--no-build-isolation",
        "--target",
        str(site),
        str(source),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert (site / "uavbench_scipy_milp").is_dir()
    return site


@pytest.fixture(scope="module")
def broken_site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    site = tmp_path_factory.mktemp("broken")
    info = site / "uavbench_broken_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: uavbench-broken-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(
        "[uavbench.solvers]\nbroken = no_such_module_xyz:Adapter\n\n"
        "[uavbench.formulations]\nbroken-model = no_such_module_xyz:Model\nnot-a-class = json:dumps\n"
    )
    return site


@pytest.fixture(scope="module")
def instance_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("instance") / "k6.json"
    proc = subprocess.run(
        [sys.executable, "-m", "uavbench", "generate", "--sensors", "6", "--seed", "3", "-o", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return path


def test_the_plugin_passes_the_solver_conformance_suite(plugin_site: Path) -> None:
    suite = "tests/formulations/solvers/test_conformance.py"
    proc = _run(
        ["-m", "pytest", suite, "-k", "scipy-milp", "-q", "-p", "no:cacheprovider", "-n", "0"], plugin_site, ROOT
    )
    assert proc.returncode == 0, proc.stdout[-3000:]
    passed = re.search(r"(\d+) passed", proc.stdout)
    assert passed and int(passed.group(1)) >= 8 and "failed" not in proc.stdout.splitlines()[-1]


def test_the_cli_solves_with_the_plugin_and_agrees_with_highs(plugin_site: Path, instance_file: Path) -> None:
    results = {}
    for solver in ("scipy-milp", "highs"):
        args = [
            "-m",
            "uavbench",
            "solve",
            str(instance_file),
            "-f",
            "flow",
            "-s",
            solver,
            "--weights",
            "1,30",
            "--json",
        ]
        proc = _run(args, plugin_site, instance_file.parent)
        assert proc.returncode == 0, proc.stderr
        results[solver] = json.loads(proc.stdout)
    plugin, highs = results["scipy-milp"], results["highs"]
    assert plugin["solver"] == "scipy-milp" and plugin["status"] == "optimal"
    assert plugin["objective"] == pytest.approx(highs["objective"], rel=1e-7)  # both optimal, checked routes
    listing = _run(["-m", "uavbench", "solvers"], plugin_site, instance_file.parent).stdout
    assert re.search(r"^scipy-milp +\d", listing, flags=re.M)


def test_without_the_plugin_its_name_is_unknown_in_one_line(instance_file: Path, tmp_path: Path) -> None:
    args = ["-m", "uavbench", "solve", str(instance_file), "-f", "flow", "-s", "scipy-milp", "--weights", "1,30"]
    proc = _run(args, tmp_path, tmp_path)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
    assert "unknown solver 'scipy-milp'" in proc.stderr


def test_a_broken_plugin_costs_one_line_and_never_a_traceback(broken_site: Path, instance_file: Path) -> None:
    cwd = instance_file.parent
    listing = _run(["-m", "uavbench", "solvers"], broken_site, cwd)
    assert listing.returncode == 0 and "Traceback" not in listing.stderr
    assert re.search(
        r"^broken +unavailable \(plugin 'broken' .*No module named 'no_such_module_xyz'\)", listing.stdout, flags=re.M
    )
    forms = _run(["-m", "uavbench", "formulations"], broken_site, cwd)
    assert forms.returncode == 0 and "broken-model    unavailable (plugin 'broken-model'" in forms.stdout
    assert (
        "not-a-class     unavailable (plugin 'not-a-class' (uavbench.formulations = 'json:dumps') is not a"
        in forms.stdout
    )
    for flag, name in (("-s", "broken"), ("-f", "broken-model"), ("-f", "not-a-class")):
        base = {"-s": "highs", "-f": "flow"}
        base[flag] = name
        args = ["-m", "uavbench", "solve", str(instance_file), "-f", base["-f"], "-s", base["-s"], "--weights", "1,30"]
        proc = _run(args, broken_site, cwd)
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
        assert f"plugin '{name}'" in proc.stderr
