"""``uavbench report`` as a user meets it: the report of a real small store, one clear line and exit 2
for a missing or foreign file, exit 0 and a plain statement for an empty or partial store."""

from __future__ import annotations

import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from tests.reports.small_store import copy_store, small_store
from uavbench.cli import main
from uavbench.matrix.store import Store


def one_line(text: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in text, text
    return lines[0]


@pytest.fixture(scope="module")
def small(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return small_store(tmp_path_factory.getbasetemp() / "small-matrix")


def test_report_of_a_small_store(small: Path, tmp_path: Path) -> None:
    out = tmp_path / "report"
    proc = subprocess.run(
        [sys.executable, "-m", "uavbench", "report", "--db", str(small), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode == 0, proc.stderr
    assert one_line(proc.stdout).startswith(f"wrote {out / 'report.html'} (")
    assert "from 19 cells, store complete" in proc.stdout
    assert "uavbench: report: timing" in proc.stderr  # progress goes to stderr
    page = (out / "report.html").read_text()
    # the matrix stores no fronts and no waypoints: said plainly, with the option that computes them
    assert "The store holds no Pareto fronts" in page and "--fronts" in page
    assert "the store keeps no waypoints" in page and "--trajectories" in page
    for path in (
        "tables/timing.csv",
        "tables/timing.md",
        "tables/benders.csv",
        "figures/profile-time.png",
        "figures/profile-time.svg",
        "figures/benders-convergence.svg",
        "report.md",
    ):
        assert (out / path).is_file(), path


def test_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", "--db", str(tmp_path / "none.db"), "-o", str(tmp_path / "out")]) == 2
    captured = capsys.readouterr()
    assert one_line(captured.err) == f"uavbench: error: results store '{tmp_path / 'none.db'}' not found"
    assert captured.out == "" and not (tmp_path / "out").exists()


def test_not_sqlite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "results.db"
    path.write_text("cell_key,status\n")
    assert main(["report", "--db", str(path), "-o", str(tmp_path / "out")]) == 2
    expected = f"uavbench: error: '{path}' is not an SQLite file, so not a uavbench results store"
    assert one_line(capsys.readouterr().err) == expected


def test_output_is_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "empty.db"
    Store(db).close()
    (tmp_path / "taken").write_text("")
    assert main(["report", "--db", str(db), "-o", str(tmp_path / "taken")]) == 2
    assert one_line(capsys.readouterr().err) == (
        f"uavbench: error: output '{tmp_path / 'taken'}' exists and is not a directory"
    )


def test_sqlite_but_not_a_store(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "other.sqlite"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE things (x)")
    con.commit()
    con.close()
    assert main(["report", "--db", str(path), "-o", str(tmp_path / "out")]) == 2
    assert "is an SQLite file but not a uavbench results store" in one_line(capsys.readouterr().err)


def test_empty_store(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = tmp_path / "empty.db"
    Store(db).close()
    assert main(["report", "--db", str(db), "-o", str(tmp_path / "out"), "-q"]) == 0
    captured = capsys.readouterr()
    assert "from 0 cells, store empty" in captured.out
    assert one_line(captured.err).startswith("uavbench: warning: The store holds no cells")
    assert "The store holds no cells" in (tmp_path / "out" / "report.html").read_text()


def test_partial_store(small: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    db = copy_store(small, tmp_path / "partial.db")
    con = sqlite3.connect(db)
    con.execute("DELETE FROM cells WHERE formulation NOT IN ('dp', 'star')")
    # a run left 'running' by an older uavbench, which recorded no owner: it cannot be judged dead
    con.execute(
        "UPDATE runs SET state = 'running', finished_at = NULL, owner_node = NULL, owner_pid = NULL, "
        "heartbeat_at = NULL"
    )
    con.commit()
    con.close()
    assert main(["report", "--db", str(db), "-o", str(tmp_path / "out"), "-q", "--fronts", "--trajectories"]) == 0
    captured = capsys.readouterr()
    assert "from 4 cells, store partial" in captured.out
    assert one_line(captured.err).startswith("uavbench: warning: This store is partial")
    page = (tmp_path / "out" / "report.html").read_text()
    assert "This store is partial" in page and "still running, or stopped without a word" in page
    assert "planned 19 cells; the store holds 4" in page
    # what was asked for is computed from what is there: fronts of both instances, no refinement cell
    assert "Pareto quality per instance and method" in page and "holds no SCA refinement cell" in page


def test_help_lists_report(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "report" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["report", "--help"])
    out = capsys.readouterr().out
    assert "--db" in out and "--fronts" in out and "--trajectories" in out
