"""The README's two commands and CI stay in step."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def readme_commands() -> list[str]:
    setup = ROOT.joinpath("README.md").read_text().split("## Set-up", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", setup, flags=re.S)]


def test_readme_opens_with_install_and_test_commands():
    commands = readme_commands()
    assert len(commands) == 2
    assert commands[0].startswith("python -m pip install") and "uavbench demo" in commands[0]
    assert commands[1].startswith("python -m pip install -q -c constraints.txt ") and "uavbench.selftest" in commands[1]


def test_ci_runs_exactly_the_readme_test_command():
    ci = [line for line in ROOT.joinpath(".ci/run").read_text().splitlines() if line and not line.startswith("#")]
    assert readme_commands()[1] in ci


def test_ci_builds_a_new_virtual_environment_and_fails_on_a_skipped_gate():
    ci = ROOT.joinpath(".ci/run").read_text()
    assert "-m venv" in ci and "--system-site-packages" not in ci
    assert "UAVBENCH_PERF_STRICT=1" in ci


def test_constraints_pin_the_versions_the_work_count_baseline_was_recorded_with():
    import json

    from uavbench.perf.registry import ALL_PACKAGES

    pins = {}
    for line in ROOT.joinpath("constraints.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, _, version = line.partition("==")
            assert version, f"constraints.txt: {line!r} is not an exact pin"
            pins[name.strip().lower()] = version.strip()
    assert set(ALL_PACKAGES) <= set(pins)
    baseline = json.loads(ROOT.joinpath("bench/perf/baselines/workcounts.json").read_text())
    for name, entry in baseline["specs"].items():
        for package, version in entry["versions"].items():
            assert pins[package] == version, f"{name}: recorded with {package} {version}, pinned {pins[package]}"
