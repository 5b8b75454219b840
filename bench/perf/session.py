"""What one run of the performance suite shares between its tests (held by ``conftest.py``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import NoReturn

from uavbench.perf.registry import ALL_PACKAGES, BenchSpec, Measurement, package_versions, resolve
from uavbench.perf.workcounts import WORKCOUNTS_PATH, load_baseline


@dataclass
class PerfSession:
    slower: bool = False
    record: Path | None = None
    strict_versions: bool = False
    #: why the OpenBLAS kernel is not the baseline's (uavbench.perf.blas.pin), or None
    blas_unpinned: str | None = None
    baseline_path: Path = WORKCOUNTS_PATH
    #: spec name -> its measurement (filled by the timing test, reused by the work-count test)
    measured: dict[str, Measurement] = field(default_factory=dict)
    #: spec name -> the reference unit (s) its timing was divided by
    units: dict[str, float] = field(default_factory=dict)
    versions: dict[str, str | None] = field(default_factory=lambda: package_versions(ALL_PACKAGES))
    #: test id -> why that gate was not compared (listed loudly at the end of the session)
    skipped: dict[str, str] = field(default_factory=dict)
    _baseline: dict[str, object] | None = None

    def skip(self, gate: str, why: str) -> NoReturn:
        """Skip a gate, saying so at the end of the session; in strict mode fail it instead."""
        import pytest

        if self.strict_versions:
            pytest.fail(f"{gate}: not compared, which fails in strict mode: {why}", pytrace=False)
        self.skipped[gate] = why
        pytest.skip(why)

    def spec(self, name: str) -> BenchSpec:
        return resolve(name, self.slower)

    def baseline(self) -> dict[str, object]:
        """The committed work-count baseline (read once; raises BaselineError)."""
        if self._baseline is None:
            self._baseline = load_baseline(self.baseline_path)
        return self._baseline
