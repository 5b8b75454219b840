"""Reading a results store: missing, not SQLite, not a store, empty, partial, complete."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from tests.reports.small_store import copy_store, small_store
from uavbench.errors import UserError
from uavbench.matrix.store import Store
from uavbench.reports.store_data import completeness, read_store


def test_missing_and_foreign_files(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="not found"):
        read_store(tmp_path / "nope.db")
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(UserError, match="not an SQLite file"):
        read_store(text)
    (tmp_path / "empty-file.db").write_bytes(b"")
    with pytest.raises(UserError, match="not an SQLite file"):
        read_store(tmp_path / "empty-file.db")
    other = tmp_path / "other.db"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (x)")
    con.commit()
    con.close()
    with pytest.raises(UserError, match="not a uavbench results store"):
        read_store(other)
    with pytest.raises(UserError, match="not a file"):
        read_store(tmp_path)


def test_empty_store(tmp_path: Path) -> None:
    db = tmp_path / "empty.db"
    Store(db).close()
    data = read_store(db)
    assert data.empty
    comp = completeness(data)
    assert comp.state == "empty" and "holds no cells" in comp.lines[0]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_store(tmp_path_factory.getbasetemp() / "small-matrix")


def test_complete_store(small: Path) -> None:
    data = read_store(small)
    assert len(data.cells) == 19 and not data.missing_tables
    assert isinstance(data.cells["weights"].dropna().iloc[0], dict)  # JSON decoded
    assert isinstance(data.runs["machine"].iloc[0], dict)
    comp = completeness(data)
    assert comp.state == "complete", comp.lines


def test_partial_store(small: Path, tmp_path: Path) -> None:
    db = copy_store(small, tmp_path / "partial.db")
    con = sqlite3.connect(db)
    con.execute("DELETE FROM cells WHERE formulation IN ('dp', 'sca')")
    con.execute("UPDATE runs SET state = 'interrupted'")
    con.commit()
    con.close()
    comp = completeness(read_store(db))
    assert comp.state == "partial"
    assert comp.lines[0].startswith("This store is partial")
    assert any("interrupted" in line for line in comp.lines)
    assert any("planned 19 cells; the store holds 16" in line for line in comp.lines)


def test_other_revisions_are_left_out_and_said(small: Path, tmp_path: Path) -> None:
    db = copy_store(small, tmp_path / "two-revisions.db")
    con = sqlite3.connect(db)
    con.execute("UPDATE cells SET code_revision = 'src-older' WHERE formulation = 'star'")
    con.commit()
    con.close()
    data = read_store(db)
    assert len(data.cells) == 17 and data.other_revisions == {"src-older": 2}
    assert any("other code revisions" in line for line in completeness(data).lines)
    assert len(read_store(db, revision="src-older").cells) == 2
    with pytest.raises(UserError, match="no cells of revision"):
        read_store(db, revision="src-none")
