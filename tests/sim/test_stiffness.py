"""Potential-energy mesh stiffness: worked and published values, wear, the table's consistency."""

import math

import numpy as np
import pytest

from sim.params import GearParams
from sim.stiffness import external_tooth, mesh_stiffness

#: The docs/model.md §3.1 check pair: 30/20 teeth, m 2 mm, 20°, L 20 mm, E 206 GPa, ν 0.3.
CHECK = GearParams(sun_teeth=30, planet_teeth=20, ring_teeth=70, planets=4)


def test_standard_pair_matches_the_worked_values():
    """docs/model.md §3.1 quick check: k_m 3.34e8 N/m, contact ratio 1.605, (k_max − k_min)/(2 k_m) 0.255."""
    k = mesh_stiffness(CHECK, "sp")
    assert k.mean_n_per_m == pytest.approx(3.34e8, rel=0.02)
    assert k.pair.geometry.contact_ratio == pytest.approx(1.605, abs=0.002)
    assert k.variation == pytest.approx(0.255, abs=0.01)


def test_standard_pair_against_iso_6336_method_b():
    """ISO 6336-1 method B: single stiffness c' = C_M C_R C_B / q' (C_M 0.8, C_R = C_B = 1, x = 0), with
    q' = 0.04723 + 0.15551/z_1 + 0.25791/z_2 mm µm/N (z_1 the pinion), and mesh stiffness c_γα =
    c'(0.75 ε_α + 0.25). The PE method is known to come out some 10 % softer than the standard."""
    k = mesh_stiffness(CHECK, "sp")
    q = 0.04723 + 0.15551 / 20 + 0.25791 / 30
    c_single = 0.8 / q * 1e9 * CHECK.face_width_m  # N/(mm µm) -> N/m over the face width
    c_mesh = c_single * (0.75 * k.pair.geometry.contact_ratio + 0.25)
    assert c_single == pytest.approx(2.52e8, rel=0.01) and c_mesh == pytest.approx(3.66e8, rel=0.01)
    assert k.raw_n_per_m.min() == pytest.approx(c_single, rel=0.12)
    assert k.mean_n_per_m == pytest.approx(c_mesh, rel=0.12)
    assert k.mean_n_per_m < c_mesh


def test_ring_planet_mesh_is_stiffer_with_its_larger_contact_ratio():
    sp, rp = mesh_stiffness(GearParams(), "sp"), mesh_stiffness(GearParams(), "rp")
    assert rp.pair.geometry.contact_ratio == pytest.approx(1.92, abs=0.01)
    assert 1.1 < rp.mean_n_per_m / sp.mean_n_per_m < 1.5  # docs/model.md §3.1, §4: k_rp,m ≈ 1.2 k_sp,m


@pytest.mark.parametrize("mesh", ["sp", "rp"])
def test_wear_lowers_the_stiffness_monotonically(mesh):
    wear = [0, 5e-6, 10e-6, 20e-6, 50e-6, 100e-6]
    k = [mesh_stiffness(GearParams(), mesh, w) for w in wear]
    means = [x.mean_n_per_m for x in k]
    mins = [x.raw_n_per_m.min() for x in k]
    assert all(np.diff(means) < 0) and all(np.diff(mins) < 0)
    # Uniform wear acts mainly through the backlash: 100 µm costs only a few per cent (docs/model.md §3.1: 1.4 %).
    assert 0.005 < 1 - means[-1] / means[0] < 0.04


def test_table_gives_k_and_its_own_derivative():
    """Decision 7: the right-hand side's dk/dφ must be the derivative of the k it uses."""
    k = mesh_stiffness(GearParams(), "sp")
    x = np.linspace(0.0, 1.0, 997, endpoint=False) + 1e-4
    h = 1e-7
    value, slope = k(x)
    numeric = (k(x + h)[0] - k(x - h)[0]) / (2 * math.pi * 2 * h)
    assert np.max(np.abs(slope - numeric)) < 1e-5 * np.max(np.abs(slope))
    assert np.mean(value) == pytest.approx(k.mean_n_per_m, rel=1e-3)  # smoothing keeps the mean
    assert np.max(np.abs(np.diff(k(np.linspace(0, 1, 4001))[0]))) < 0.01 * k.mean_n_per_m  # no jumps left
    # Away from the pair entries and exits the smoothed curve is the raw one.
    mid = np.abs(k.phase_cycles - 0.8) < 0.05
    assert np.allclose(k(k.phase_cycles[mid])[0], k.raw_n_per_m[mid], rtol=2e-3)


def test_external_tooth_force_angle_is_the_flank_slope():
    """α1 = α_c − β(r_c) (docs/model.md §3.1) is the angle of the involute flank to the centre line."""
    t = external_tooth(20, GearParams())
    involute = t.radius_m > t.base_radius_m * 1.001
    slope = np.arctan(-np.gradient(t.half_m, t.x_m))
    assert np.allclose(slope[involute][5:-5], t.alpha1_rad[involute][5:-5], atol=1e-4)
