"""Archard wear progression: the per-pass law against a hand-worked value, shape, scaling, thresholds."""

import math
from dataclasses import replace

import numpy as np
import pytest

from sim.params import OperatingPoint, ParameterError
from sim.presets import get_preset
from sim.simulate import build
from sim.wear import parse_hours, wear_progression

QS = {"source": "quasi_static"}


@pytest.fixture(scope="module")
def short():
    return wear_progression("paper", OperatingPoint(), hours=(0.0, 10.0), steps=1, **QS)


def test_initial_wear_rate_matches_archard_by_hand(short):
    """In single-pair contact the pair carries the whole mesh force F, and per pass Δh = k_w (F/L) |u1 − u2|/u_P
    (the mean Hertz pressure over the band times its width is the load per width). The sun tooth meets N
    planets per revolution."""
    model = build("paper", OperatingPoint())
    p, d = model.system, model.derived
    w_s = d["speed_initial_rpm"] * 2 * math.pi / 60
    w_p = w_s * p.rb_s / p.rb_p
    force = d["load_torque_motor_nm"] / (p.n_planets * p.rb_s)
    g = get_preset("paper").gear
    rho_s = short.profile_rho_m["sun"]
    single = (rho_s > p.end_sp - p.pitch_sp) & (rho_s < p.start_sp + p.pitch_sp)  # one pair in contact
    rho_p = p.arm2_sp - rho_s
    slide = np.abs(w_s * rho_s - w_p * rho_p)
    per_hour = g.wear_coefficient_m2_per_n * force / g.face_width_m * slide / (w_s * rho_s) * p.n_planets * w_s / (
        2 * math.pi) * 3600
    assert np.allclose(short.profile_um["sun"][single], 1e6 * per_hour[single] * 10.0, rtol=1e-3)
    # The planet flank sees each sun pass once per planet revolution.
    per_hour_p = g.wear_coefficient_m2_per_n * force / g.face_width_m * slide / (w_p * rho_p) * w_p / (
        2 * math.pi) * 3600
    assert np.allclose(short.profile_um["planet_sun_side"][single], 1e6 * per_hour_p[single] * 10.0, rtol=1e-3)


def test_wear_vanishes_at_the_pitch_point_and_peaks_at_the_driver_root(short):
    rho, h = short.profile_rho_m["sun"], short.profile_um["sun"]
    pitch = short.pitch_rho_m["sun"]
    assert h[np.argmin(np.abs(rho - pitch))] < 0.05 * h.max()
    assert rho[np.argmax(h)] < pitch  # the sun's dedendum (approach)


def test_prognosis_scales_inversely_with_the_wear_coefficient():
    preset = get_preset("paper")
    half = replace(preset, gear=replace(preset.gear, wear_coefficient_m2_per_n=2.5e-18))
    a = wear_progression(preset, OperatingPoint(), hours=(0.0, 3000.0), steps=30, **QS)
    b = wear_progression(half, OperatingPoint(), hours=(0.0, 6000.0), steps=30, **QS)
    assert a.hours_to_threshold is not None and a.critical_flank == "sun"
    assert b.hours_to_threshold == pytest.approx(2 * a.hours_to_threshold, rel=2e-3)
    # Baseline prognosis, quasi-static loads: about 2400 h to the 38 µm replace-gear limit.
    assert a.hours_to_threshold == pytest.approx(2430, rel=0.03)


def test_unreached_threshold_is_extrapolated_and_range_start_is_honoured():
    r = wear_progression("paper", OperatingPoint(), hours=(500.0, 1000.0), steps=10, **QS)
    assert r.hours_to_threshold is None
    assert r.hours[0] == 500.0 and r.hours[-1] == 1000.0
    assert r.depth_um["sun"][0] > 0  # wear accumulated from 0 h
    assert 2000 < r.hours_to_threshold_extrapolated < 2900
    none = wear_progression("paper", OperatingPoint(current_a=None, load_torque_nm=0.0), hours=(0.0, 100.0),
                            steps=2, **QS)
    assert none.hours_to_threshold is None and none.hours_to_threshold_extrapolated is None


def test_worn_double_contact_pairs_shed_load():
    """Non-uniform wear opens gaps: where two pairs share the load, the more worn one carries less, so the
    wear grows slower than linearly there while single-contact wear stays linear."""
    r = wear_progression("paper", OperatingPoint(), hours=(0.0, 4000.0), steps=40, **QS)
    sun = r.depth_um["sun"]
    assert sun[20] == pytest.approx(0.5 * sun[40], rel=0.02)  # the maximum sits in single contact: linear
    ring = r.depth_um["ring"]
    assert np.all(np.diff(ring) > 0)


@pytest.mark.slow
def test_simulated_loads_reach_the_prognosis():
    r = wear_progression("paper", OperatingPoint(), hours=(0.0, 2000.0), steps=20)
    assert len(r.loads["sp"]) == 4
    total = sum(np.mean(x.force_n) for x in r.loads["sp"])
    static = build("paper", OperatingPoint()).derived["load_torque_motor_nm"] / 0.0263
    assert total > 0.9 * static  # the dynamic (clipped) forces carry at least the static torque
    assert r.hours_to_threshold is not None and r.hours_to_threshold < 2430


@pytest.mark.parametrize("text", ["abc", "5:1", "1:2:3", "-1:5", "nan:5"])
def test_bad_hours_are_refused(text):
    with pytest.raises(ParameterError, match="START:END"):
        parse_hours(text)
    assert parse_hours("20000") == (0.0, 20000.0) and parse_hours("100:200") == (100.0, 200.0)


def test_bad_options_are_refused():
    with pytest.raises(ParameterError, match="source"):
        wear_progression("paper", OperatingPoint(), source="measured")
    with pytest.raises(ParameterError, match="threshold_um"):
        wear_progression("paper", OperatingPoint(), threshold_um=0.0, **QS)
