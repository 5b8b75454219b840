"""The page is self-contained: figures embedded as data URIs, relative links only, text escaped."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from uavbench.reports.document import Notice, Pre, Section, Text, write_table
from uavbench.reports.figures import save
from uavbench.reports.html import FOLD_ROWS, render


def test_render_is_self_contained(tmp_path: Path) -> None:
    fig, ax = plt.subplots()
    ax.plot([1, 2], [3, 4])
    figure = save(fig, tmp_path / "figures", "line", "A line", "caption <b>")
    table = write_table(pd.DataFrame({"route": ["dp<script>"], "t": [1.0]}), tmp_path / "tables", "t", "Timing")
    long = write_table(pd.DataFrame({"i": range(FOLD_ROWS + 5)}), tmp_path / "tables", "long", "Long", fold=True)
    sections = [
        Section("a", "First").add(Notice(("partial & said",)), Text("plain"), table, long),
        Section("b", "Second").add(figure, Pre("Config", 'name = "x" <>')),
    ]
    page = render("Title", ["meta"], sections, tmp_path)
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert re.search(r'<img src="data:image/png;base64,[A-Za-z0-9+/=]{100,}" alt="A line">', page)
    assert 'href="tables/t.csv"' in page and 'href="tables/t.md"' in page
    assert 'href="figures/line.svg"' in page
    assert "<script" not in page and "dp&lt;script&gt;" in page and "caption &lt;b&gt;" in page
    assert "partial &amp; said" in page and "name = &quot;x&quot; &lt;&gt;" in page
    assert "<details><summary>show all" in page  # the long table is folded, the short one is not
    assert page.count("<details>") == 1
    # nothing is fetched from elsewhere
    assert not re.search(r'(src|href)="(https?:)?//', page)
    assert '<a href="#a">First</a>' in page and '<section id="b">' in page
