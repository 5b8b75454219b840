import json
import math

import numpy as np
import pytest

from tests.reference_data import BENDERS_CASE
from uavbench.instances.fileformat import dumps, import_coefficients, instance_from_dict, load, save
from uavbench.instances.generate import generate
from uavbench.instances.instance import InstanceError, TriangleInequalityWarning, make_instance

REFERENCE = BENDERS_CASE


def write(tmp_path, data, name="inst.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def test_generation_is_deterministic_to_the_byte():
    a, b = generate(9, seed=4, layout="clustered"), generate(9, seed=4, layout="clustered")
    assert dumps(a) == dumps(b)
    assert dumps(generate(9, seed=5)) != dumps(generate(9, seed=4))


def test_layouts_stay_in_the_square_and_depot_positions():
    for layout in ("uniform", "clustered"):
        inst = generate(30, seed=1, layout=layout, side_m=800.0)
        xy = inst.layout.sensors_xy
        assert xy.min() >= 0 and xy.max() <= 800.0
    assert list(generate(3, depot="centre").layout.depot_xy) == [500.0, 500.0]
    assert list(generate(3, depot="corner").layout.depot_xy) == [0.0, 0.0]


def test_per_sensor_data_sizes():
    inst = generate(6, seed=2, data_mbit=(100.0, 900.0))
    bits = inst.layout.data_bits
    assert len(set(bits.tolist())) == 6 and bits.min() >= 100e6 and bits.max() <= 900e6
    hover = bits / inst.layout.params.rate_bps
    # arc time out of a sensor minus the flight part is its own hover time
    dist = np.linalg.norm(inst.layout.sensors_xy[0] - inst.layout.depot_xy)
    assert inst.time_s[1, 0] == pytest.approx(hover[0] + dist / inst.layout.params.speed_mps)


def test_round_trip_keeps_matrices_and_layout(tmp_path):
    inst = generate(7, seed=3)
    path = tmp_path / "a.json"
    save(inst, path)
    back = load(path)
    assert np.array_equal(back.time_s, inst.time_s) and np.array_equal(back.energy_j, inst.energy_j)
    assert back.layout is not None and back.content_hash() == inst.content_hash()


def test_matrices_only_file_is_accepted(tmp_path):
    data = {"time_s": [[0, 1, 2], [1, 0, 1], [2, 1, 0]], "energy_j": [[0, 3, 4], [3, 0, 3], [4, 3, 0]]}
    inst = load(write(tmp_path, data))
    assert inst.num_sensors == 2 and inst.layout is None


def test_diagonal_is_ignored():
    inst = make_instance([[9e9, 1], [1, 7e7]], [[5, 1], [1, 5]])
    assert inst.time_s[0, 0] == 0 and inst.energy_j[1, 1] == 0


GOOD_T = [[0, 1, 2], [1, 0, 1], [2, 1, 0]]


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"time_s": [[0, 1], [1, 0, 2]], "energy_j": [[0, 1], [1, 0]]}, "row 1 has 3 entries"),
        ({"time_s": [[0, 1, 2], [1, 0, 1]], "energy_j": [[0, 1, 2], [1, 0, 1]]}, "not square"),
        ({"time_s": GOOD_T, "energy_j": [[0, 1], [1, 0]]}, "is 3x3 but 'energy_j' is 2x2"),
        ({"time_s": [[0]], "energy_j": [[0]]}, "K >= 1"),
        ({"time_s": [], "energy_j": []}, "empty"),
        ({"time_s": GOOD_T}, "missing the key 'energy_j'"),
        ({"name": "x"}, "missing the keys"),
        ({"time_s": [[0, -1, 2], [1, 0, 1], [2, 1, 0]], "energy_j": GOOD_T}, "negative"),
        ({"time_s": [[0, "a", 2], [1, 0, 1], [2, 1, 0]], "energy_j": GOOD_T}, "not a number"),
        ({"time_s": GOOD_T, "energy_j": GOOD_T, "version": 7}, "version 7 is not supported"),
        ({"time_s": GOOD_T, "energy_j": GOOD_T, "format": "other"}, "'format'"),
        ([1, 2, 3], "JSON object"),
        ({"layout": {"depot_xy": [0, 0], "sensors_xy": [], "data_bits": []}}, "K >= 1"),
        ({"layout": {"depot_xy": [0, 0], "sensors_xy": [[1, 1]], "data_bits": [1, 2]}}, "one entry per sensor"),
        ({"layout": {"depot_xy": [0, 0], "sensors_xy": [[1, 1]]}}, "missing the key 'data_bits'"),
        (
            {"layout": {"depot_xy": [0, 0], "sensors_xy": [[1, 1]], "data_bits": [1], "params": {"speed_mps": -1}}},
            "speed_mps",
        ),
    ],
)
def test_invalid_instances_name_the_problem(tmp_path, data, message):
    with pytest.raises(InstanceError, match=message):
        load(write(tmp_path, data))


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_values_rejected(tmp_path, token):
    text = f'{{"time_s": [[0, {token}], [1, 0]], "energy_j": [[0, 1], [1, 0]]}}'
    with pytest.raises(InstanceError, match="not a finite number"):
        load(write(tmp_path, text))


def test_non_finite_in_memory_rejected():
    with pytest.raises(InstanceError, match="finite"):
        make_instance([[0, math.nan], [1, 0]], [[0, 1], [1, 0]])


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(InstanceError, match="cannot read"):
        load(tmp_path / "missing.json")
    with pytest.raises(InstanceError, match="not valid JSON"):
        load(write(tmp_path, "{not json"))
    with pytest.raises(InstanceError, match="not UTF-8"):
        (tmp_path / "bin.json").write_bytes(b"\xff\xfe\x00")
        load(tmp_path / "bin.json")


def test_layout_and_matrices_must_agree(tmp_path):
    from uavbench.instances.fileformat import instance_to_dict

    data = instance_to_dict(generate(3, seed=1))
    data["time_s"][1][2] += 1.0
    with pytest.raises(InstanceError, match="do not match its layout"):
        instance_from_dict(data)


def test_triangle_inequality_breach_warns_but_loads():
    t = [[0, 10, 1], [10, 0, 1], [1, 1, 0]]  # 0->1 costs 10 but 0->2->1 costs 2
    with pytest.warns(TriangleInequalityWarning, match="triangle inequality"):
        inst = make_instance(t, GOOD_T)
    assert inst.num_sensors == 2


def test_generated_instances_satisfy_triangle_inequality(recwarn):
    from uavbench.instances.instance import triangle_violation

    inst = generate(12, seed=7)
    assert triangle_violation(inst.time_s) is None and triangle_violation(inst.energy_j) is None


def test_import_reference_coefficients():
    inst = import_coefficients(REFERENCE / "T_coef.dat", REFERENCE / "E_coef.dat")
    assert inst.num_sensors == 8
    raw = json.loads((REFERENCE / "T_coef.dat").read_text())
    assert inst.time_s[0, 1] == raw[0][1] and inst.time_s[0, 0] == 0.0  # diagonal filler dropped


def test_import_never_executes_code(tmp_path):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.dat"
    evil.write_text(f"[[0, __import__('os').system('touch {marker}')], [1, 0]]")
    good = tmp_path / "good.dat"
    good.write_text("[[0, 1], [1, 0]]")
    with pytest.raises(InstanceError, match="not a nested list of numbers"):
        import_coefficients(evil, good)
    assert not marker.exists()
