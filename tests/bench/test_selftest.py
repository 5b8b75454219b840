"""The README's test command runs both parts whatever the first gives, and passes only when both
exit 0 (pytest's 5, no tests collected, is a failure). Real child interpreters."""

from __future__ import annotations

from uavbench.selftest import PARTS, main, run_parts


def test_both_parts_run_and_any_nonzero_exit_fails(capsys, tmp_path):
    ran = tmp_path / "second-ran"
    code = run_parts([("first", ("-c", "import sys; sys.exit(5)")),
                      ("second", ("-c", f"open({str(ran)!r}, 'w').close()"))], cwd=tmp_path)
    out = capsys.readouterr().out
    assert code == 1 and ran.exists()
    assert "first FAILED: no tests collected (exit 5)" in out and "second passed (exit 0)" in out


def test_all_parts_passing_is_success(capsys, tmp_path):
    assert run_parts([("a", ("-c", "pass")), ("b", ("-c", "pass"))], cwd=tmp_path) == 0
    assert capsys.readouterr().out.count("passed (exit 0)") == 2


def test_the_gates_part_compares_with_the_committed_baseline():
    gates = dict(PARTS)["perf gates"]
    assert gates[0] == "bench/perf" and "--benchmark-compare=bench/perf/baselines/timings.json" in gates


def test_arguments_are_refused_in_one_line(capsys):
    assert main(["-x"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
