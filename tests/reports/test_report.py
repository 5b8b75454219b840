"""The report rendered from a small matrix really run into a temporary store, and checked in headless
Chromium: the page loads, every figure shows (a decoded image of non-zero size), the headings are there."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.reports.chromium import probe_page
from tests.reports.small_store import small_store
from uavbench.matrix.store import Store
from uavbench.reports.report import ReportResult, build_report

SECTIONS = [
    "The store",
    "Correctness",
    "Timing",
    "Gaps and bounds",
    "Pareto quality",
    "SCA refinement",
    "Runs and system",
]


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> ReportResult:
    db = small_store(tmp_path_factory.getbasetemp() / "small-matrix")
    return build_report(db, tmp_path_factory.mktemp("report"), fronts=True, trajectories=True)


def test_files(report: ReportResult) -> None:
    assert report.state == "complete" and report.cells == 19
    out = report.html.parent
    names = {t.name for t in report.tables}
    for name in (
        "timing",
        "mismatches",
        "disagreements",
        "failures",
        "gap-summary",
        "best-bound",
        "benders",
        "benders-iterations",
        "pareto-quality",
        "refinement",
        "runs",
        "packages",
        "machines",
    ):
        assert name in names, name
        assert (out / "tables" / f"{name}.csv").is_file() and (out / "tables" / f"{name}.md").is_file()
    figures = {f.name for f in report.figures}
    assert {
        "profile-time",
        "time-vs-k-multi-return",
        "benders-convergence",
        "fronts-multi",
        "fronts-single",
        "sca-convergence",
        "trajectory-1",
    } <= figures
    for f in report.figures:
        assert f.png.stat().st_size > 0 and f.svg.stat().st_size > 0
    page = report.html.read_text()
    # correctness comes before the timing, and the config text that produced the run is on the page
    assert page.index('id="correctness"') < page.index('id="timing"')
    assert "name = &quot;report-test&quot;" in page
    assert page.count("data:image/png;base64,") == len(report.figures)
    assert not re.search(r'(src|href)="(https?:)?//', page)
    md = report.markdown.read_text()
    assert "## Correctness" in md and "](tables/timing.csv)" in md


def test_page_in_headless_chromium(report: ReportResult, chromium: str) -> None:
    seen = probe_page(chromium, report.html)
    assert seen["title"] == "uavbench comparison report"
    images = seen["images"]
    assert isinstance(images, list) and len(images) == len(report.figures)
    for img in images:
        assert img["complete"] and img["width"] > 0 and img["height"] > 0, img
    headings = seen["headings"]
    assert isinstance(headings, list)
    for title in [
        "uavbench comparison report",
        *SECTIONS,
        "Solve time per route (shifted geometric mean, shift 10 s)",
        "Performance profiles of solve time (Dolan-Moré)",
        "Benders convergence",
        "Pareto quality per instance and method",
    ]:
        assert title in headings, (title, headings)


def test_empty_store_page(tmp_path: Path, chromium: str) -> None:
    db = tmp_path / "empty.db"
    Store(db).close()
    result = build_report(db, tmp_path / "out")
    assert result.state == "empty" and result.figures == []
    seen = probe_page(chromium, result.html)
    headings = seen["headings"]
    assert seen["images"] == [] and isinstance(headings, list) and "The store" in headings
    assert "The store holds no cells" in result.html.read_text()


def test_html_ids_are_unique(report: ReportResult) -> None:
    ids = re.findall(r'\sid="([^"]+)"', report.html.read_text())
    assert ids and len(ids) == len(set(ids)), sorted(i for i in ids if ids.count(i) > 1)


def test_star_is_timed_as_an_answer_not_as_unsolved(report: ReportResult) -> None:
    import pandas as pd

    from uavbench.reports.tables import ANSWERS_WITHOUT_PROOF

    timing = pd.read_csv(report.html.parent / "tables" / "timing.csv")
    star = timing[timing["route"] == "star"]
    assert len(star) == 1
    row = star.iloc[0]
    # the star answers both problems in microseconds: counted at its own time, not at the 10 s limit
    assert row["class"] == f"multi-return, {ANSWERS_WITHOUT_PROOF}"
    assert row["solved"] == row["problems"] == 2 and row["proven"] == 0
    assert row["sgm_solve_s"] < 0.5 and pd.isna(row["scaled"])
    exact = timing[timing["class"] == "multi-return"]
    assert "star" not in set(exact["route"])
    # scaled to the fastest exact route, not to the star; the ratios themselves are measured times and
    # depend on the machine's load, so they are not bounded here
    best = exact.loc[exact["route"] != "virtual best", "sgm_solve_s"].min()
    assert (exact["scaled"] - exact["sgm_solve_s"] / best).abs().max() < 1e-9
    assert "virtual best" not in set(timing.loc[timing["class"] == row["class"], "route"])
