"""The report as one self-contained HTML file: the figures embedded as base64 PNG, the style inline,
no script and nothing fetched, so it opens offline. Each table links to its CSV (and Markdown), each
figure to its SVG and PNG, by paths relative to the report."""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from pathlib import Path

from uavbench.reports.document import Notice, Pre, Section, TableFile, Text, display_rows
from uavbench.reports.figures import FigureFile

#: tables longer than this are folded (a click opens them)
FOLD_ROWS = 30

STYLE = """
body { font-family: -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif; margin: 0; color: #1b1f24;
       background: #fff; line-height: 1.45; }
main { max-width: 1280px; margin: 0 auto; padding: 1.2em 2em 4em; }
h1 { font-size: 1.7em; margin: 0.4em 0 0.2em; }
h2 { font-size: 1.35em; border-bottom: 2px solid #d0d7de; padding-bottom: 0.2em; margin-top: 2em; }
h3 { font-size: 1.08em; margin: 1.4em 0 0.4em; }
nav { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 6px; padding: 0.5em 1em; }
nav a { margin-right: 1.1em; white-space: nowrap; }
.meta { color: #57606a; font-size: 0.92em; }
.notice { border-left: 5px solid #bf8700; background: #fff8c5; padding: 0.6em 1em; margin: 0.8em 0;
          border-radius: 4px; }
.notice.error { border-color: #cf222e; background: #ffebe9; }
.notice.ok { border-color: #1a7f37; background: #dafbe1; }
.notice p { margin: 0.2em 0; }
.table-wrap { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; font-size: 0.82em; margin: 0.3em 0 0.4em; }
th, td { border: 1px solid #d0d7de; padding: 0.22em 0.55em; text-align: right; white-space: nowrap; }
th { background: #f6f8fa; position: sticky; top: 0; }
td.text, th.text { text-align: left; }
td.long { white-space: normal; min-width: 22em; text-align: left; }
tr:nth-child(even) td { background: #fbfcfd; }
.links { font-size: 0.85em; color: #57606a; margin: 0 0 0.3em; }
figure { margin: 1em 0 1.6em; }
figure img { max-width: 100%; height: auto; border: 1px solid #d0d7de; border-radius: 4px; }
figcaption { font-size: 0.88em; color: #424a53; margin-top: 0.3em; }
pre { background: #f6f8fa; border: 1px solid #d0d7de; border-radius: 4px; padding: 0.8em; overflow-x: auto;
      font-size: 0.82em; }
details summary { cursor: pointer; color: #0969da; margin: 0.3em 0; }
"""


def _e(text: object) -> str:
    return html.escape(str(text), quote=True)


def _href(path: Path, base: Path) -> str:
    rel = os.path.relpath(path, base)
    return _e(Path(rel).as_posix())


def _is_text_column(values: Sequence[str]) -> bool:
    for v in values:
        if v in ("–", "∞", "yes", "no"):
            continue
        try:
            float(v.replace("%", "").replace("+", "").replace("−", "-"))
        except ValueError:
            return True
    return False


def table_html(table: TableFile, base: Path) -> str:
    frame = table.frame
    parts = [f'<h3 id="table-{_e(table.name)}">{_e(table.title)}</h3>']
    if table.note:
        parts.append(f"<p>{_e(table.note)}</p>")
    parts.append(
        f'<p class="links">{len(frame)} row{"s" if len(frame) != 1 else ""} · '
        f'<a href="{_href(table.csv, base)}">CSV</a> · <a href="{_href(table.md, base)}">Markdown</a></p>'
    )
    if frame.empty:
        parts.append("<p><em>No rows.</em></p>")
        return "\n".join(parts)
    rows = display_rows(frame)
    columns = [str(c) for c in frame.columns]
    text_cols = [_is_text_column([r[i] for r in rows]) for i in range(len(columns))]
    long_cols = [c in ("message", "detail", "cross_check", "best_known_by", "best_bound_by") for c in columns]
    head = "".join(f'<th class="{"text" if t else ""}">{_e(c)}</th>' for c, t in zip(columns, text_cols, strict=True))
    body = []
    for r in rows:
        cells = []
        for v, t, lng in zip(r, text_cols, long_cols, strict=True):
            cls = "long" if lng else ("text" if t else "")
            cells.append(f'<td class="{cls}">{_e(v)}</td>')
        body.append("<tr>" + "".join(cells) + "</tr>")
    grid = f'<div class="table-wrap"><table><thead><tr>{head}</tr></thead><tbody>{"".join(body)}</tbody></table></div>'
    if table.fold and len(frame) > FOLD_ROWS:
        grid = f"<details><summary>show all {len(frame)} rows</summary>{grid}</details>"
    parts.append(grid)
    return "\n".join(parts)


def figure_html(fig: FigureFile, base: Path) -> str:
    data = base64.b64encode(fig.png.read_bytes()).decode("ascii")
    return (
        f'<figure id="figure-{_e(fig.name)}"><h3>{_e(fig.title)}</h3>'
        f'<img src="data:image/png;base64,{data}" alt="{_e(fig.title)}">'
        f"<figcaption>{_e(fig.caption)} "
        f'<span class="links">(<a href="{_href(fig.svg, base)}">SVG</a> · <a href="{_href(fig.png, base)}">PNG</a>)'
        "</span></figcaption></figure>"
    )


def block_html(block: object, base: Path) -> str:
    if isinstance(block, Text):
        return f"<p>{_e(block.text)}</p>"
    if isinstance(block, Notice):
        lines = "".join(f"<p>{_e(line)}</p>" for line in block.lines)
        return f'<div class="notice {_e(block.level)}">{lines}</div>'
    if isinstance(block, TableFile):
        return table_html(block, base)
    if isinstance(block, FigureFile):
        return figure_html(block, base)
    if isinstance(block, Pre):
        return f"<h3>{_e(block.title)}</h3><pre>{_e(block.text)}</pre>"
    raise TypeError(f"unknown report block {type(block).__name__}")


def render(title: str, meta: Sequence[str], sections: Sequence[Section], base: Path) -> str:
    """The whole page; ``base`` is the directory the page is written to (links are relative to it)."""
    nav = "".join(f'<a href="#{_e(s.id)}">{_e(s.title)}</a>' for s in sections)
    body = []
    for s in sections:
        body.append(f'<section id="{_e(s.id)}"><h2>{_e(s.title)}</h2>')
        body.extend(block_html(b, base) for b in s.blocks)
        body.append("</section>")
    meta_html = "".join(f'<p class="meta">{_e(m)}</p>' for m in meta)
    return (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>{_e(title)}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<main>\n"
        f"<h1>{_e(title)}</h1>\n{meta_html}\n<nav>{nav}</nav>\n" + "\n".join(body) + "\n</main>\n</body>\n</html>\n"
    )
