"""The README's test command (after its install): the unit tests, then the performance gates.

Each part is a pytest session of its own, run from the repository root, and the second runs whatever
the first gives, so a failing unit test does not hide a performance regression. Each part's exit
status and wall time are printed, and the command exits 0 only when both parts exited 0: pytest's
status 5 ("no tests collected") is a failure here like any other non-zero status. CI (``.ci/run``)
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

#: (name, pytest arguments) of the two parts
PARTS: tuple[tuple[str, tuple[str, ...]], ...] = (
    # two worker processes (the machine's 2 cores), each test file on one of them: most of the time of
    # the unit tests is spent waiting on real subprocesses (CLI runs, matrix workers, Dask)
    ("unit tests", ("-n", "2", "--dist", "loadfile")),
    (
        "perf gates",
        (
            "bench/perf",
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
    return 0 if all(code == 0 for _, code, _ in results) else 1


def main(argv: Sequence[str] | None = None) -> int:
    if list(argv if argv is not None else sys.argv[1:]):
        print("uavbench selftest: error: takes no arguments (run pytest itself for a part)", file=sys.stderr)
        return 2
    if not (ROOT / "tests").is_dir() or not (ROOT / "bench" / "perf").is_dir():
        print(f"uavbench selftest: error: no tests/ and bench/perf/ under {ROOT}: run it from a checkout "
              "installed with pip install -e", file=sys.stderr)
        return 2
    return run_parts([(name, ("-m", "pytest", *args)) for name, args in PARTS])


if __name__ == "__main__":
    sys.exit(main())
