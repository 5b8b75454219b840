"""solver_output(): what native code writes to fd 1 and fd 2 is captured (quiet), sent to stderr
(verbose) or left alone (a matrix worker), by the process's mode. Real file descriptors, real C
stdio (printf through ctypes) and, in a fresh interpreter, the real HiGHS banner."""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys

import pytest

from uavbench.formulations.solvers import native_output
from uavbench.formulations.solvers.native_output import captured_text, clear_captured, set_mode, solver_output


@pytest.fixture(autouse=True)
def _restore_mode():
    before = native_output.mode()
    clear_captured()
    yield
    set_mode(before)
    clear_captured()


def _native_writes(tag: str) -> None:
    """Write as C code does: straight to the fds, and through C stdio's (buffered) stdout."""
    os.write(1, f"{tag}-fd1\n".encode())
    os.write(2, f"{tag}-fd2\n".encode())
    ctypes.CDLL(None).printf(f"{tag}-printf\n".encode())


def test_quiet_mode_keeps_native_output_off_both_streams(capfd):
    set_mode("quiet")
    print("before", flush=True)
    with solver_output():
        _native_writes("solver")
    print("after", flush=True)
    out, err = capfd.readouterr()
    assert out == "before\nafter\n" and err == ""
    kept = captured_text()
    assert "solver-fd1" in kept and "solver-fd2" in kept and "solver-printf" in kept


def test_stderr_mode_shows_native_output_on_stderr_only(capfd):
    set_mode("stderr")
    with solver_output():
        _native_writes("verbose")
    out, err = capfd.readouterr()
    assert out == ""
    assert "verbose-fd1" in err and "verbose-fd2" in err and "verbose-printf" in err
    assert captured_text() == ""


def test_inherit_mode_redirects_nothing(capfd):
    set_mode("inherit")
    with solver_output():
        os.write(1, b"cell-log-1\n")
        os.write(2, b"cell-log-2\n")
    out, err = capfd.readouterr()
    assert out == "cell-log-1\n" and err == "cell-log-2\n"


def test_nested_use_keeps_the_outer_redirection_until_the_end(capfd):
    set_mode("quiet")
    with solver_output():
        with solver_output():
            os.write(1, b"inner\n")
        os.write(1, b"outer-after-inner\n")
    os.write(1, b"outside\n")
    out, _ = capfd.readouterr()
    assert out == "outside\n"
    assert "inner" in captured_text() and "outer-after-inner" in captured_text()


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="unknown solver-output mode"):
        set_mode("loud")


def test_highs_banner_is_captured_by_the_adapter_in_a_fresh_process():
    """HiGHS prints its banner on the first Highs() of a process: only a new interpreter shows it."""
    code = (
        "from uavbench.formulations.solvers import get_solver\n"
        "from uavbench.formulations.solvers.native_output import captured_text\n"
        "from uavbench.formulations.model import ModelBuilder\n"
        "b = ModelBuilder('t'); b.add_var('x', 0.0, 1.0, integer=True, cost=-1.0)\n"
        "from uavbench.formulations.solvers import SolveOptions\n"
        "res = get_solver('highs').solve(b.build(), SolveOptions(threads=1))\n"
        "print('status', res.status.value)\n"
        "print('kept banner', 'Running HiGHS' in captured_text())\n"
    )
    env = {k: v for k, v in os.environ.items() if k != native_output.ENV_VAR}
    quiet = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert quiet.returncode == 0, quiet.stderr
    # highspy <= 1.16.0 prints its banner on the first Highs(); 1.16.1 only when a run logs: either way,
    # whatever native code printed stays in the capture and off both streams
    assert quiet.stdout in ("status optimal\nkept banner True\n", "status optimal\nkept banner False\n")
    assert quiet.stderr == ""
    banner_printed = quiet.stdout.endswith("True\n")
    env[native_output.ENV_VAR] = "stderr"
    loud = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert loud.returncode == 0 and "Running HiGHS" not in loud.stdout
    assert ("Running HiGHS" in loud.stderr) == banner_printed
