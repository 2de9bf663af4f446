"""Involute contact geometry, the dead zone, Hertz contact and the friction models."""

import math

import numpy as np
import pytest

from sim.mesh import (
    BK_MU_MAX,
    FRICTION_BENEDICT_KELLEY,
    FRICTION_CONSTANT,
    FRICTION_XU,
    Lubrication,
    _lubricated_mu,
    base_radii_m,
    dead_zone,
    friction,
    hertz_contact,
    ring_planet_geometry,
    sun_planet_geometry,
)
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


LUBE = Lubrication.of(GearParams(), 40.0).astuple()


def _sp_friction(phase, w1=150.0, w2=None, load=500.0, mu=0.05, model=FRICTION_CONSTANT):
    g = GearParams()
    geo = sun_planet_geometry(g)
    rb_s, rb_p = base_radii_m(g)[:2]
    w2 = w1 * rb_s / rb_p if w2 is None else w2  # rigid rolling unless given
    return friction(model, mu, load, phase, w1, w2, geo.contact_start_m, geo.contact_end_m, geo.base_pitch_m,
                    geo.arm2_offset_m, -1.0, 1e-3, LUBE), geo


def _phase_at(geo, rho):
    return 2 * math.pi * (rho - geo.contact_start_m) / geo.base_pitch_m


def test_friction_aids_driver_in_approach_and_brakes_it_in_recess():
    """Single-pair contact on either side of the pitch point (docs/model.md §1.4 check)."""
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


@pytest.mark.parametrize("model", [FRICTION_CONSTANT, FRICTION_XU, FRICTION_BENEDICT_KELLEY])
def test_friction_is_dissipative_and_zero_without_load(model):
    rng = np.random.default_rng(1)
    for _ in range(200):
        (t1, t2, p), _ = _sp_friction(rng.uniform(-20, 20), w1=rng.uniform(0, 200), w2=rng.uniform(0, 300),
                                      load=rng.uniform(0, 2000), model=model)
        assert p >= 0 and math.isfinite(t1) and math.isfinite(t2)
    assert _sp_friction(1.0, load=0.0, model=model)[0] == (0.0, 0.0, 0.0)
    assert (_sp_friction(1.0, mu=0.0, model=model)[0] == (0.0, 0.0, 0.0)) == (model == FRICTION_CONSTANT)


def test_hertz_line_contact_worked_value():
    """500 N on ρ 10 and 15 mm, L 20 mm, steel: R 6 mm, E* 113.2 GPa, w 25 kN/m -> p_max 387 MPa, a 41.1 µm."""
    lube = Lubrication.of(GearParams(), 40.0)
    p, a, r = hertz_contact(500.0, 0.010, 0.015, 0.025, lube.hertz_c, lube.face_width)
    assert r == pytest.approx(6e-3)
    assert p == pytest.approx(387.4e6, rel=1e-3)
    assert a == pytest.approx(41.08e-6, rel=1e-3)
    assert math.pi / 2 * p * a == pytest.approx(500.0 / 0.02)  # the band carries the load per width


def _mu(model, load, u1, u2, rho=(0.01, 0.01), lube=LUBE):
    return _lubricated_mu(model, load, rho[0], rho[1], u1, u2, rho[0] + rho[1], 1e-3, lube)


def test_xu_worked_value_and_clamps():
    """P_h 0.6 GPa, SR 0.3, V_e 3 m/s, ν0 40 mPa s, R 5 mm, S 0.4 µm -> μ = 0.0485 (hand-worked, docs/model.md §3.5)."""
    lube = Lubrication.of(GearParams(), 40.0)
    load = (0.6e9) ** 2 * 0.005 / lube.hertz_c  # the pair load that gives 0.6 GPa on R = 5 mm
    assert _mu(FRICTION_XU, load, 3.45, 2.55) == pytest.approx(0.0485, abs=5e-4)
    # Pure rolling: no friction; the slide-to-roll ratio and the pressure are clamped to the regression's range.
    assert _mu(FRICTION_XU, load, 3.0, 3.0) == 0.0
    assert _mu(FRICTION_XU, load, 4.0, 0.2) == pytest.approx(_mu(FRICTION_XU, load, 3.9, 0.3), rel=1e-12)  # SR > 1.5
    high = (3.0e9) ** 2 * 0.005 / lube.hertz_c
    at_cap = (2.5e9) ** 2 * 0.005 / lube.hertz_c
    assert _mu(FRICTION_XU, high, 3.45, 2.55) == pytest.approx(_mu(FRICTION_XU, at_cap, 3.45, 2.55), rel=1e-12)
    # A thinner oil gives less friction (ν0^0.75 dominates); rougher surfaces more.
    thin = Lubrication.of(GearParams(), 10.0).astuple()
    rough = Lubrication.of(GearParams(surface_roughness_um=1.0), 40.0).astuple()
    assert _mu(FRICTION_XU, load, 3.45, 2.55, lube=thin) < 0.0485 < _mu(FRICTION_XU, load, 3.45, 2.55, lube=rough)


