"""The two gates over the registry: timings (pytest-benchmark) and work counts (exact baseline).

``test_timing`` times each spec with pytest-benchmark in reference units (the reference workload is
re-measured, untimed, before every round, and that round's time is divided by it); ``--benchmark-compare``
with ``--benchmark-compare-fail`` turns a slowdown against ``baselines/timings.json`` into a failed
session. ``test_work_counts`` compares the same spec's work counts with ``baselines/workcounts.json``
(it reuses the timed run's measurement: the counts are deterministic, so any round will do).
"""

from __future__ import annotations

import pytest
from pytest_benchmark.fixture import BenchmarkFixture

from uavbench.perf.reference import measure_unit, reference_clock, set_unit
from uavbench.perf.registry import Measurement, SpecUnavailable, measure, prepare, spec_names
from uavbench.perf.session import PerfSession
from uavbench.perf.workcounts import BaselineError, compare

pytestmark = pytest.mark.benchmark(timer=reference_clock, warmup=False)


@pytest.mark.parametrize("name", spec_names())
def test_timing(name: str, benchmark: BenchmarkFixture, perf: PerfSession) -> None:
    spec = perf.spec(name)
    try:
        run = prepare(spec)
    except SpecUnavailable as exc:
        perf.skip(f"timing {name}", str(exc))
    units: list[float] = []

    def calibrate() -> None:
        """Untimed, before every round: the reference unit that round is divided by."""
        units.append(measure_unit())
        set_unit(units[-1])

    benchmark.group = spec.kind
    measured = benchmark.pedantic(run, setup=calibrate, rounds=spec.rounds, warmup_rounds=spec.warmup_rounds)
    assert isinstance(measured, Measurement)
    perf.measured[name] = measured
    perf.units[name] = min(units)
    benchmark.extra_info.update(reference_units_s=units, spec=spec.describe(), work=measured.to_dict())


@pytest.mark.parametrize("name", spec_names())
def test_work_counts(name: str, perf: PerfSession) -> None:
    spec = perf.spec(name)
    measured = perf.measured.get(name)
    if measured is None:
        try:
            measured = measure(spec)
        except SpecUnavailable as exc:
            perf.skip(f"work counts {name}", str(exc))
        perf.measured[name] = measured
    if perf.blas_unpinned is not None:
        if perf.record is not None:
            pytest.fail(f"cannot record the work counts: {perf.blas_unpinned}", pytrace=False)
        perf.skip(f"work counts {name}", perf.blas_unpinned)
    if perf.record is not None:
        return  # refreshing: record, compare nothing
    try:
        baseline = perf.baseline()
    except BaselineError as exc:
        pytest.fail(str(exc), pytrace=False)
    result = compare(spec, measured, baseline, perf.versions, strict_versions=perf.strict_versions)
    if result.skipped:
        perf.skip(f"work counts {name}", result.skipped)
    if not result.ok:
        pytest.fail(result.message(perf.baseline_path), pytrace=False)
