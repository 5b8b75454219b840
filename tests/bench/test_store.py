"""Faults of the results store itself, met through the real command line: a full disk, a store
locked by another process, an immutable file, a read-only mount, another program's SQLite file and
corrupt stores. Each ends in one line and exit 2 (or, for a reader that can read, a report), and
nothing stored before is lost or changed."""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.bench.test_matrix_stop import CELLS, HONEST, STOP_CONFIG

TINY = """
name = "tiny-store"
time_limit_s = 20
grace_s = 5
lambdas = [0.5]
routes = ["dp", "star"]

[[instances]]
name = "three"
sensors = 3
seeds = [1]
"""
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0


def uavbench(*args: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def one_error_line(proc: subprocess.CompletedProcess[str], *words: str) -> str:
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("uavbench: error:")]
    assert len(lines) == 1 and "Traceback" not in proc.stderr and "internal error" not in proc.stderr, proc.stderr
    assert "cannot rollback" not in lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def query(db: Path, sql: str) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("tiny-store")
    (folder / "tiny.toml").write_text(TINY)
    db = folder / "tiny.sqlite"
    done = uavbench("run", str(folder / "tiny.toml"), "--db", str(db), "-q")
    assert done.returncode == 0, done.stderr
    return db


def copy(db: Path, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / db.name
    shutil.copyfile(db, target)
    return target


def config_of(tiny: Path) -> str:
    return str(tiny.parent / "tiny.toml")


@contextlib.contextmanager
def small_filesystem(folder: Path, size_kb: int) -> Iterator[Path]:
    folder.mkdir()
    proc = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size_kb}k", "tmpfs", str(folder)], capture_output=True, text=True
    )
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {proc.stderr.strip()}")
    try:
        yield folder
    finally:
        for _ in range(50):
            if subprocess.run(["umount", str(folder)], capture_output=True).returncode == 0:
                break
            time.sleep(0.2)


# --------------------------------------------------------------------------- disk full


@pytest.mark.skipif(not IS_ROOT, reason="a full disk is made as a small tmpfs, which needs root to mount")
def test_disk_full_is_one_line_and_loses_nothing(tmp_path):
    config = tmp_path / "stop.toml"
    config.write_text(STOP_CONFIG)
    with small_filesystem(tmp_path / "small", 1024) as fs:
        filler = fs / "filler"
        filler.write_bytes(b"\0" * 700 * 1024)  # ~300 KiB left: a few cells fit, the matrix does not
        db = fs / "full.sqlite"
        full = uavbench("run", str(config), "--db", str(db), "-q", "--revision", "full-test")
        one_error_line(full, "disk full", "every cell stored before is kept")
        assert query(db, "PRAGMA integrity_check") == [("ok",)]
        before = dict(query(db, "SELECT cell_key, run_id FROM cells"))
        assert 0 < len(before) < CELLS
        assert {s for (s,) in query(db, "SELECT status FROM cells")} <= HONEST
        exported = uavbench("run", "--db", str(db), "--export-only", "--export", str(tmp_path / "cells.csv"))
        assert exported.returncode == 0 and f"{len(before)} cells" in exported.stdout, exported.stderr
        filler.unlink()
        resumed = uavbench("run", str(config), "--db", str(db), "-q", "--revision", "full-test")
        assert resumed.returncode == 0, resumed.stderr
        final = query(db, "SELECT cell_key, run_id, status FROM cells")
        assert len(final) == CELLS and len({k for k, _, _ in final}) == CELLS
        assert all(before[k] == run for k, run, _ in final if k in before)  # nothing lost, nothing redone
        states = [s for (s,) in query(db, "SELECT state FROM runs ORDER BY started_at")]
        # the full run recorded its failure, or (when even that could not be written) was found dead
        assert states[0] in ("failed", "interrupted") and states[1] == "complete", states


# --------------------------------------------------------------------------- locked, immutable, read-only


