"""The report as a document: sections of text, notices, tables and figures, and how a table is
written to disk (CSV with full precision, Markdown with the numbers formatted for reading)."""

from __future__ import annotations

import html
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeAlias

import numpy as np
import pandas as pd

from uavbench.reports.figures import FigureFile

#: columns shown as percentages / in scientific notation
PERCENT_SUFFIXES = ("_change",)
SCIENTIFIC_WORDS = ("gap", "igd", "epsilon")


@dataclass(frozen=True)
class TableFile:
    name: str
    title: str
    frame: pd.DataFrame
    csv: Path
    md: Path
    note: str = ""
    #: fold the rows in the HTML (a click opens them): for long tables of detail
    fold: bool = False


@dataclass(frozen=True)
class Text:
    text: str


@dataclass(frozen=True)
class Notice:
    """A sentence that must not be missed (a partial store, a mismatch)."""

    lines: tuple[str, ...]
    level: str = "warning"  # "warning", "error" or "ok"


@dataclass(frozen=True)
class Pre:
    title: str
    text: str


Block: TypeAlias = "Text | Notice | TableFile | FigureFile | Pre"


@dataclass
class Section:
    id: str
    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, *blocks: Block) -> Section:
        self.blocks.extend(blocks)
        return self


def slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "x"


def format_value(value: Any, column: str = "") -> str:
    """A cell as a reader wants it: a dash for missing, ∞ for infinite, 4 significant digits."""
    if value is None:
        return "–"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "–"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        if column.endswith(PERCENT_SUFFIXES):
            return f"{v:+.2%}"
        if v == 0:
            return "0"
        if any(w in column for w in SCIENTIFIC_WORDS) or abs(v) < 1e-3:
            return f"{v:.2e}"
        if float(v).is_integer() and abs(v) < 1e15:
            return f"{v:.0f}" if abs(v) >= 1e4 else f"{v:g}"
        return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.6g}"
    if isinstance(value, (list, dict)):
        return str(value)
    text = str(value)
    return "–" if text in ("nan", "None") else text


def display_rows(frame: pd.DataFrame) -> list[list[str]]:
    return [
        [format_value(v, str(c)) for c, v in zip(frame.columns, row, strict=True)]
        for row in frame.itertuples(index=False, name=None)
    ]


def md_text(text: object, one_line: bool = True) -> str:
    """Text for Markdown as plain text: HTML from names and solver messages is escaped, as the HTML
    report escapes it (a Markdown viewer renders raw HTML); ``one_line`` also folds line breaks."""
    out = html.escape(str(text), quote=False)
    return out.replace("\r", " ").replace("\n", " ") if one_line else out


def md_fence(text: str) -> str:
    """A fence longer than any run of backticks in ``text``, so the text cannot close it."""
    longest = max((len(run) for run in re.findall(r"`+", text)), default=0)
    return "`" * max(3, longest + 1)


def to_markdown(frame: pd.DataFrame) -> str:
    """A GitHub-flavoured Markdown table of the frame (numbers formatted as in the HTML)."""

    def cell(text: str) -> str:
        return md_text(text).replace("|", "\\|")

    header = [cell(str(c)) for c in frame.columns]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in display_rows(frame)]
    return "\n".join(lines) + "\n"


def write_table(
    frame: pd.DataFrame, directory: Path, name: str, title: str, note: str = "", fold: bool = False
) -> TableFile:
    """``name``.csv (full precision) and ``name``.md (a heading, the note and the table)."""
    directory.mkdir(parents=True, exist_ok=True)
    csv, md = directory / f"{name}.csv", directory / f"{name}.md"
    frame.to_csv(csv, index=False)
    text = f"# {md_text(title)}\n\n" + (f"{md_text(note, one_line=False)}\n\n" if note else "")
    text += to_markdown(frame) if len(frame.columns) else ""
    if frame.empty:
        text += "\n(no rows)\n"
    md.write_text(text, encoding="utf-8")
    return TableFile(name, title, frame, csv, md, note, fold)
