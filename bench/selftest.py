"""The README's test command (after its install): the static checks, the unit tests, then the
performance gates.

The static checks (:data:`STATIC`: ruff check, ruff format --check, mypy over the package) come first,
as the pre-commit hooks run them (``.pre-commit-config.yaml``); the unit tests and the gates are each a
pytest session of their own. Every part runs from the repository root whatever the earlier ones give,
so a formatting slip does not hide a failing test, nor a failing test a performance regression. Each
part's exit status and wall time are printed, then one summary line naming the parts that failed, and
the command exits 0 only when every part exited 0: pytest's status 5 ("no tests collected") is a
failure here like any other non-zero status. CI (``.ci/run``)
runs this in a brand-new virtual environment with ``UAVBENCH_PERF_STRICT=1``, so that a skipped
gate fails too (``bench/perf/README.md``).
"""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: (name, python arguments) of the static checks, run before the tests (tools pinned in constraints.txt)
STATIC: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("ruff check", ("-m", "ruff", "check", "--no-cache", ".")),
    ("ruff format", ("-m", "ruff", "format", "--check", "--no-cache", ".")),
    # the package as tools see it: the uavbench/ symlink tree ([tool.mypy] in pyproject.toml)
    ("mypy", ("-m", "mypy")),
)

#: (name, pytest arguments) of the two test parts
PARTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # two worker processes (the machine's 2 cores), each test file on one of them: most of the time of
    # the unit tests is spent waiting on real subprocesses (CLI runs, matrix workers, Dask)
    ("unit tests", ("-n", "2", "--dist", "loadfile")),
    (
        "perf gates",
        (
            "tests/perf",
            "--benchmark-compare=bench/perf/baselines/timings.json",
            "--benchmark-compare-fail=min:60%",
            "--benchmark-columns=min,median,max,rounds",
        ),
    ),
)


def run_parts(parts: Sequence[tuple[str, Sequence[str]]], cwd: Path = ROOT) -> int:
    """Run each part as ``python <args>`` (all of them, whatever the earlier ones give); 0 if all passed."""
    results: list[tuple[str, int, float]] = []
    for name, args in parts:
        now = time.strftime("%H:%M:%S UTC", time.gmtime())
        print(f"uavbench selftest: {name} (from {now}): {' '.join(['python', *args])}", flush=True)
        start = time.perf_counter()
        code = subprocess.run([sys.executable, *args], cwd=cwd, check=False).returncode
        results.append((name, code, time.perf_counter() - start))
    for name, code, seconds in results:
        verdict = "passed" if code == 0 else ("FAILED: no tests collected" if code == 5 else "FAILED")
        print(f"uavbench selftest: {name} {verdict} (exit {code}) in {seconds:.0f} s", flush=True)
    failed = [name for name, code, _ in results if code != 0]
    if failed:
        print(f"uavbench selftest: FAILED: {len(failed)} of {len(results)} parts ({', '.join(failed)})", flush=True)
        return 1
    print(f"uavbench selftest: all {len(results)} parts passed", flush=True)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    if list(argv if argv is not None else sys.argv[1:]):
        print("uavbench selftest: error: takes no arguments (run pytest itself for a part)", file=sys.stderr)
        return 2
    if not (ROOT / "tests" / "perf").is_dir():
        print(
            f"uavbench selftest: error: no tests/ and tests/perf/ under {ROOT}: run it from a checkout "
            "installed with pip install -e",
            file=sys.stderr,
        )
        return 2
    if not (ROOT / "uavbench").is_dir():
        print(
            f"uavbench selftest: error: {ROOT / 'uavbench'} is not the symlink to bench/ that the static checks "
            "read: check out with symlinks (git config core.symlinks true; README, Development)",
            file=sys.stderr,
        )
        return 2
    return run_parts([*STATIC, *((name, ("-m", "pytest", *args)) for name, args in PARTS)])


if __name__ == "__main__":
    sys.exit(main())
