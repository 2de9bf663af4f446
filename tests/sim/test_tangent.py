"""The tangent-space section-map exponent: Ueda's known answers, the twin method, and the gear."""

import numpy as np
import pytest
from numba import njit
from test_regimes import STROBOSCOPIC, ueda  # the twins' Ueda oscillator, tests/sim/test_regimes.py

from sim.integrate import Tangent, make_dopri5, solve
from sim.labels import LabelOptions, label_run, section_map_lyapunov
from sim.params import OperatingPoint
from sim.regimes import classify_flow
from sim.simulate import build, simulate_model
from sim.tangent import exponent, record_tangent, section_map_lyapunov_tangent, section_map_multipliers


@njit(cache=True)
def _ueda(t, y, p, dydt):
    # x'' + k x' + x^3 = B cos(theta), theta' = 1 (p = [k, B]); theta is the cyclic coordinate of the section.
    dydt[0] = y[1]
    dydt[1] = -p[0] * y[1] - y[0] ** 3 + p[1] * np.cos(y[2])
    dydt[2] = 1.0


@njit(cache=True)
def _cycles(y, p):
    return y[2] / (2 * np.pi)


_integrate_ueda = make_dopri5(_ueda, _cycles)
_WEIGHTS = np.array([1.0, 1.0, 0.0])


def _ueda_tangent(k: float, b: float, transient_cycles: int, returns: int):
    """The tangent exponent of Ueda's stroboscopic map after a transient, at rtol 1e-9."""
    p = np.array([k, b])
    kw = dict(rtol=np.full(3, 1e-9), atol=np.full(3, 1e-11), h_max=0.1, sample_dt=None)
    y = solve(_integrate_ueda, np.array([1.0, 0.0, 0.0]), 0.0, 2 * np.pi * transient_cycles, p, **kw).y_end
    v0 = np.array([0.6, 0.8, 0.0])
    t0 = 2 * np.pi * transient_cycles
    tr = solve(_integrate_ueda, y, t0, t0 + 2 * np.pi * (returns + 2.5), p, **kw,
               tangent=Tangent(v0, _WEIGHTS, np.ones(3), returns, from_s=t0 + 0.5, active=False))
    assert tr.ok and tr.tangent_log_stretch.size == returns
    return exponent(tr.tangent_log_stretch)


def _ueda_twin(k: float, b: float, transient_cycles: int, returns: int):
    """The twin method's section exponent of the same oscillator (its clock-state form, as in test_regimes)."""
    return classify_flow(ueda(k, b), [1.0, 0.0, 1.0, 0.0], STROBOSCOPIC, t_transient=2 * np.pi * transient_cycles,
                         n_section_points=returns, rtol=1e-9, atol=1e-11).lle


def test_ueda_periodic_tangent_exponent_is_minus_pi_k():
    # k = 0.05, B = 2: period 1; the stroboscopic map contracts areas by exp(-2 pi k), both exponents -pi k
    # (measured: -0.15698 against -0.15708; the twins of test_regimes.py::test_ueda_periodic read -0.1578).
    tangent = _ueda_tangent(0.05, 2.0, 100, 300)
    assert tangent.value == pytest.approx(-np.pi * 0.05, rel=0.01)
    assert tangent.converged


def test_ueda_chaotic_tangent_exponent_is_positive():
    # k = 0.05, B = 7.5: Ueda's chaotic attractor (test_regimes.py::test_ueda_chaotic: twin exponent > 0.3).
    tangent = _ueda_tangent(0.05, 7.5, 50, 200)
    assert tangent.value > 0.3 and tangent.converged


@pytest.mark.slow  # the twins integrate three copies of the oscillator in Python (~1 min each)
@pytest.mark.parametrize("b, transient_cycles, returns", [(2.0, 100, 300), (7.5, 50, 200)], ids=["periodic", "chaotic"])
def test_ueda_tangent_exponent_matches_the_twins(b, transient_cycles, returns):
    # Measured: -0.1570 / -0.1578 (periodic), 0.647 / 0.642 (chaotic).
    tangent = _ueda_tangent(0.05, b, transient_cycles, returns)
    twin = _ueda_twin(0.05, b, transient_cycles, returns)
    assert tangent.value == pytest.approx(twin.value, rel=0.05)


