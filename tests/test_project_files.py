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
    assert commands[1].startswith("python -m pip install") and "python -m pytest" in commands[1]


def test_ci_runs_exactly_the_readme_test_command():
    ci = [line for line in ROOT.joinpath(".ci/run").read_text().splitlines() if line and not line.startswith("#")]
    assert readme_commands()[1] in ci
