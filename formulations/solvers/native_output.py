"""What solvers write from native code to file descriptors 1 and 2, kept off the user's terminal.

Solver libraries print straight to the C-level stdout/stderr, past Python's ``sys.stdout``: HiGHS
its banner on the first ``Highs()`` of a process, and "Hessian has dimension ..." and matrix
warnings when Pyomo passes it a model; OR-Tools' MathOpt two ``ERROR`` lines about
``SCIPcatchEvent`` whenever SCIP runs with a callback. Adapters (and the one formulation that
drives HiGHS itself) run their native calls inside :func:`solver_output`, which does, by the mode
of the process (:func:`set_mode`):

* ``quiet`` (the default): fd 1 and fd 2 go to a temporary file while the solver runs; the text is
  kept in memory (:func:`captured_text`, the last :data:`KEPT_CHARS` characters), not shown;
* ``stderr`` (``uavbench --verbose``, ``solve --verbose``): fd 1 goes to fd 2, so everything the
  solver writes shows on stderr as it comes and stdout carries uavbench's own output alone;
* ``inherit``: nothing is redirected (a matrix worker, whose fd 1 and 2 are the cell's stored log).

The environment variable ``UAVBENCH_SOLVER_OUTPUT`` gives the starting mode. Redirection is
process-wide, so nested or concurrent uses share one redirection (the outermost one sets it up and
undoes it).
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager

MODES = ("quiet", "stderr", "inherit")
ENV_VAR = "UAVBENCH_SOLVER_OUTPUT"
#: how much captured text is kept in memory (the most recent characters)
KEPT_CHARS = 256 * 1024

_lock = threading.Lock()
_depth = 0
_saved: list[int] = []  # the fds 1 and 2 (or only 1) the outermost entry replaced
_sink: int | None = None  # the temporary file of quiet mode (reused, emptied at every outermost entry)
_kept = ""
_mode = os.environ.get(ENV_VAR, "quiet") if os.environ.get(ENV_VAR, "quiet") in MODES else "quiet"


def set_mode(mode: str) -> None:
    """``quiet``, ``stderr`` or ``inherit`` (see the module's docstring); applies to the next entry."""
    global _mode
    if mode not in MODES:
        raise ValueError(f"unknown solver-output mode {mode!r}; use one of {', '.join(MODES)}")
    _mode = mode


def mode() -> str:
    return _mode


def captured_text() -> str:
    """The solver output captured in quiet mode so far (the most recent :data:`KEPT_CHARS`)."""
    return _kept


def clear_captured() -> None:
    global _kept
    _kept = ""


def _flush() -> None:
    """Flush Python's streams and the C library's stdio buffers, so that text lands on the fd it
    was written for before the fds change."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def _begin(current: str) -> None:
    global _sink
    _flush()
    if current == "stderr":
        _saved.append(os.dup(1))
        os.dup2(2, 1)
        return
    if _sink is None:
        fd, path = tempfile.mkstemp(prefix="uavbench-solver-output-")
        os.unlink(path)  # anonymous: gone with the process
        _sink = fd
    os.ftruncate(_sink, 0)
    os.lseek(_sink, 0, os.SEEK_SET)
    _saved.extend([os.dup(1), os.dup(2)])
    os.dup2(_sink, 1)
    os.dup2(_sink, 2)


def _end() -> None:
    global _kept
    _flush()
    quiet = len(_saved) == 2
    for target, fd in zip((1, 2), _saved, strict=False):
        os.dup2(fd, target)
        os.close(fd)
    _saved.clear()
    if quiet and _sink is not None:
        size = os.lseek(_sink, 0, os.SEEK_END)
        if size:
            os.lseek(_sink, 0, os.SEEK_SET)
            chunks = []
            while len(data := os.read(_sink, 1 << 16)) > 0:
                chunks.append(data)
            _kept = (_kept + b"".join(chunks).decode("utf-8", "replace"))[-KEPT_CHARS:]


@contextmanager
def solver_output() -> Iterator[None]:
    """Run the block with native solver output handled by the process's mode (module docstring)."""
    global _depth
    with _lock:
        outermost = _depth == 0
        current = _mode
        if outermost and current != "inherit":
            _begin(current)
        _depth += 1
    try:
        yield
    finally:
        with _lock:
            _depth -= 1
            if _depth == 0 and _saved:
                _end()
