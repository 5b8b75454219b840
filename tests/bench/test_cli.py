"""The command line as a user meets it: real processes, one clear line on bad input, exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.reference_data import BENDERS_CASE

REFERENCE = BENDERS_CASE


def run(*args: str, check_code: int | None = 0) -> subprocess.CompletedProcess[str]:
    proc = subprocess.run([sys.executable, "-m", "uavbench", *args], capture_output=True, text=True, timeout=300)
    if check_code is not None:
        assert proc.returncode == check_code, (proc.returncode, proc.stdout, proc.stderr)
    return proc


def assert_one_clear_line(proc: subprocess.CompletedProcess[str], fragment: str) -> None:
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip() and "HiGHS" not in ln and "THIRD_PARTY" not in ln]
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0], lines[0]
    assert "Traceback" not in proc.stderr


@pytest.fixture(scope="module")
def instance_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "k6.json"
    run("generate", "--sensors", "6", "--seed", "3", "-o", str(path))
    return path


def test_generate_is_deterministic(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    run("generate", "-K", "5", "--seed", "9", "--layout", "clustered", "--speed", "ME", "-o", str(a))
    run("generate", "-K", "5", "--seed", "9", "--layout", "clustered", "--speed", "ME", "-o", str(b))
    assert a.read_bytes() == b.read_bytes()
    assert json.loads(a.read_text())["layout"]["params"]["speed_mps"] == 10.2


def test_solve_json_contract(instance_file):
    proc = run(
        "solve", str(instance_file), "--formulation", "flow-strong", "--solver", "highs", "--lambda", "0.5", "--json"
    )
    data = json.loads(proc.stdout)  # stdout holds the JSON alone (no solver banner)
    for key in (
        "status",
        "objective",
        "bound",
        "gap",
        "energy_j",
        "avg_aoi_s",
        "trips",
        "solve_time_s",
        "build_time_s",
        "formulation",
        "solver",
        "normalisation",
    ):
        assert key in data
    assert data["status"] == "optimal"
    assert set(data["normalisation"]) >= {"e_min", "e_max", "a_min", "a_max"}
    assert sorted(s for t in data["trips"] for s in t) == list(range(1, 7))
    dp = json.loads(run("solve", str(instance_file), "-f", "dp", "--lambda", "0.5", "--json").stdout)
    assert dp["objective"] == pytest.approx(data["objective"], rel=1e-6)


def test_check_command_recomputes(instance_file):
    proc = run("solve", str(instance_file), "-f", "dp", "--weights", "1,30", "--json")
    data = json.loads(proc.stdout)
    trips = ";".join(",".join(map(str, t)) for t in data["trips"])
    checked = json.loads(run("check", str(instance_file), "--trips", trips).stdout)
    assert checked["energy_j"] == pytest.approx(data["energy_j"], rel=1e-12)


def test_import_dat_and_reference_optimum(tmp_path):
    out = tmp_path / "ref.json"
    run("import-dat", str(REFERENCE / "T_coef.dat"), str(REFERENCE / "E_coef.dat"), "-o", str(out))
    data = json.loads(run("solve", str(out), "-f", "flow-strong", "-s", "highs", "--weights", "1,1", "--json").stdout)
    assert data["objective"] == pytest.approx(895.2498744759, rel=1e-9)


def test_export_mps_solves_to_same_optimum(tmp_path, instance_file):
    import highspy

    mps = tmp_path / "m.mps"
    run("export-mps", str(instance_file), "-f", "flow", "--weights", "1,30", "-o", str(mps))
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", 1e-9)
    h.readModel(str(mps))
    h.run()
    dp = json.loads(run("solve", str(instance_file), "-f", "dp", "--weights", "1,30", "--json").stdout)
    assert h.getInfo().objective_function_value == pytest.approx(dp["objective"], rel=1e-6)


def test_solvers_listing():
    rows = json.loads(run("solvers", "--json").stdout)
    names = {r["name"]: r for r in rows}
    assert names["highs"]["available"] and "mip" in names["highs"]["capabilities"]
    assert "gurobi" in names


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["solve", "{inst}", "-f", "flow", "-s", "nosuch", "--lambda", "0.5"], "unknown solver 'nosuch'"),
        (["solve", "{inst}", "-f", "nosuch", "-s", "highs", "--lambda", "0.5"], "unknown formulation 'nosuch'"),
        (["solve", "{inst}", "-f", "flow", "-s", "highs", "--lambda", "1.5"], "lambda must lie in [0, 1]"),
        (["solve", "{inst}", "-f", "flow", "--lambda", "0.5"], "needs a solver"),
        (["solve", "{inst}", "-f", "flow", "-s", "highs", "--weights", "0,0"], "at least one objective weight"),
        (["solve", "/nonexistent.json", "-f", "dp", "--lambda", "0.5"], "cannot read instance file"),
        (["solve", "{bad}", "-f", "dp", "--lambda", "0.5"], "not square"),
        (["import-dat", "/nonexistent", "/nonexistent", "-o", "/tmp/x.json"], "cannot read coefficient file"),
    ],
)
def test_bad_input_gets_one_line_and_exit_2(tmp_path, instance_file, args, fragment):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"time_s": [[0, 1, 2], [1, 0, 1]], "energy_j": [[0, 1, 2], [1, 0, 1]]}))
    argv = [a.format(inst=instance_file, bad=bad) for a in args]
    proc = run(*argv, check_code=2)
    assert_one_clear_line(proc, fragment)


def test_dp_too_large_is_not_applicable(tmp_path):
    big = tmp_path / "k20.json"
    run("generate", "-K", "20", "-o", str(big))
    proc = run("solve", str(big), "-f", "dp", "--weights", "1,1", check_code=2)
    assert_one_clear_line(proc, "limited to K <= 16")


def test_time_limit_is_one_line_and_exit_3(tmp_path):
    big = tmp_path / "k25.json"
    run("generate", "-K", "25", "--seed", "1", "-o", str(big))
    proc = run(
        "solve", str(big), "-f", "flow", "-s", "highs", "--weights", "1,30", "--time-limit", "1", "--json", check_code=3
    )
    assert_one_clear_line(proc, "time limit of 1 s reached")
    data = json.loads(proc.stdout)
    assert data["status"] == "time_limit"
    assert data["trips"] is None or data["gap"] is not None


def test_demo_runs_and_routes_agree():
    proc = run("demo", "--sensors", "6")
    assert "exact routes agree: yes" in proc.stdout


# --------------------------------------------------------------------------- help, defaults, ranges


def _subparsers(parser):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


def test_every_option_of_every_subcommand_has_help_and_shows_its_default():
    import argparse

    from uavbench.cli import build_parser

    parser = build_parser()
    commands = dict(_subparsers(parser))
    assert {
        "demo",
        "generate",
        "import-dat",
        "solve",
        "check",
        "export-mps",
        "front",
        "refine",
        "run",
        "report",
    } <= set(commands)
    missing = []
    for name, sub in commands.items():
        formatter = sub._get_formatter()
        for action in sub._actions:
            if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
                continue
            label = f"{name} {'/'.join(action.option_strings) or action.dest}"
            if not action.help or action.help == argparse.SUPPRESS:
                missing.append(f"{label}: no help")
                continue
            shown = formatter._expand_help(action) if formatter._get_help_string(action) else ""
            takes_value = action.nargs != 0
            optional = bool(action.option_strings) or action.nargs == "?"
            if takes_value and optional and not action.required and "default" not in shown:
                missing.append(f"{label}: no default shown ({shown!r})")
    assert not missing, missing


def test_help_names_the_valid_choices():
    from uavbench.formulations import formulation_names
    from uavbench.formulations.solvers import solver_names

    def help_text(command: str) -> str:
        env = {**os.environ, "COLUMNS": "2000"}  # no line breaks inside names
        proc = subprocess.run(
            [sys.executable, "-m", "uavbench", command, "--help"],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
            check=True,
        )
        return proc.stdout

    text = help_text("solve")
    assert all(name in text for name in formulation_names()) and all(name in text for name in solver_names())
    gen = help_text("generate")
    for word in ("uniform", "clustered", "centre", "corner", "ME", "MR", "MAX", "(default: 0)"):
        assert word in gen
    assert "default 300 s" in text and "budget of 10 s" in text


def test_heuristic_budget_matches_the_heuristic():
    from uavbench.cli import HEURISTIC_BUDGET_S, solve_time_limit
    from uavbench.formulations.heuristic import DEFAULT_TIME_LIMIT_S

    assert HEURISTIC_BUDGET_S == DEFAULT_TIME_LIMIT_S
    assert solve_time_limit("flow", None) == 300.0 and solve_time_limit("flow", 7.0) == 7.0


def test_solve_has_a_default_time_limit_and_auto_defaults_to_highs(instance_file):
    data = json.loads(run("solve", str(instance_file), "-f", "auto", "--weights", "1,30", "--json").stdout)
    assert data["status"] == "optimal" and data["solver"] == "highs" and data["extra"]["auto_route"] == "dp"
    assert data["time_limit_s"] == 300.0
    dp = json.loads(run("solve", str(instance_file), "-f", "dp", "--weights", "1,30", "--json").stdout)
    assert data["objective"] == pytest.approx(dp["objective"], rel=1e-9)


def test_check_prints_strict_json(instance_file):
    def strict(token: str) -> float:
        raise AssertionError(f"not JSON: {token}")

    proc = run("check", str(instance_file), "--trips", "1,2,3;4,5,6", "--json")
    data = json.loads(proc.stdout, parse_constant=strict)
    assert data["trips"] == [[1, 2, 3], [4, 5, 6]] and data["energy_j"] > 0


# --------------------------------------------------------------------------- every user error: one line, exit 2


def assert_exactly_one_line(proc: subprocess.CompletedProcess[str], fragment: str) -> None:
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert len(lines) == 1, proc.stderr
    assert fragment in lines[0], lines[0]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("bad")
    ok = [[0, 1, 2], [1, 0, 1], [2, 1, 0]]
    files = {
        "deep": d / "deep.json",
        "binary_dat": d / "binary.dat",
        "binary_json": d / "binary.json",
        "duplicate": d / "duplicate.json",
        "version_true": d / "version_true.json",
        "huge": d / "huge.json",
        "good_dat": d / "good.dat",
    }
    files["deep"].write_text("[" * 100000 + "]" * 100000)
    files["binary_dat"].write_bytes(bytes(range(256)))
    files["binary_json"].write_bytes(b"\xff\xfe{\x00}")
    other = [[0, 9, 9], [9, 0, 9], [9, 9, 0]]
    files["duplicate"].write_text(f'{{"time_s": {ok}, "energy_j": {ok}, "energy_j": {other}}}')
    files["version_true"].write_text(json.dumps({"version": True, "time_s": ok, "energy_j": ok}))
    files["huge"].write_text(json.dumps({"time_s": [[0, 1e308, 2], [1, 0, 1], [2, 1, 0]], "energy_j": ok}))
    files["good_dat"].write_text(json.dumps(ok))
    return files


BAD_INPUTS = [
    # output paths that cannot be written, refused before any computing
    (["generate", "-K", "3", "-o", "/missing/dir/x.json"], "folder '/missing/dir' does not exist"),
    (["generate", "-K", "3", "-o", "{tmp}"], "it is a folder"),
    (["import-dat", "{good_dat}", "{good_dat}", "-o", "/missing/dir/x.json"], "does not exist"),
    (["export-mps", "{inst}", "-f", "flow", "--weights", "1,30", "-o", "/missing/dir/x.mps"], "does not exist"),
    (["front", "{inst}", "--plot", "/missing/dir/f.png"], "does not exist"),
    (["front", "{inst}", "--plot", "{tmp}/f.unknown"], "the suffix must be one of"),
    (["refine", "{inst}", "-f", "dp", "--lambda", "0.5", "--plot", "/missing/dir/r.png"], "does not exist"),
    (["run", "smoke", "--db", "{tmp}/r.db", "--export", "/missing/dir/c.csv"], "does not exist"),
    (["run", "smoke", "--db", "{tmp}/r.db", "--export", "{tmp}/c.txt"], "the suffix must be one of"),
    (["run", "smoke", "--db", "/missing/dir/r.db"], "does not exist"),
    # malformed files
    (["solve", "{deep}", "-f", "dp", "--weights", "1,1"], "nested too deeply"),
    (["import-dat", "{binary_dat}", "{good_dat}", "-o", "{tmp}/x.json"], "is not UTF-8 text"),
    (["solve", "{binary_json}", "-f", "dp", "--weights", "1,1"], "is not UTF-8 text"),
    (["solve", "{duplicate}", "-f", "dp", "--weights", "1,1"], "the key 'energy_j' appears twice"),
    (["check", "{version_true}", "--trips", "1;2"], "version True is not supported"),
    # values outside the documented ranges
    (["solve", "{huge}", "-f", "dp", "--weights", "1,1"], "arc values must lie in [0, 1e+09]"),
    (["check", "{huge}", "--trips", "1;2", "--json"], "arc values must lie in [0, 1e+09]"),
    (["solve", "{inst}", "-f", "dp", "--weights", "1e308,1e308"], "each weight must lie in [0, 1e+06]"),
    (["export-mps", "{inst}", "-f", "flow", "--weights", "1e308,1", "-o", "{tmp}/m.mps"], "must lie in [0, 1e+06]"),
    (["solve", "{inst}", "-f", "dp", "--weights", "nan,1"], "each weight must lie in"),
    (
        ["solve", "{inst}", "-f", "flow", "-s", "highs", "--weights", "1,30", "--threads", "100000"],
        "thread count must lie in 1..",
    ),
    (["solve", "{inst}", "-f", "flow", "-s", "highs", "--weights", "1,30", "--threads", "0"], "expected a number >= 1"),
    (["front", "{inst}", "--threads", "100000"], "thread count must lie in 1.."),
    (["refine", "{inst}", "-f", "dp", "--lambda", "0.5", "--threads", "100000"], "thread count must lie in 1.."),
    (["solve", "{inst}", "-f", "dp", "--weights", "1,30", "--time-limit", "-5"], "positive number of seconds"),
    (["solve", "{inst}", "-f", "dp", "--weights", "1,30", "--time-limit", "nan"], "positive number of seconds"),
    (["generate", "-K", "3", "--seed", "-1", "-o", "{tmp}/x.json"], "seed must be a whole number >= 0"),
    (["demo", "--seed", "-3"], "seed must be a whole number >= 0"),
    (["demo", "--lambda", "2"], "lambda must lie in [0, 1]"),
    (["demo", "--solver", "clarabel"], "solves no integer programs"),
    (["demo", "--solver", "nosuch"], "unknown solver 'nosuch'"),
    (["solve", "{inst}", "-f", "dp"], "one of the arguments --lambda --weights is required"),
    # matrix configs
    (["run", "{cfg_threads}", "--db", "{tmp}/r.db", "--dry-run"], "'threads' must lie in 1.."),
    (["run", "{cfg_seeds}", "--db", "{tmp}/r.db", "--dry-run"], "'seeds' must be whole numbers >= 0"),
    (["run", "{cfg_lambdas}", "--db", "{tmp}/r.db", "--dry-run"], "'lambdas' is empty"),
    (["run", "{cfg_weights}", "--db", "{tmp}/r.db", "--dry-run"], "each weight must lie in [0, 1e+06]"),
]


@pytest.mark.parametrize(("args", "fragment"), BAD_INPUTS, ids=[" ".join(a[:1] + a[-2:]) for a, _ in BAD_INPUTS])
def test_every_user_error_is_one_line_and_exit_2(tmp_path, instance_file, bad_files, args, fragment):
    base = '[[instances]]\nname = "a"\nsensors = 3\n'
    configs = {
        "cfg_threads": "threads = 100000\n" + base,
        "cfg_seeds": base + "seeds = [-1, 2]\n",
        "cfg_lambdas": "lambdas = []\n" + base,
        "cfg_weights": "weights = [[1e308, 1.0]]\n" + base,
    }
    names = {key: str(path) for key, path in bad_files.items()}
    for key, text in configs.items():
        (tmp_path / f"{key}.toml").write_text(text)
        names[key] = str(tmp_path / f"{key}.toml")
    argv = [a.format(inst=instance_file, tmp=tmp_path, **names) for a in args]
    proc = run(*argv, check_code=None)
    assert_exactly_one_line(proc, fragment)
    assert proc.stdout == "", proc.stdout  # nothing printed before the error, nothing computed
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "r.db").exists()


@pytest.mark.parametrize("formulation", ["position-rcf", "bpc", "position-bc", "energy-bc"])
def test_a_mip_route_on_an_lp_only_solver_is_refused_before_any_work(instance_file, formulation):
    proc = run("solve", str(instance_file), "-f", formulation, "-s", "clarabel", "--weights", "1,1", check_code=2)
    assert_one_clear_line(proc, "clarabel solves no integer programs")
