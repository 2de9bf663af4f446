"""Involute contact geometry, the dead zone and constant-μ friction."""

import math

import numpy as np
import pytest

from sim.mesh import base_radii_m, dead_zone, friction, ring_planet_geometry, sun_planet_geometry
from sim.params import GearParams


def _textbook_contact_ratio(z1, z2, m, alpha_deg, internal=False):
    a = math.radians(alpha_deg)
    r1, r2 = m * z1 / 2, m * z2 / 2
    rb1, rb2 = r1 * math.cos(a), r2 * math.cos(a)
    if internal:  # z2 is the ring
        return (math.sqrt((r1 + m) ** 2 - rb1**2) - math.sqrt((r2 - m) ** 2 - rb2**2) + (r2 - r1) * math.sin(a)) / (
            math.pi * m * math.cos(a))
    return (math.sqrt((r1 + m) ** 2 - rb1**2) + math.sqrt((r2 + m) ** 2 - rb2**2) - (r1 + r2) * math.sin(a)) / (
        math.pi * m * math.cos(a))


@pytest.mark.parametrize(("zs", "zp", "zr"), [(28, 20, 68), (30, 20, 70)])
def test_contact_ratios_match_the_textbook_formula(zs, zp, zr):
    g = GearParams(sun_teeth=zs, planet_teeth=zp, ring_teeth=zr, planets=2)
    assert sun_planet_geometry(g).contact_ratio == pytest.approx(_textbook_contact_ratio(zs, zp, 2e-3, 20), rel=1e-12)
    assert ring_planet_geometry(g).contact_ratio == pytest.approx(
        _textbook_contact_ratio(zp, zr, 2e-3, 20, internal=True), rel=1e-12)


def test_contact_ratios_of_the_model_md_gear():
    g = GearParams(sun_teeth=30, planet_teeth=20, ring_teeth=70, planets=4)
    assert sun_planet_geometry(g).contact_ratio == pytest.approx(1.61, abs=0.01)
    assert ring_planet_geometry(g).contact_ratio == pytest.approx(1.91, abs=0.02)


def test_dead_zone():
    assert [dead_zone(x, 1.0) for x in (-3.0, -1.0, 0.2, 1.0, 2.5)] == [-2.0, 0.0, 0.0, 0.0, 1.5]


def _sp_friction(phase, w1=150.0, w2=None, load=500.0, mu=0.05):
    g = GearParams()
    geo = sun_planet_geometry(g)
    rb_s, rb_p = base_radii_m(g)[:2]
    w2 = w1 * rb_s / rb_p if w2 is None else w2  # rigid rolling unless given
    return friction(mu, load, phase, w1, w2, geo.contact_start_m, geo.contact_end_m, geo.base_pitch_m,
                    geo.arm2_offset_m, -1.0, 1e-3), geo


def _phase_at(geo, rho):
    return 2 * math.pi * (rho - geo.contact_start_m) / geo.base_pitch_m


def test_friction_aids_driver_in_approach_and_brakes_it_in_recess():
    """Single-pair contact on either side of the pitch point (MODEL.md 1.4 check)."""
    g = GearParams()
    geo = sun_planet_geometry(g)
    pitch_point = base_radii_m(g)[0] * math.tan(math.radians(g.pressure_angle_deg))
    single_from = geo.contact_end_m - geo.base_pitch_m  # one pair only beyond here
    assert single_from < pitch_point < geo.contact_start_m + geo.base_pitch_m
    (t1, t2, p), _ = _sp_friction(_phase_at(geo, 0.5 * (single_from + pitch_point)))
    assert t1 > 0 and t2 < 0 and p > 0
    (t1, t2, p), _ = _sp_friction(_phase_at(geo, pitch_point + 0.5 * (geo.contact_start_m + geo.base_pitch_m
                                                                        - pitch_point)))
    assert t1 < 0 and t2 > 0 and p > 0
    # At the pitch point itself the smoothed sign vanishes with the sliding speed.
    assert abs(_sp_friction(_phase_at(geo, pitch_point))[0][0]) < 1e-6


def test_friction_is_dissipative_and_zero_without_load():
    rng = np.random.default_rng(1)
    for _ in range(200):
        (t1, t2, p), _ = _sp_friction(rng.uniform(-20, 20), w1=rng.uniform(0, 200), w2=rng.uniform(0, 300),
                                      load=rng.uniform(0, 2000))
        assert p >= 0
    assert _sp_friction(1.0, load=0.0)[0] == (0.0, 0.0, 0.0)
    assert _sp_friction(1.0, mu=0.0)[0] == (0.0, 0.0, 0.0)


def test_friction_torque_is_continuous_where_pairs_enter_and_leave():
    """Pairs ramp their load share in and out (SHARE_RAMP), so no jump where a pair enters or leaves (the
    smoothed sign at the pitch point is steep by design and checked elsewhere)."""
    g = GearParams()
    geo = sun_planet_geometry(g)
    pitch_point = base_radii_m(g)[0] * math.tan(math.radians(g.pressure_angle_deg))
    phases = np.linspace(0.0, 2 * math.pi, 20001)
    rho = geo.contact_start_m + geo.base_pitch_m * phases / (2 * math.pi)
    torques = np.array([_sp_friction(ph)[0][0] for ph in phases])
    steps = np.abs(np.diff(torques))
    away = np.abs(rho[1:] - pitch_point) > 20e-6
    assert np.max(steps[away]) < 1e-3 * np.ptp(torques)
