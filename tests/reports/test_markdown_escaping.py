"""Names and solver messages are data: the Markdown report and tables show HTML in them as text, as
the HTML report does (a Markdown viewer would otherwise run a solver's ``<script>``)."""

from __future__ import annotations

import re
from pathlib import Path

from tests.bench.faulty_solvers import HtmlMessageAdapter
from uavbench.matrix.config import parse_config
from uavbench.matrix.runner import RunOptions, run_matrix
from uavbench.reports.document import md_fence
from uavbench.reports.report import build_report

FAULTY = Path(__file__).parents[1] / "bench" / "faulty_solvers.py"
CONFIG = f"""
name = "markup <b>matrix</b>"
time_limit_s = 10
grace_s = 5
lambdas = [0.5]
routes = ["dp", "flow-strong/html-message"]

[[instances]]
name = "set<img src=y onerror=alert(2)>"
sensors = 3
seeds = [1]

[extra_solvers]
html-message = "{FAULTY}:HtmlMessageAdapter"
"""
RAW_TAG = re.compile(r"<\s*(script|img|b)\b", re.I)


def test_markup_in_messages_and_names_is_escaped_in_every_markdown_file(tmp_path):
    db = tmp_path / "markup.db"
    cfg = parse_config(CONFIG, str(tmp_path / "markup.toml"), tmp_path)
    run = run_matrix(cfg, db, RunOptions(jobs=1, progress=False, revision="markup-test"))
    failed = [r for r in run.rows if r["solver"] == "html-message"]
    assert len(failed) == 1 and failed[0]["status"] == "error"
    assert "<script>" in failed[0]["message"]  # the store keeps the message as the solver said it
    report = build_report(db, tmp_path / "out")
    md_files = [report.markdown, *sorted((tmp_path / "out" / "tables").glob("*.md"))]
    pages = {p.name: p.read_text() for p in md_files}
    for name, text in pages.items():
        outside_fences = re.sub(r"(`{3,})toml\n.*?\n\1\n", "", text, flags=re.S)  # the config, verbatim
        assert not RAW_TAG.search(outside_fences), (name, RAW_TAG.search(outside_fences))
    md = pages["report.md"]
    assert '&lt;script&gt;alert("uavbench")&lt;/script&gt;' in md  # shown, as text
    assert "markup &lt;b&gt;matrix&lt;/b&gt;" in md  # the config name in the runs table
    assert "a\\|b &amp; c" in pages["failures.md"]  # a table cell stays one cell
    assert HtmlMessageAdapter.MESSAGE not in "".join(pages.values())
    html = report.html.read_text()
    assert "<script>alert" not in html and "&lt;script&gt;alert" in html


def test_a_fence_is_longer_than_any_backtick_run_in_its_text():
    assert md_fence("plain") == "```"
    assert md_fence("a ```` b") == "`````"