def test_benedict_kelley_worked_value_and_caps():
    """w 19 kN/m, ν0 40 mPa s, V_s 0.5, V_r 2.9 m/s: μ = 0.0127 log10(29.66·19000/(40·0.5·2.9²)) = 0.0448."""
    load = 19000.0 * 0.02
    assert _mu(FRICTION_BENEDICT_KELLEY, load, 1.7, 1.2) == pytest.approx(0.0448, abs=2e-4)
    assert _mu(FRICTION_BENEDICT_KELLEY, load, 1.45, 1.45) == pytest.approx(0.0790, abs=2e-4)  # V_s floored
    assert _mu(FRICTION_BENEDICT_KELLEY, 1e6, 1.45, 1.45) == BK_MU_MAX
    assert _mu(FRICTION_BENEDICT_KELLEY, 1e-3, 60.0, 0.0) == 0.0  # floored at 0


def test_lubricated_mu_along_the_path_at_rated_load_is_in_the_sanity_range():
    """docs/model.md §3.5 sanity (rated torque, 1440 rpm, N = 4): μ_Xu 0.015 (pitch) to 0.07, μ_BK 0.037–0.053."""
    g = GearParams()
    geo = sun_planet_geometry(g)
    rb_s, rb_p = base_radii_m(g)[:2]
    w_s = 1440 * 2 * math.pi / 60
    load = 43.5 / (4 * rb_s) / 1.6  # per pair, mean pair count
    pitch = rb_s * math.tan(math.radians(20))
    rho = np.linspace(geo.contact_start_m, geo.contact_end_m, 41)
    rho = rho[np.abs(rho - pitch) > 1e-3]  # not at the pitch point itself
    for model, lo, hi in ((FRICTION_XU, 0.01, 0.08), (FRICTION_BENEDICT_KELLEY, 0.03, 0.07)):
        mu = [_lubricated_mu(model, load, r, geo.arm2_offset_m - r, w_s * r, w_s * rb_s / rb_p * (
            geo.arm2_offset_m - r), geo.arm2_offset_m, 1e-3, LUBE) for r in rho]
        assert lo < min(mu) and max(mu) < hi, (model, min(mu), max(mu))


@pytest.mark.parametrize("model", [FRICTION_CONSTANT, FRICTION_XU, FRICTION_BENEDICT_KELLEY])
def test_friction_torque_is_continuous_where_pairs_enter_and_leave(model):
    """Pairs ramp their load share in and out (SHARE_RAMP), so no jump where a pair enters or leaves (the
    smoothed sign at the pitch point is steep by design and checked elsewhere). Continuity, scale-free: the
    largest step between samples halves when the sampling is doubled (a jump would stay)."""
    g = GearParams()
    geo = sun_planet_geometry(g)
    pitch_point = base_radii_m(g)[0] * math.tan(math.radians(g.pressure_angle_deg))
    largest = []
    for n in (20001, 40001):
        phases = np.linspace(0.0, 2 * math.pi, n)
        rho = geo.contact_start_m + geo.base_pitch_m * phases / (2 * math.pi)
        torques = np.array([_sp_friction(ph, model=model)[0][0] for ph in phases])
        away = np.abs(rho[1:] - pitch_point) > 20e-6
        largest.append(np.max(np.abs(np.diff(torques))[away]))
        if model == FRICTION_CONSTANT and n == 20001:
            assert largest[0] < 1e-3 * np.ptp(torques)
    assert largest[1] < 0.6 * largest[0]
