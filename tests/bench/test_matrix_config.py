"""Reading a matrix config: the shipped ones parse, and every bad value is one line naming it."""

from __future__ import annotations

import pytest

from uavbench.errors import UserError
from uavbench.matrix.config import load_config, parse_config


def test_shipped_configs_parse():
    for name in ("default", "smoke", "paper"):
        cfg = load_config(name)
        assert cfg.name == name and cfg.instance_sets
    paper = load_config("paper")
    assert len(paper.lambdas) == 101 and paper.lambdas[1] == 0.01


def test_config_errors_are_one_line(tmp_path):
    base = '[[instances]]\nname = "a"\nsensors = 4\n'
    for text, fragment in [
        ('colour = "red"\n' + base, "unknown key 'colour'"),
        ("lambdas = [1.5]\n" + base, "every lambda must lie in [0, 1]"),
        ('[[instances]]\nname = "a"\nseeds = "1..3"\n', "needs 'sensors'"),
        ('[[instances]]\nname = "a"\nsensors = 4\nseeds = "3..1"\n', "empty"),
        ("weights = [[1]]\n" + base, "[a, b] pairs"),
        ("time_limit_s = -1\n" + base, "must be positive"),
        ("name = \n", "not valid TOML"),
    ]:
        with pytest.raises(UserError, match=None) as info:
            parse_config(text, "t.toml", tmp_path)
        assert fragment in str(info.value) and "\n" not in str(info.value)
    cfg = parse_config(
        'lambdas = {start = 0, stop = 1, step = 0.25}\n[[instances]]\nname = "a"\nsensors = [4, 5]\n'
        'seeds = "1..3"\nlayout = ["uniform", "clustered"]\n',
        "t.toml",
        tmp_path,
    )
    assert cfg.lambdas == (0.0, 0.25, 0.5, 0.75, 1.0)
    assert len(cfg.instance_sets[0].generators) == 2 * 3 * 2


def test_config_ranges_threads_seeds_and_objectives(tmp_path):
    from uavbench.user_input import machine_cores

    base = '[[instances]]\nname = "a"\nsensors = 4\n'
    for text, fragment in [
        ("threads = 100000\n" + base, f"'threads' must lie in 1..{machine_cores()}"),
        (base + "seeds = [-1]\n", "'seeds' must be whole numbers >= 0"),
        (base + 'seeds = "-3..2"\n', "'seeds' must be whole numbers >= 0"),
        (base + "seeds = []\n", "'seeds' is empty"),
        ("lambdas = []\n" + base, "'lambdas' is empty"),
        (base + "lambdas = []\n", "'lambdas' is empty"),
        ("weights = []\n" + base, "'weights' is empty"),
        ("weights = [[1e308, 1e308]]\n" + base, "each weight must lie in [0, 1e+06]"),
        ("weights = [[0, 0]]\n" + base, "at least one objective weight must be positive"),
    ]:
        with pytest.raises(UserError) as info:
            parse_config(text, "t.toml", tmp_path)
        assert fragment in str(info.value) and "\n" not in str(info.value), (text, str(info.value))
    cfg = parse_config(f"threads = {machine_cores()}\n" + base + "seeds = [0, 3]\n", "t.toml", tmp_path)
    assert cfg.threads == machine_cores() and cfg.lambdas == (0.5,)  # no objective given: lambda 0.5
