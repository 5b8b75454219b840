"""The layout that tools can follow: the user's folders (bench, formulations, instances, reports) stay
where they are, and the ``uavbench`` symlink tree (``uavbench -> bench``, ``bench/formulations ->
../formulations``, ...) is the package as the wheel installs it, so mypy (``mypy -p uavbench``), IDEs
and import-graph tools resolve every first-party import to a file, and each file is seen once."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
LINKS = {
    "uavbench": "bench",
    "bench/formulations": "../formulations",
    "bench/instances": "../instances",
    "bench/reports": "../reports",
}


def _package_files() -> list[Path]:
    return sorted(
        Path(folder) / name
        for folder, _, files in os.walk(ROOT / "uavbench", followlinks=True)
        if "benchmarks" not in Path(folder).parts and "__pycache__" not in Path(folder).parts
        for name in files
        if name.endswith(".py")
    )


def _first_party_imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names if a.name.split(".")[0] == "uavbench"]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and (node.module or "").split(".")[0] == "uavbench":
            assert node.module is not None
            names += [node.module] + [f"{node.module}.{a.name}" for a in node.names]
    return names


def _resolves(name: str) -> bool:
    base = ROOT.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def test_the_links_point_at_the_users_folders():
    for link, target in LINKS.items():
        path = ROOT / link
        assert path.is_symlink() and os.readlink(path) == target, f"{link} should be a symlink to {target}"
        assert path.resolve() == (path.parent / target).resolve()


def test_every_first_party_import_resolves_to_a_file_of_the_tree_and_each_file_is_seen_once():
    files = _package_files()
    assert len({f.resolve() for f in files}) == len(files) > 100
    unresolved, resolved = [], 0
    for path in files:
        for name in _first_party_imports(path):
            # "from uavbench.x import y": y is a module or a name of the module uavbench.x
            module = name if _resolves(name) else name.rpartition(".")[0]
            if _resolves(module):
                resolved += 1
            else:
                unresolved.append(f"{path.relative_to(ROOT)}: {name}")
    assert not unresolved and resolved > 250


def test_mypy_checks_the_package_with_first_party_imports_resolved():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mypy"]
    assert config["packages"] == ["uavbench"] and config["mypy_path"] == "." and config["check_untyped_defs"]
    assert "ignore_missing_imports" not in config  # only per third-party module:
    for override in config["overrides"]:
        assert not any(m.split(".")[0] in ("uavbench", "bench", "formulations") for m in override["module"])


def test_ruff_sees_each_file_once_not_through_the_links():
    out = subprocess.run(
        [sys.executable, "-m", "ruff", "check", "--show-files", "."],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    files = [Path(p) for p in out if p.endswith(".py")]
    assert files and len({f.resolve() for f in files}) == len(files)
    assert not [f for f in files if f.relative_to(ROOT).parts[0] == "uavbench"]
    assert not [p for p in (ROOT / "tests").rglob("*") if p.is_symlink()]  # pytest collects tests/ only