def test_the_tangent_does_not_change_the_trajectory():
    model = build("paper", OperatingPoint(wear_um=40.0))
    plain = simulate_model(model, duration_s=0.05, transient_s=0.05)
    carried = simulate_model(model, duration_s=0.05, transient_s=0.05,
                             tangent=record_tangent(model, 10, from_s=0.05))
    assert np.array_equal(plain.section_states, carried.section_states)
    assert plain.stats["accepted_steps"] == carried.stats["accepted_steps"]
    assert carried.section_log_stretch.size == 10 and np.all(np.isfinite(carried.section_log_stretch))
    assert plain.section_log_stretch.size == 0


def test_tangent_settings_are_checked():
    with pytest.raises(ValueError, match="returns"):
        Tangent(np.ones(3), _WEIGHTS, np.ones(3), 0)
    with pytest.raises(ValueError, match="shape"):
        solve(_integrate_ueda, np.zeros(3), 0.0, 1.0, np.array([0.05, 2.0]), rtol=np.full(3, 1e-6),
              atol=np.full(3, 1e-9), h_max=0.1, sample_dt=None, tangent=Tangent(np.ones(2), np.ones(2),
                                                                                  np.ones(2), 5))


@pytest.mark.slow
def test_gear_chaotic_tangent_matches_twins_and_is_independent_of_rtol():
    """From the same section state, 300 returns: the tangent at rtol 1e-8 and 1e-10 and the twins at 1e-10."""
    lr = label_run("paper", OperatingPoint(wear_um=40.0), options=LabelOptions(section_points=200,
                                                                              lyapunov_returns=0))
    y = lr.result.section_states[-1]
    coarse, fine = (section_map_lyapunov_tangent(lr.result.model, y, 300, rtol=r) for r in (1e-8, 1e-10))
    twin = section_map_lyapunov(lr.result.model, y, 300)
    assert twin.value > 0.1
    assert coarse.value == pytest.approx(twin.value, rel=0.1)
    assert fine.value == pytest.approx(twin.value, rel=0.1)


@pytest.mark.slow
def test_gear_period_2_exponents_approach_its_floquet_multiplier():
    """The period-2 point (ζ 0.15, wear 15 µm) against its exact answer, ln|μ₁| / 2 of the 2-return map's
    Floquet multipliers (Newton + central differences, :func:`sim.tangent.section_map_multipliers`).

    Measured (python bench/tangent_floquet.py): multipliers 0.114 ± 0.978i (|μ| 0.9848) and −0.922 ± 0.326i
    (|μ| 0.9779), so λ₁ = −0.00766 per mesh cycle; the tangent over 300 / 1000 / 2000 returns −0.0133 / −0.0082 /
    −0.0075, the twins +0.0001 / −0.0056 / −0.0065. The second pair's modulus is within 0.7 % of the first's, so an
    estimate's vector turns to the leading direction only over hundreds of returns: the 300-return comparison of
    the two methods this test used to make (tangent −0.0156 against twins −0.0052 over the last half) compared two
    unconverged estimates; the tangent approaches λ₁ faster."""
    lr = label_run("paper", OperatingPoint(damping_ratio=0.15, wear_um=15.0),
                   options=LabelOptions(section_points=200, lyapunov_returns=0))
    assert (lr.regime.regime, lr.regime.period) == ("periodic", 2)
    model = lr.result.model
    mu, y = section_map_multipliers(model, lr.result.section_states[-1], 2)
    assert np.all(np.abs(mu) < 1.0)  # a stable orbit
    exact = float(np.log(np.abs(mu[0])) / 2)
    assert -0.0085 < exact < -0.007
    for rtol in (1e-8, 1e-10):
        tangent = section_map_lyapunov_tangent(model, y, 2000, rtol=rtol)
        assert tangent.value == pytest.approx(exact, abs=1e-3) and tangent.last_half == pytest.approx(exact, abs=1e-3)
    twin = section_map_lyapunov(model, y, 2000)
    assert twin.value == pytest.approx(exact, abs=2e-3)
    assert abs(tangent.value - exact) < abs(twin.value - exact)
