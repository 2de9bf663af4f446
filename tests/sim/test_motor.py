"""T-equivalent circuit against the operating points worked out in docs/model.md §2.2–2.4."""

import math

import numpy as np
import pytest

from sim import motor as mot
from sim.params import MotorParams

M = MotorParams()


def test_rated_point_matches_worked_values():
    c = mot.circuit(M, 0.04, 380.0)
    assert c.stator_current_a == pytest.approx(12.5, abs=0.05)
    assert c.torque_nm == pytest.approx(43.5, abs=0.1)
    assert c.power_factor == pytest.approx(0.87, abs=0.01)
    assert mot.circuit(M, 0.04, 400.0).torque_nm == pytest.approx(48.2, abs=0.1)
    assert mot.circuit(M, 0.0, 380.0).stator_current_a == pytest.approx(5.49, abs=0.01)


def test_breakdown():
    s = mot.breakdown_slip(M, 380.0)
    assert s == pytest.approx(0.365, abs=0.002)
    assert mot.circuit(M, s, 380.0).torque_nm == pytest.approx(160.0, rel=0.01)


@pytest.mark.parametrize(
    ("current", "slip", "torque", "stator"),
    [(4, 0.0140, 16.1, 6.8), (10, 0.0359, 39.4, 11.5), (18, 0.0671, 68.3, 19.1), (50, 0.2363, 149.6, 51.4)],
)
def test_rotor_current_reading(current, slip, torque, stator):
    s = mot.slip_for_rotor_current(M, current, 380.0)
    c = mot.circuit(M, s, 380.0)
    assert s == pytest.approx(slip, abs=2e-4)
    assert c.torque_nm == pytest.approx(torque, abs=0.1)
    assert c.stator_current_a == pytest.approx(stator, abs=0.1)


def test_stator_current_reading_and_unreachable():
    s = mot.slip_for_stator_current(M, 10.0, 380.0)
    assert s == pytest.approx(0.0294, abs=2e-4)
    assert mot.circuit(M, s, 380.0).torque_nm == pytest.approx(32.8, abs=0.1)
    with pytest.raises(mot.UnreachableError, match="not reachable") as err:
        mot.slip_for_stator_current(M, 4.0, 380.0)
    assert err.value.limit == pytest.approx(5.49, abs=0.01)
    with pytest.raises(mot.UnreachableError):
        mot.slip_for_torque(M, 200.0, 380.0)


def test_initial_fluxes_are_a_steady_state_of_the_dq_model():
    s = 0.04
    c = mot.circuit(M, s, 380.0)
    psd, psq, prd, prq = mot.initial_fluxes(M, c)
    ls, lr, lm = M.stator_leakage_h + M.magnetizing_h, M.rotor_leakage_h + M.magnetizing_h, M.magnetizing_h
    det = ls * lr - lm**2
    i_s = (lr * complex(psd, psq) - lm * complex(prd, prq)) / det
    i_r = (ls * complex(prd, prq) - lm * complex(psd, psq)) / det
    w = 2 * math.pi * M.supply_frequency_hz
    v_m = math.sqrt(2 / 3) * 380.0
    d_psi_s = v_m - M.stator_resistance_ohm * i_s - 1j * w * complex(psd, psq)
    d_psi_r = -M.rotor_resistance_ohm * i_r - 1j * s * w * complex(prd, prq)
    assert abs(d_psi_s) < 1e-9 and abs(d_psi_r) < 1e-9
    torque = 1.5 * M.pole_pairs * (psd * i_s.imag - psq * i_s.real)
    assert torque == pytest.approx(c.torque_nm, rel=1e-10)
    assert abs(i_s) / np.sqrt(2) == pytest.approx(c.stator_current_a, rel=1e-12)