def test_a_locked_store_is_one_line_and_readers_still_read(tiny, tmp_path):
    db = copy(tiny, tmp_path)
    holder = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sqlite3, sys, time\n"
            "con = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
            "con.execute('BEGIN IMMEDIATE')\ncon.execute(\"UPDATE meta SET value = value WHERE key = 'x'\")\n"
            "print('locked', flush=True)\ntime.sleep(100)\n",
            str(db),
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "locked"
        env = dict(os.environ, UAVBENCH_LOCK_TIMEOUT_S="2")
        t0 = time.monotonic()
        locked = uavbench("run", config_of(tiny), "--db", str(db), "-q", env=env)
        one_error_line(locked, "locked by another process", "UAVBENCH_LOCK_TIMEOUT_S")
        assert time.monotonic() - t0 < 60
        exported = uavbench("run", "--db", str(db), "--export-only", "--export", str(tmp_path / "c.csv"), env=env)
        assert exported.returncode == 0 and "2 cells" in exported.stdout, exported.stderr
    finally:
        holder.kill()
        holder.wait(10)
    again = uavbench("run", config_of(tiny), "--db", str(db), "-q")
    assert again.returncode == 0 and "0 cells stored this run, 2 already stored" in again.stdout, again.stderr


@contextlib.contextmanager
def read_only_file(path: Path) -> Iterator[None]:
    """The file made immutable: chattr +i as root (whom modes do not stop), else mode 0444."""
    if IS_ROOT:
        if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
            pytest.skip("chattr +i is not supported on this file system")
        try:
            yield
        finally:
            subprocess.run(["chattr", "-i", str(path)], capture_output=True)
    else:
        path.chmod(0o444)
        try:
            yield
        finally:
            path.chmod(0o644)


def test_an_immutable_store_cannot_be_run_into_but_can_be_read(tiny, tmp_path):
    db = copy(tiny, tmp_path / "imm")
    before = digest(db)
    with read_only_file(db):
        refused = uavbench("run", config_of(tiny), "--db", str(db), "-q")
        one_error_line(refused, "read-only")
        exported = uavbench("run", "--db", str(db), "--export-only", "--export", str(tmp_path / "c.csv"))
        assert exported.returncode == 0 and "2 cells" in exported.stdout, exported.stderr
    assert digest(db) == before


@contextlib.contextmanager
def read_only_folder(folder: Path) -> Iterator[None]:
    """The folder made read-only: a read-only mount as root, else mode 0555."""
    if IS_ROOT:
        bind = subprocess.run(["mount", "--bind", str(folder), str(folder)], capture_output=True, text=True)
        if bind.returncode != 0:
            pytest.skip(f"cannot bind-mount here: {bind.stderr.strip()}")
        try:
            ro = subprocess.run(["mount", "-o", "remount,bind,ro", str(folder)], capture_output=True, text=True)
            assert ro.returncode == 0, ro.stderr
            yield
        finally:
            subprocess.run(["umount", str(folder)], capture_output=True)
    else:
        folder.chmod(0o555)
        try:
            yield
        finally:
            folder.chmod(0o755)


def _left_in_wal(db: Path) -> None:
    """Commit a change and die without closing: the -wal and -shm files stay beside the store."""
    subprocess.run(
        [
            sys.executable,
            "-c",
            "import os, sqlite3, sys\n"
            "con = sqlite3.connect(sys.argv[1], isolation_level=None)\n"
            "con.execute(\"UPDATE cells SET message = 'in the wal' WHERE formulation = 'dp'\")\n"
            "os._exit(0)\n",
            str(db),
        ],
        check=True,
    )


