"""Numbers as a reader wants them, and tables written as CSV (full precision) and Markdown."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from uavbench.reports.document import format_value, slug, to_markdown, write_table


def test_format_value() -> None:
    assert format_value(None) == "–"
    assert format_value(float("nan")) == "–"
    assert format_value(float("inf")) == "∞"
    assert format_value(True) == "yes"
    assert format_value(3) == "3"
    assert format_value(0.123456) == "0.1235"
    assert format_value(1.5e-7) == "1.50e-07"
    assert format_value(0.0, "gap") == "0"
    assert format_value(0.25, "gap") == "2.50e-01"
    assert format_value(-0.1465, "energy_change") == "-14.65%"
    assert format_value(48636.52) == "48636.5"
    assert format_value("text") == "text"


def test_markdown_escapes_pipes() -> None:
    frame = pd.DataFrame({"route": ["a|b"], "time": [1.23456]})
    assert to_markdown(frame) == "| route | time |\n| --- | --- |\n| a\\|b | 1.235 |\n"


def test_write_table(tmp_path: Path) -> None:
    frame = pd.DataFrame({"route": ["dp"], "time": [0.123456789012]})
    t = write_table(frame, tmp_path / "tables", "timing", "Timing", "a note")
    assert pd.read_csv(t.csv)["time"].iloc[0] == 0.123456789012  # full precision in the CSV
    md = t.md.read_text()
    assert md.startswith("# Timing\n\na note\n\n| route | time |") and "0.1235" in md
    empty = write_table(pd.DataFrame(columns=["a"]), tmp_path, "empty", "Empty")
    assert "(no rows)" in empty.md.read_text()
    assert slug("energy only (single)") == "energy-only-single"
