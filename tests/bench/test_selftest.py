"""The README's test command runs both parts whatever the first gives, and passes only when both
exit 0 (pytest's 5, no tests collected, is a failure). Real child interpreters."""

from __future__ import annotations

from uavbench.selftest import PARTS, ROOT, STATIC, main, run_parts


def test_both_parts_run_and_any_nonzero_exit_fails(capsys, tmp_path):
    ran = tmp_path / "second-ran"
    code = run_parts(
        [("first", ("-c", "import sys; sys.exit(5)")), ("second", ("-c", f"open({str(ran)!r}, 'w').close()"))],
        cwd=tmp_path,
    )
    out = capsys.readouterr().out
    assert code == 1 and ran.exists()
    assert "first FAILED: no tests collected (exit 5)" in out and "second passed (exit 0)" in out


def test_all_parts_passing_is_success(capsys, tmp_path):
    assert run_parts([("a", ("-c", "pass")), ("b", ("-c", "pass"))], cwd=tmp_path) == 0
    assert capsys.readouterr().out.count("passed (exit 0)") == 2


def test_the_gates_part_compares_with_the_committed_baseline():
    gates = dict(PARTS)["perf gates"]
    assert gates[0] == "tests/perf" and "--benchmark-compare=bench/perf/baselines/timings.json" in gates


def test_arguments_are_refused_in_one_line(capsys):
    assert main(["-x"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def _static(*names: str) -> list[tuple[str, tuple[str, ...]]]:
    return [(name, args) for name, args in STATIC if name in names]


def test_the_static_checks_run_first_over_the_whole_tree():
    assert [name for name, _ in STATIC] == ["ruff check", "ruff format", "mypy"]
    assert dict(STATIC)["ruff format"][-3:] == ("--check", "--no-cache", ".")
    assert dict(STATIC)["mypy"] == ("-m", "mypy")  # what it checks is [tool.mypy] in pyproject.toml


def test_a_badly_formatted_file_fails_the_static_stage_with_a_summary_line(capsys, tmp_path):
    (tmp_path / "pyproject.toml").write_text("[tool.ruff]\nline-length = 120\n")
    (tmp_path / "good.py").write_text('"""Formatted."""\n\nVALUE = {"a": 1}\n')
    assert run_parts(_static("ruff check", "ruff format"), cwd=tmp_path) == 0
    assert "all 2 parts passed" in capsys.readouterr().out
    (tmp_path / "bad.py").write_text('"""Not formatted."""\nVALUE={ "a":1 }\n')
    assert run_parts(_static("ruff check", "ruff format"), cwd=tmp_path) == 1
    out = capsys.readouterr().out
    assert "ruff check passed (exit 0)" in out and "ruff format FAILED (exit 1)" in out
    assert out.rstrip().splitlines()[-1] == "uavbench selftest: FAILED: 1 of 2 parts (ruff format)"


def test_a_type_error_fails_the_mypy_part(capsys, tmp_path):
    # the checkout's cache (warm after the static stage or any mypy run: the standard library is read once)
    cache = ROOT / ".mypy_cache"
    (tmp_path / "pyproject.toml").write_text(f'[tool.mypy]\npackages = ["pkg"]\ncache_dir = "{cache.as_posix()}"\n')
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("def f() -> int:\n    return 1\n")
    (tmp_path / "pkg" / "bad.py").write_text("from pkg import f\n\nTEXT: str = f()\n")
    assert run_parts(_static("mypy"), cwd=tmp_path) == 1
    out = capsys.readouterr().out
    assert "mypy FAILED (exit 1)" in out and out.rstrip().endswith("FAILED: 1 of 1 parts (mypy)")