@pytest.mark.parametrize("with_wal", [False, True])
def test_a_store_on_a_read_only_mount_is_reported(tiny, tmp_path, with_wal):
    db = copy(tiny, tmp_path / "ro")
    if with_wal:
        _left_in_wal(db)
        assert Path(f"{db}-wal").stat().st_size > 0
    with read_only_folder(db.parent):
        assert not os.access(db.parent, os.W_OK) or IS_ROOT
        out = tmp_path / "report"
        report = uavbench("report", "--db", str(db), "-o", str(out), "-q")
        assert report.returncode == 0, report.stderr
        assert "from 2 cells" in report.stdout
        csv = tmp_path / "c.csv"
        exported = uavbench("run", "--db", str(db), "--export-only", "--export", str(csv))
        assert exported.returncode == 0, exported.stderr
        assert ("in the wal" in csv.read_text()) == with_wal  # the committed change in the WAL is read
        refused = uavbench("run", config_of(tiny), "--db", str(db), "-q")
        assert refused.returncode == 2 and "Traceback" not in refused.stderr


# --------------------------------------------------------------------------- foreign and corrupt files


def test_another_programs_sqlite_file_is_refused_and_left_untouched(tiny, tmp_path):
    other = tmp_path / "their.db"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE cells (a, b)")  # their 'cells', not ours
    con.execute("CREATE TABLE notes (x)")
    con.execute("INSERT INTO cells VALUES (1, 2)")
    con.commit()
    con.close()
    before, listing = digest(other), sorted(os.listdir(tmp_path))
    one_error_line(
        uavbench("run", config_of(tiny), "--db", str(other), "-q"), "not a uavbench results store", "left untouched"
    )
    one_error_line(uavbench("report", "--db", str(other), "-o", str(tmp_path / "r"), "-q"), "not a uavbench")
    one_error_line(
        uavbench("run", "--db", str(other), "--export-only", "--export", str(tmp_path / "c.csv")), "not a uavbench"
    )
    assert digest(other) == before and sorted(os.listdir(tmp_path)) == listing
    text = tmp_path / "notes.txt"
    text.write_text("not a database\n")
    one_error_line(uavbench("run", config_of(tiny), "--db", str(text), "-q"), "not an SQLite file")
    assert text.read_text() == "not a database\n"


def _overwrite_cells_page(db: Path) -> None:
    """Garbage over the middle of the file: the cells table's root page (not the header page)."""
    ((root,),) = query(db, "SELECT rootpage FROM sqlite_master WHERE name = 'cells'")
    ((size,),) = query(db, "PRAGMA page_size")
    assert root > 1
    with db.open("r+b") as fh:
        fh.seek((root - 1) * size + 16)
        fh.write(bytes((i * 37 + 11) % 256 for i in range(size - 32)))


CORRUPTIONS = {
    "mid-file overwrite": (_overwrite_cells_page, "corrupt"),
    "bad JSON": (
        lambda db: _sql(db, "UPDATE cells SET trips = '{\"a\": [1,' WHERE formulation = 'dp'"),
        "no valid JSON in column 'trips'",
    ),
    "text in a number": (
        lambda db: _sql(db, "UPDATE cells SET objective = 'twelve' WHERE formulation = 'dp'"),
        "'twelve' in the numeric column 'objective'",
    ),
    "foreign cells table": (
        lambda db: _sql(db, "DROP TABLE cells", "CREATE TABLE cells (id INTEGER, label TEXT)"),
        "'cells' table is not uavbench's",
    ),
}


def _sql(db: Path, *statements: str) -> None:
    con = sqlite3.connect(db)
    for statement in statements:
        con.execute(statement)
    con.commit()
    con.close()


@pytest.mark.parametrize("fault", list(CORRUPTIONS))
def test_a_corrupt_store_is_one_line_for_every_command(tiny, tmp_path, fault):
    db = copy(tiny, tmp_path / "corrupt")
    damage, words = CORRUPTIONS[fault]
    damage(db)
    before = digest(db)
    one_error_line(uavbench("run", config_of(tiny), "--db", str(db), "-q"), words)
    one_error_line(uavbench("report", "--db", str(db), "-o", str(tmp_path / "r"), "-q"), words)
    one_error_line(uavbench("run", "--db", str(db), "--export-only", "--export", str(tmp_path / "c.csv")), words)
    assert digest(db) == before  # nothing written into a damaged store
