"""Half backlash against temperature and wear (docs/model.md §3.2, decisions 5 and 10)."""

import math

import pytest

from sim.backlash import half_backlash
from sim.presets import get_preset

STEEL, PAPER = get_preset("steel").gear, get_preset("paper").gear


def test_wear_opens_both_meshes_by_the_wear_depth():
    a = half_backlash(STEEL, 10.0, 0.0, 0.0)
    b = half_backlash(STEEL, 10.0, 7.0, 0.0)
    assert a.sun_planet_m == pytest.approx(10e-6) and a.ring_planet_m == pytest.approx(10e-6)
    assert b.sun_planet_m - a.sun_planet_m == pytest.approx(7e-6)
    assert b.ring_planet_m - a.ring_planet_m == pytest.approx(7e-6)


def test_steel_closes_sun_planet_near_53_K_and_opens_ring_planet():
    # Hot gears in a cold carrier: Δb = sin α · α_g · a · ΔT with a = (28 + 20) mm center distance.
    closing = 10e-6 / (math.sin(math.radians(20)) * 11.5e-6 * 0.048)
    assert closing == pytest.approx(53.0, abs=0.2)
    below, above = half_backlash(STEEL, 10.0, 0.0, closing - 1), half_backlash(STEEL, 10.0, 0.0, closing + 1)
    assert below.sun_planet_m > 0 and not below.clipped
    assert above.sun_planet_m == 0.0 and above.clipped == ("sun_planet",)
    assert above.ring_planet_m > 10e-6  # the ring–planet clearance opens with heat (physical sign)


def test_paper_reduces_both_meshes_with_its_fitted_coefficient():
    b = half_backlash(PAPER, 10.0, 10.0, 50.0)
    expected = math.sin(math.radians(20)) * 1e-5 * 0.048 * 50
    assert b.thermal_reduction_sun_planet_m == pytest.approx(expected)
    assert b.thermal_reduction_ring_planet_m == pytest.approx(expected)
    assert b.sun_planet_m == pytest.approx(20e-6 - expected)
