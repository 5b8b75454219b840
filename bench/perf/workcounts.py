"""Gate 1: work counts against the committed baseline ``baselines/workcounts.json``.

Rules (also written into the baseline file):

* counts (nodes, simplex iterations, Benders iterations and cuts, SCA iterations, model sizes) must
  equal the baseline exactly (``COUNT_RTOL = 0``): on one thread and for one package version they are
  deterministic, so any change is a change of the work done, up (a regression) or down (an
  improvement, which must be recorded too so that the gate stays tight);
* values (objectives, the checker's figures) must agree to ``VALUE_RTOL`` relative;
* the status must be the baseline's (``optimal``, ``converged``, ...);
* counts depend on the solver's version: when a package a spec names in ``packages`` has another
  version than the one the baseline was recorded with, the comparison is skipped with that reason
  (or fails, with ``strict_versions``), since the figures are then not comparable.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from uavbench.perf.registry import BenchSpec, Measurement

BASELINE_DIR = Path(__file__).resolve().parent / "baselines"
WORKCOUNTS_PATH = BASELINE_DIR / "workcounts.json"
TIMINGS_PATH = BASELINE_DIR / "timings.json"
CHANGELOG_PATH = Path(__file__).resolve().parent / "CHANGELOG.md"

COUNT_RTOL = 0.0
VALUE_RTOL = 1e-7
SCHEMA = 1
REFRESH_HINT = 'python -m uavbench.perf.refresh --reason "why the figures move"'


class BaselineError(RuntimeError):
    """The baseline file is missing or unreadable."""


def load_baseline(path: Path = WORKCOUNTS_PATH) -> dict[str, object]:
    if not path.is_file():
        raise BaselineError(f"no work-count baseline at {path}: record one with {REFRESH_HINT}")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BaselineError(f"cannot read the work-count baseline {path}: {exc}") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA or not isinstance(data.get("specs"), dict):
        raise BaselineError(f"{path} is not a schema-{SCHEMA} work-count baseline")
    return data


@dataclass
class Comparison:
    name: str
    failures: list[str] = field(default_factory=list)
    skipped: str | None = None

    @property
    def ok(self) -> bool:
        return not self.failures

    def message(self, baseline_path: Path = WORKCOUNTS_PATH) -> str:
        if self.ok:
            return f"{self.name}: work counts match {baseline_path.name}"
        lines = [f"work-count gate: {self.name} differs from {baseline_path.name}"]
        lines += [f"  {line}" for line in self.failures]
        lines.append(
            f"  (counts must match exactly, values to {VALUE_RTOL:g} relative; if the change is intended, "
            f"refresh the baselines: {REFRESH_HINT})"
        )
        return "\n".join(lines)


def _change(now: float, was: float) -> str:
    if was == 0:
        return "was 0"
    return f"{(now - was) / abs(was):+.1%}"


def compare(
    spec: BenchSpec,
    measured: Measurement,
    baseline: dict[str, object],
    versions: dict[str, str | None],
    *,
    strict_versions: bool = False,
) -> Comparison:
    """Compare one spec's measurement with its baseline entry (``versions``: what is installed now)."""
    out = Comparison(spec.name)
    specs = baseline["specs"]
    assert isinstance(specs, dict)
    entry = specs.get(spec.name)
    if not isinstance(entry, dict):
        out.failures.append(f"no baseline entry for this spec: record it with {REFRESH_HINT}")
        return out
    recorded = entry.get("versions", {})
    assert isinstance(recorded, dict)
    moved = [
        f"{pkg} {recorded.get(pkg)} -> {versions.get(pkg)}"
        for pkg in spec.packages
        if recorded.get(pkg) != versions.get(pkg)
    ]
    if moved:
        why = (
            f"work counts were recorded with other package versions ({', '.join(moved)}); they are only "
            f"comparable for one version: refresh the baselines ({REFRESH_HINT})"
        )
        if not strict_versions:
            out.skipped = why
            return out
        out.failures.append(why)
        return out
    if measured.status != entry.get("status"):
        out.failures.append(f"status: {measured.status}, baseline {entry.get('status')}")
    base_counts = entry.get("counts", {})
    assert isinstance(base_counts, dict)
    for key in sorted(set(base_counts) | set(measured.counts)):
        if key not in measured.counts:
            out.failures.append(f"{key}: not measured any more, baseline {base_counts[key]}")
            continue
        if key not in base_counts:
            out.failures.append(f"{key}: {measured.counts[key]}, not in the baseline")
            continue
        now, was = measured.counts[key], int(base_counts[key])
        if abs(now - was) > COUNT_RTOL * abs(was):
            verdict = "more work" if now > was else "less work: an improvement, record it"
            out.failures.append(f"{key}: {now}, baseline {was} ({_change(now, was)}: {verdict})")
    base_values = entry.get("values", {})
    assert isinstance(base_values, dict)
    for key in sorted(set(base_values) | set(measured.values)):
        if key not in measured.values or key not in base_values:
            where = "the baseline" if key in base_values else "this run"
            out.failures.append(f"{key}: only in {where}")
            continue
        now_v, was_v = measured.values[key], float(base_values[key])
        scale = max(abs(now_v), abs(was_v), 1e-300)
        if not (math.isfinite(now_v) and abs(now_v - was_v) <= VALUE_RTOL * scale):
            out.failures.append(
                f"{key}: {now_v:.12g}, baseline {was_v:.12g} "
                f"(relative difference {abs(now_v - was_v) / scale:.2e} > {VALUE_RTOL:g})"
            )
    return out


def baseline_entry(spec: BenchSpec, measured: Measurement, versions: dict[str, str | None]) -> dict[str, object]:
    return {
        **measured.to_dict(),
        "versions": {pkg: versions.get(pkg) for pkg in spec.packages},
        "spec": spec.describe(),
    }


def write_baseline(
    entries: dict[str, dict[str, object]],
    reason: str,
    recorded: str,
    path: Path = WORKCOUNTS_PATH,
    keep: dict[str, object] | None = None,
) -> None:
    """Write the baseline: ``entries`` replace those of ``keep`` (the old baseline) by name."""
    specs: dict[str, object] = {}
    kept = keep.get("specs") if keep is not None else None
    if isinstance(kept, dict):
        specs.update(kept)
    specs.update(entries)
    data = {
        "schema": SCHEMA,
        "recorded": recorded,
        "reason": reason,
        "rules": {
            "counts": "exact" if COUNT_RTOL == 0 else f"within {COUNT_RTOL:g} relative",
            "values_rtol": VALUE_RTOL,
            "threads": 1,
            "versions": "a spec is compared only when its packages have the recorded versions",
        },
        "specs": dict(sorted(specs.items())),
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
