"""What a stored result needs to be trusted later: the machine, the packages, the code's revision."""

from __future__ import annotations

import functools
import hashlib
import importlib.metadata
import importlib.util
import os
import platform
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

#: the distributions whose versions go with every stored cell
PACKAGES = (
    "uavbench",
    "numpy",
    "scipy",
    "highspy",
    "pyscipopt",
    "ortools",
    "pulp",
    "pyomo",
    "cvxpy",
    "clarabel",
    "ecos",
    "scs",
    "osqp",
    "gurobipy",
    "dask",
    "distributed",
)
#: the project's packages whose source makes up the code revision
SOURCE_PACKAGES = (
    "uavbench",
    "uavbench.instances",
    "uavbench.formulations",
    "uavbench.formulations.solvers",
    "uavbench.reports",
    "uavbench.matrix",
)


def versions_of(names: tuple[str, ...]) -> dict[str, str | None]:
    """Installed version of each distribution, None where it is not installed."""
    out: dict[str, str | None] = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = None
    return out


@functools.lru_cache(maxsize=1)
def package_versions() -> dict[str, str | None]:
    return versions_of(PACKAGES)


def _package_dirs() -> list[Path]:
    dirs: list[Path] = []
    for name in SOURCE_PACKAGES:
        try:
            spec = importlib.util.find_spec(name)
        except ModuleNotFoundError:
            continue
        if spec is not None and spec.submodule_search_locations:
            dirs.extend(Path(p) for p in spec.submodule_search_locations)
    return dirs


@functools.lru_cache(maxsize=1)
def source_hash() -> str:
    """SHA-256 over the project's Python source (the files that decide what a cell computes)."""
    digest = hashlib.sha256()
    seen: set[Path] = set()
    for directory in _package_dirs():
        for path in sorted(directory.glob("*.py")):
            real = path.resolve()
            if real in seen:
                continue
            seen.add(real)
            # named by the real file: the same hash through the uavbench/ symlink tree (a checkout's
            # root on sys.path) and through the installed mapping of the top-level folders
            digest.update(f"{real.parent.name}/{real.name}\0".encode())
            digest.update(path.read_bytes())
            digest.update(b"\0")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def git_revision() -> str | None:
    """The project's git commit (with ``-dirty`` if tracked files differ from it), or None."""
    dirs = _package_dirs()
    if not dirs:
        return None
    cwd = dirs[0]
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return sha.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def code_revision() -> str:
    """What "the same code" means for resuming: the hash of the project's source files."""
    return "src-" + source_hash()[:16]


@functools.lru_cache(maxsize=1)
def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def machine_info() -> dict[str, Any]:
    """The machine a cell ran on."""
    return {
        "hostname": socket.gethostname(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "usable_cores": usable_cores(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
