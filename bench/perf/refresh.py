"""Refresh the committed baselines of the performance suite, recording why.

    python -m uavbench.perf.refresh --reason "flow-strong gains the degree cuts: fewer nodes"
    python -m uavbench.perf.refresh --reason "..." --only solve.flow.highs.k9 --runs 3

Runs the suite ``--runs`` times (default 3) in record mode (``--perf-record``, nothing is compared),
checks that every work count came out the same in every run (a count that moves between identical
runs is not deterministic and cannot be gated: the refresh stops), then writes

* ``bench/perf/baselines/workcounts.json``: the counts, values, status and package versions per spec;
* ``bench/perf/baselines/timings.json``: pytest-benchmark's JSON (raw timings dropped), taking for
  each benchmark the run whose minimum is the median of the runs' minima;
* an entry in ``bench/perf/CHANGELOG.md``: date, reason, versions, machine, and every figure that
  changed (old -> new).

With ``--only`` the named specs are refreshed and all others kept as they were. Nothing is written
when a run fails. Run it on an otherwise idle machine if you can: the timing baseline is what every
later run is compared with (in reference units, so it carries to other machines; see README.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from uavbench.perf.registry import REPO_ROOT, SPEC_BY_NAME, Measurement, spec_names
from uavbench.perf.workcounts import (
    CHANGELOG_PATH,
    TIMINGS_PATH,
    WORKCOUNTS_PATH,
    BaselineError,
    baseline_entry,
    load_baseline,
    write_baseline,
)

TEST_FILE = "tests/perf/test_perf.py"


class RefreshError(RuntimeError):
    pass


def _node_ids(names: list[str] | None) -> list[str]:
    if not names:
        return ["tests/perf"]
    return [f"{TEST_FILE}::{test}[{name}]" for name in names for test in ("test_timing", "test_work_counts")]


def run_once(names: list[str] | None, workdir: Path, index: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """One suite run in record mode: (recorded measurements, pytest-benchmark JSON)."""
    record = workdir / f"record-{index}.json"
    timings = workdir / f"timings-{index}.json"
    cmd = [
        sys.executable,
        "-m",
        "pytest",
        *_node_ids(names),
        "-q",
        "-p",
        "no:cacheprovider",
        f"--perf-record={record}",
        f"--benchmark-json={timings}",
    ]
    print(f"refresh: run {index + 1}: {' '.join(cmd[1:])}", flush=True)
    proc = subprocess.run(cmd, cwd=REPO_ROOT, check=False)
    if proc.returncode != 0:
        raise RefreshError(f"run {index + 1} failed (pytest exit code {proc.returncode}); nothing was written")
    return json.loads(record.read_text(encoding="utf-8")), json.loads(timings.read_text(encoding="utf-8"))


def consistent_measurements(records: list[dict[str, Any]]) -> dict[str, Measurement]:
    """The measurements of the first run, after checking that every run measured the same."""
    first = records[0]["measured"]
    for n, other in enumerate(records[1:], start=2):
        for name, m in first.items():
            if other["measured"].get(name) != m:
                raise RefreshError(
                    f"{name}: run {n} measured {other['measured'].get(name)}, run 1 {m}: these figures are not "
                    "deterministic here and cannot be gated exactly (one thread? a time limit hit?)"
                )
    return {name: Measurement(m["status"], dict(m["counts"]), dict(m["values"])) for name, m in first.items()}


def median_benchmarks(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per benchmark, the entry of the run whose ``min`` is the median of the runs' minima."""
    by_name: dict[str, list[dict[str, Any]]] = {}
    for run in runs:
        for bench in run["benchmarks"]:
            by_name.setdefault(bench["fullname"], []).append(bench)
    chosen = []
    for entries in by_name.values():
        entries = sorted(entries, key=lambda b: b["stats"]["min"])
        pick = dict(entries[(len(entries) - 1) // 2])
        pick["stats"] = {k: v for k, v in pick["stats"].items() if k != "data"}
        pick["extra_info"] = {**pick.get("extra_info", {}), "refresh_minima": [e["stats"]["min"] for e in entries]}
        chosen.append(pick)
    return chosen


def _old_timings() -> dict[str, Any] | None:
    if not TIMINGS_PATH.is_file():
        return None
    data: dict[str, Any] = json.loads(TIMINGS_PATH.read_text(encoding="utf-8"))
    return data


def write_timings(runs: list[dict[str, Any]], old: dict[str, Any] | None) -> None:
    """The fresh benchmarks, plus the old ones of registered specs that were not run this time."""
    fresh = median_benchmarks(runs)
    names = {b["fullname"] for b in fresh}
    kept = [
        b for b in (old or {}).get("benchmarks", []) if b["fullname"] not in names and b.get("param") in SPEC_BY_NAME
    ]
    out = dict(runs[0])
    out["benchmarks"] = sorted(kept + fresh, key=lambda b: b["fullname"])
    TIMINGS_PATH.parent.mkdir(parents=True, exist_ok=True)
    TIMINGS_PATH.write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")


def _count_changes(old: dict[str, Any] | None, new: dict[str, dict[str, object]]) -> list[str]:
    old_specs: dict[str, Any] = (old or {}).get("specs", {})
    lines = []
    for name, entry in new.items():
        before = old_specs.get(name)
        if before is None:
            lines.append(f"{name}: new ({entry['status']}, {entry['counts']})")
            continue
        diffs = []
        for part in ("counts", "values"):
            a, b = before.get(part, {}), entry[part]
            assert isinstance(b, dict)
            for key in sorted(set(a) | set(b)):
                if a.get(key) != b.get(key):
                    diffs.append(f"{key} {a.get(key)} -> {b.get(key)}")
        if before.get("status") != entry["status"]:
            diffs.append(f"status {before.get('status')} -> {entry['status']}")
        if before.get("versions") != entry["versions"]:
            diffs.append(f"versions {before.get('versions')} -> {entry['versions']}")
        if diffs:
            lines.append(f"{name}: " + ", ".join(diffs))
    return lines


def _timing_changes(old: dict[str, Any] | None, runs: list[dict[str, Any]]) -> list[str]:
    before = {b["fullname"]: b["stats"]["min"] for b in (old or {}).get("benchmarks", [])}
    lines = []
    for bench in median_benchmarks(runs):
        now = bench["stats"]["min"]
        was = before.get(bench["fullname"])
        change = "new" if was is None else f"{was:.4g} -> {now:.4g} ({(now - was) / was:+.0%})"
        lines.append(f"{bench['param'] or bench['name']}: {change}")
    return lines


def append_changelog(
    reason: str,
    stamp: str,
    names: list[str] | None,
    records: list[dict[str, Any]],
    runs: list[dict[str, Any]],
    counts: list[str],
    timings: list[str],
) -> None:
    versions = records[0]["versions"]
    info = runs[0].get("uavbench_perf", {})
    cpu = info.get("machine", {}).get("cpu", {})
    units = [u for r in records for u in r.get("reference_unit_s", {}).values()]
    lines = [
        f"## {stamp}: {reason}",
        "",
        f"- refreshed: {', '.join(names) if names else f'all {len(spec_names())} specs'} ({len(runs)} runs)",
        f"- python {records[0]['python']}; " + ", ".join(f"{k} {v}" for k, v in versions.items()),
        f"- machine: {cpu.get('brand_raw', cpu.get('arch', '?'))}, {cpu.get('count', '?')} cores; reference unit "
        + (f"{min(units) * 1e3:.1f}-{max(units) * 1e3:.1f} ms of CPU time" if units else "?"),
        "- work counts and values changed:" + (" none" if not counts else ""),
        *[f"  - {line}" for line in counts],
        "- timing minima (reference units, the median run's):",
        *[f"  - {line}" for line in timings],
        "",
    ]
    if not CHANGELOG_PATH.is_file():
        CHANGELOG_PATH.write_text(
            "# Baseline changelog of the performance suite\n\nOne entry per refresh "
            "(`python -m uavbench.perf.refresh --reason ...`), newest last.\n\n",
            encoding="utf-8",
        )
    with CHANGELOG_PATH.open("a", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m uavbench.perf.refresh", description=__doc__.split("\n\n")[0])
    ap.add_argument("--reason", required=True, help="why the figures move (written to bench/perf/CHANGELOG.md)")
    ap.add_argument("--only", action="append", metavar="SPEC", help="refresh only this spec (repeatable)")
    ap.add_argument("--runs", type=int, default=3, help="suite runs; the timing baseline is their median (3)")
    args = ap.parse_args(argv)
    if not (REPO_ROOT / TEST_FILE).is_file():
        print(
            f"refresh: error: no {TEST_FILE} under {REPO_ROOT}: the baselines are refreshed from a checkout "
            "installed with pip install -e, not from an installed wheel",
            file=sys.stderr,
        )
        return 2
    reason = " ".join(args.reason.split())
    if not reason:
        ap.error("--reason must say why")
    unknown = [n for n in args.only or [] if n not in SPEC_BY_NAME]
    if unknown:
        ap.error(f"unknown spec(s) {', '.join(unknown)}: choose from {', '.join(spec_names())}")
    if args.runs < 1:
        ap.error("--runs must be >= 1")
    try:
        old_counts: dict[str, Any] | None = load_baseline(WORKCOUNTS_PATH)
    except BaselineError:
        old_counts = None
    old_timings = _old_timings()
    try:
        with tempfile.TemporaryDirectory(prefix="uavbench-perf-") as tmp:
            results = [run_once(args.only, Path(tmp), i) for i in range(args.runs)]
        records = [r for r, _ in results]
        runs = [t for _, t in results]
        measured = consistent_measurements(records)
    except RefreshError as exc:
        print(f"refresh: {exc}", file=sys.stderr)
        return 1
    versions = records[0]["versions"]
    entries = {name: baseline_entry(SPEC_BY_NAME[name], m, versions) for name, m in measured.items()}
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    count_lines = _count_changes(old_counts, entries)
    timing_lines = _timing_changes(old_timings, runs)
    wanted = args.only or spec_names()
    missing = [n for n in wanted if n not in entries]
    for name in missing:
        print(f"refresh: {name} did not run here (skipped); its old baseline, if any, is kept", file=sys.stderr)
    keep: dict[str, object] | None = None
    if old_counts is not None:
        old_specs = old_counts["specs"]
        assert isinstance(old_specs, dict)
        keep = {"specs": {n: e for n, e in old_specs.items() if n in SPEC_BY_NAME and n not in entries}}
    write_baseline(entries, reason, stamp, WORKCOUNTS_PATH, keep=keep)
    write_timings(runs, old_timings)
    append_changelog(reason, stamp, args.only, records, runs, count_lines, timing_lines)
    print(
        f"refresh: wrote {WORKCOUNTS_PATH.relative_to(REPO_ROOT)}, {TIMINGS_PATH.relative_to(REPO_ROOT)} and "
        f"an entry in {CHANGELOG_PATH.relative_to(REPO_ROOT)}"
    )
    for line in count_lines or ["no work count or value changed"]:
        print(f"  {line}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
