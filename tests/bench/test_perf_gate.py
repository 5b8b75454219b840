"""The performance gates of ``bench/perf`` (issue 8) catch what they are meant to catch.

The suite itself runs apart from the unit tests (``python -m pytest tests/perf ...``); here only its
comparison is exercised: one deliberately slower route against the committed work-count baseline
(about a second), the comparison's messages on made-up measurements, and the committed timing
baseline's shape (that pytest-benchmark finds its entries on any machine).
"""

from __future__ import annotations

import json

import pytest

from uavbench.perf.registry import (
    ALL_PACKAGES,
    SLOWER,
    SPEC_BY_NAME,
    Measurement,
    measure,
    package_versions,
    spec_names,
)
from uavbench.perf.workcounts import TIMINGS_PATH, compare, load_baseline

LOOSER = "solve.flow-strong.highs.k9"


@pytest.fixture(scope="module")
def baseline() -> dict[str, object]:
    return load_baseline()


def _entry(baseline: dict[str, object], name: str) -> dict[str, object]:
    specs = baseline["specs"]
    assert isinstance(specs, dict)
    entry = specs[name]
    assert isinstance(entry, dict)
    return entry


def test_a_looser_formulation_trips_the_work_count_gate(baseline: dict[str, object]) -> None:
    spec, slower = SPEC_BY_NAME[LOOSER], SLOWER[LOOSER]
    assert (spec.formulation, slower.formulation) == ("flow-strong", "flow")
    versions = package_versions(ALL_PACKAGES)
    recorded = _entry(baseline, LOOSER)["versions"]
    assert isinstance(recorded, dict)
    if any(recorded.get(p) != versions.get(p) for p in spec.packages):
        pytest.skip(f"the baseline was recorded with {recorded}, not {versions}: counts are not comparable")

    control = compare(spec, measure(spec), baseline, versions)
    assert control.ok, control.message()

    measured = measure(slower)
    result = compare(spec, measured, baseline, versions)
    assert not result.ok
    counts = _entry(baseline, LOOSER)["counts"]
    assert isinstance(counts, dict)
    message = result.message()
    assert message.startswith(f"work-count gate: {LOOSER} differs from workcounts.json")
    for key in ("nodes", "simplex_iterations"):
        assert measured.counts[key] > counts[key]
        assert f"{key}: {measured.counts[key]}, baseline {counts[key]} (+" in message
    assert "more work" in message and "python -m uavbench.perf.refresh --reason" in message
    assert "objective" not in message  # the same optimum, found with more work


def test_the_comparison_reports_every_kind_of_change(baseline: dict[str, object]) -> None:
    name = "solve.benders-strong.highs.k7"
    spec = SPEC_BY_NAME[name]
    entry = _entry(baseline, name)
    counts, values = entry["counts"], entry["values"]
    assert isinstance(counts, dict) and isinstance(values, dict)
    recorded = entry["versions"]
    assert isinstance(recorded, dict)
    versions = dict(recorded)

    same = Measurement(str(entry["status"]), dict(counts), dict(values))
    assert compare(spec, same, baseline, versions).ok

    fewer = dict(counts, num_iterations=counts["num_iterations"] - 1)
    off = {"objective": values["objective"] * (1 + 1e-6)}
    result = compare(spec, Measurement("time_limit", fewer, off), baseline, versions)
    text = "\n".join(result.failures)
    assert "status: time_limit, baseline optimal" in text
    assert f"num_iterations: {fewer['num_iterations']}, baseline {counts['num_iterations']}" in text
    assert "less work: an improvement, record it" in text
    assert "objective:" in text and "> 1e-07" in text

    other = {p: "0.0-not-this" for p in spec.packages}
    skipped = compare(spec, same, baseline, other)
    assert skipped.ok and skipped.skipped and "other package versions" in skipped.skipped
    strict = compare(spec, same, baseline, other, strict_versions=True)
    assert not strict.ok

    missing = compare(spec, same, {"schema": 1, "specs": {}}, versions)
    assert "no baseline entry" in missing.failures[0]


def test_every_spec_has_baselines_that_pytest_benchmark_finds_anywhere(baseline: dict[str, object]) -> None:
    specs = baseline["specs"]
    assert isinstance(specs, dict)
    assert set(spec_names()) <= set(specs)
    assert set(SLOWER) <= set(spec_names())
    timings = json.loads(TIMINGS_PATH.read_text(encoding="utf-8"))
    # compared by fullname (the node id from the repository root) ...
    fullnames = {b["fullname"] for b in timings["benchmarks"]}
    assert {f"tests/perf/test_perf.py::test_timing[{n}]" for n in spec_names()} <= fullnames
    # ... and with machine_info reduced to fixed fields, so another machine raises no mismatch
    assert timings["machine_info"]["suite"] == "uavbench bench/perf"
    assert all("data" not in b["stats"] and b["stats"]["min"] > 0 for b in timings["benchmarks"])
