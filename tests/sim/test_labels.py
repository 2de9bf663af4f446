"""Ground-truth labels of gear runs: the section-map exponent's sign and the labeller's verdict."""

from dataclasses import replace

import numpy as np
import pytest

from sim.labels import (
    LabelOptions,
    column_name,
    k_columns,
    label_run,
    section_map_lyapunov,
    section_points,
    stationarity,
)
from sim.params import OperatingPoint, ParameterError
from sim.regimes import zero_one_test
from sim.simulate import simulate

SHORT = LabelOptions(section_points=1000, lyapunov_returns=1000)


def test_stable_period_two_reads_periodic_with_a_negative_exponent():
    lr = label_run("paper", OperatingPoint(damping_ratio=0.15, wear_um=15.0), options=SHORT)
    assert lr.regime.regime == "periodic" and lr.regime.period == 2
    assert lr.regime.lle.value < -0.003 and lr.regime.lle.converged
    assert lr.regime.impact_state == "single_sided"
    assert lr.to_dict()["observed_planet"] == int(np.nanargmax(lr.result.load_share)) + 1  # the most loaded


def test_chaotic_point_reads_chaotic_with_a_positive_exponent():
    lr = label_run("paper", OperatingPoint(wear_um=40.0), options=SHORT)
    assert lr.regime.regime == "chaotic"
    assert lr.regime.lle.value > 0.1 and lr.regime.k_01 > 0.8
    assert lr.regime.impact_state == "double_sided"


@pytest.mark.slow
def test_the_papers_baseline_reads_chaotic_from_its_floating_planets():
    """Issue 21: two of four planets float at 10 A, 380 V, 50 °C, 10 µm; the loaded pair's sections show the
    chaos only as a smear on a period-2 (K ≈ 0.07), the floating pair's rattle gives K ≈ 0.97 (measured,
    docs/sequence-labeller.md); the exponent (+0.27 per mesh cycle, converged) is the state's."""
    lr = label_run("paper", OperatingPoint(), options=LabelOptions(section_points=2000, lyapunov_returns=1000))
    share = lr.result.load_share
    witness = lr.regime.k_01_observable % 4  # the planet whose deflection or rate gave K
    assert lr.regime.regime == "chaotic" and lr.regime.lle.converged and lr.regime.lle.value > 0.1
    assert lr.regime.k_01 > 0.9 and share[witness] < 0.05 < share[lr.observed_planet]
    loaded = section_points(lr.result)[:2000, lr.observed_planet]
    assert zero_one_test(loaded, tol=1e-3)[0] < 0.2  # the most loaded planet alone would not have said so


def test_exponent_is_independent_of_the_perturbation_in_the_linear_range():
    lr = label_run("paper", OperatingPoint(wear_um=40.0), options=LabelOptions(section_points=100,
                                                                                    lyapunov_returns=0))
    y = lr.result.section_states[-1]
    a, b = (section_map_lyapunov(lr.result.model, y, 300, perturbation=d0).value for d0 in (1e-4, 1e-3))
    assert a == pytest.approx(b, rel=0.05)
    assert np.isfinite(a)


def test_k_columns_are_every_section_column_the_most_loaded_planets_first():
    assert k_columns(2, 4) == (2, 0, 1, 3, 4, 5, 6, 7)
    assert [column_name(c, 4) for c in (2, 4, 7)] == ["delta_sp3", "rate_sp1", "rate_sp4"]


def test_bad_label_options():
    with pytest.raises(ParameterError, match="section_points"):
        LabelOptions(section_points=3)
    with pytest.raises(ParameterError, match="perturbation"):
        LabelOptions(perturbation=0.5)


def test_a_clearance_closed_by_heat_is_labelled_by_its_contact():
    """b_sp = 0: the teeth, preloaded by the load (0.84–1.64 µm measured), never separate: no impact; a gap of
    exactly 0 would make the impact test refuse the series."""
    lr = label_run("steel", OperatingPoint(temperature_rise_c=120.0, wear_um=0.0),
                   options=LabelOptions(section_points=100, lyapunov_returns=0))
    assert lr.result.model.system.b_sp == 0.0
    assert lr.result.deflection_sp_m[:, lr.observed_planet].min() > 0.5e-6
    assert lr.regime.impact_state == "no_impact"


@pytest.fixture(scope="module")
def short_run():
    return simulate("paper", OperatingPoint(), duration_s=0.05, transient_s=0.05)


@pytest.mark.parametrize(
    "first, last, verdict",
    [
        ("period-2", "period-2", "consistent"),
        ("wide", "period-2", "settling"),  # periodic only at the end
        ("wide", "narrow", "inconsistent"),  # 30 A after 1 s: a chaotic transient narrowing (see Stationarity)
        ("wide", "wide", "consistent"),  # chaos throughout is stationary
    ],
)
def test_stationarity_is_the_labellers_block_check_on_the_section_points(short_run, first, last, verdict):
    """The record's section points (planet deflections in b_c) replaced by a first and a last half of each kind."""
    r = short_run
    b_c = r.model.preset.gear.length_scale_m
    rng = np.random.default_rng(0)
    half = {"period-2": lambda n: 1.0 + 0.5 * (np.arange(n) % 2), "wide": lambda n: rng.uniform(-0.5, 2.4, n),
            "narrow": lambda n: rng.uniform(1.2, 1.5, n)}
    x = np.r_[half[first](200), half[last](200)]
    planets = r.section_deflection_sp_m.shape[1]
    st = stationarity(replace(r, section_deflection_sp_m=np.repeat(x[:, None], planets, axis=1) * b_c,
                              section_deflection_rate_sp_m_s=np.zeros((x.size, planets))))
    assert (st.verdict, st.stationary, st.n_points) == (verdict, verdict == "consistent", 400)
    assert ("NOT stationary" in st.describe()) == (verdict != "consistent")
    few = stationarity(r)  # 0.05 s: ~30 section points
    assert few.stationary is None and "not judged" in few.describe()
