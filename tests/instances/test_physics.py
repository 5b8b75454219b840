import math

import numpy as np
import pytest

from uavbench.instances.physics import NAMED_SPEEDS_MPS, RotorcraftPower, UAVParams, arc_matrices, speed_from_name


def test_rate_matches_table_one_by_hand():
    # SNR = P_t rho0 / (sigma^2 H^2) = 0.1 * 1e-6 / (1e-14 * 1e4) = 1000
    p = UAVParams()
    assert p.rate_bps == pytest.approx(2e6 * math.log2(1001.0), rel=1e-12)
    assert 500e6 / p.rate_bps == pytest.approx(25.0822, abs=1e-4)


@pytest.mark.parametrize(("name", "watts"), [("ME", 126), ("MR", 162), ("MAX", 356)])
def test_named_speeds_give_table_one_powers(name, watts):
    assert round(RotorcraftPower().power_w(NAMED_SPEEDS_MPS[name])) == watts


def test_power_at_hover_is_model_hover_power_and_table_differs():
    rotor = RotorcraftPower()
    assert rotor.power_w(0.0) == pytest.approx(79.86 + 88.63)
    assert UAVParams().hover_power_w == 165.0
    assert UAVParams(hover_power_source="model").hover_power_w == pytest.approx(168.49)


def test_power_formula_at_one_speed_by_hand():
    v = 20.0
    blade = 79.86 * (1 + 3 * 400 / 14400)
    induced = 88.63 * math.sqrt(math.sqrt(1 + 160000 / (4 * 4.03**4)) - 400 / (2 * 4.03**2))
    parasite = 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * 8000
    assert RotorcraftPower().power_w(v) == pytest.approx(blade + induced + parasite, rel=1e-12)


def test_arc_matrices_hover_at_tail_only():
    p = UAVParams(speed_mps=10.0)
    depot = np.array([0.0, 0.0])
    sensors = np.array([[300.0, 400.0], [300.0, 0.0]])
    bits = np.array([p.rate_bps * 20.0, p.rate_bps * 5.0])  # hover 20 s and 5 s
    t, e = arc_matrices(depot, sensors, bits, p)
    assert t[0, 1] == pytest.approx(50.0)  # 500 m at 10 m/s, no hover at the depot
    assert t[1, 0] == pytest.approx(20.0 + 50.0)
    assert t[1, 2] == pytest.approx(20.0 + 40.0)
    assert t[2, 1] == pytest.approx(5.0 + 40.0)
    pf = RotorcraftPower().power_w(10.0)
    assert e[1, 2] == pytest.approx(165.0 * 20.0 + pf * 40.0)
    assert e[0, 2] == pytest.approx(pf * 30.0)
    assert np.all(np.diag(t) == 0) and np.all(np.diag(e) == 0)


def test_speed_names():
    assert speed_from_name("mr") == NAMED_SPEEDS_MPS["MR"]
    assert speed_from_name("12.5") == 12.5
    with pytest.raises(ValueError, match="unknown speed"):
        speed_from_name("fast")


def test_bad_parameters_rejected():
    with pytest.raises(ValueError, match="speed_mps"):
        UAVParams(speed_mps=0.0)
    with pytest.raises(ValueError, match="hover_power_source"):
        UAVParams(hover_power_source="guess")
