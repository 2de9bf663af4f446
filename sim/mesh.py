"""Gear-mesh pieces: involute contact geometry, the backlash dead zone and constant-μ tooth friction.

Conventions (MODEL.md 1.2–1.4): displacements along the line of action (LOA), positive for drive-flank
compression; angles positive in each body's running direction. For one mesh, body 1 is the driver (sun for
the sun–planet mesh, planet for the ring–planet mesh) and body 2 the driven one. A contact point is located by
its curvature radius on body 1, ρ_1 ∈ [ρ_start, ρ_end]; body 2's radius is ρ_2 = offset + sign·ρ_1 (external:
L − ρ_1; internal: L + ρ_1). Tooth pairs are one base pitch apart; the pair count follows the rectangular-wave
contact pattern whatever stiffness model is used (decision 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.jit import jit
from sim.params import GearParams

#: Fraction of a base pitch over which a tooth pair's load share ramps in and out (a modelling choice [A]).
SHARE_RAMP = 0.05


@dataclass(frozen=True)
class MeshGeometry:
    base_pitch_m: float
    contact_start_m: float
    contact_end_m: float
    arm2_offset_m: float
    arm2_sign: float

    @property
    def contact_ratio(self) -> float:
        return (self.contact_end_m - self.contact_start_m) / self.base_pitch_m


def _radii(g: GearParams) -> dict[str, float]:
    cos_a = math.cos(math.radians(g.pressure_angle_deg))
    r = {k: g.module_m * z / 2 for k, z in (("s", g.sun_teeth), ("p", g.planet_teeth), ("r", g.ring_teeth))}
    return {"r_s": r["s"], "r_p": r["p"], "r_r": r["r"],
            "rb_s": r["s"] * cos_a, "rb_p": r["p"] * cos_a, "rb_r": r["r"] * cos_a,
            # Standard addendum m; the ring's tip circle is inside its pitch circle.
            "ra_s": r["s"] + g.module_m, "ra_p": r["p"] + g.module_m, "ra_r": r["r"] - g.module_m}


def base_radii_m(g: GearParams) -> tuple[float, float, float]:
    r = _radii(g)
    return r["rb_s"], r["rb_p"], r["rb_r"]


def sun_planet_geometry(g: GearParams) -> MeshGeometry:
    """External mesh: contact runs from the planet's tip (start) to the sun's tip (end), radii on the sun."""
    r = _radii(g)
    tan_a = math.tan(math.radians(g.pressure_angle_deg))
    loa = (r["rb_s"] + r["rb_p"]) * tan_a
    start = loa - math.sqrt(r["ra_p"] ** 2 - r["rb_p"] ** 2)
    end = math.sqrt(r["ra_s"] ** 2 - r["rb_s"] ** 2)
    return MeshGeometry(2 * math.pi * r["rb_s"] / g.sun_teeth, start, end, loa, -1.0)


def ring_planet_geometry(g: GearParams) -> MeshGeometry:
    """Internal mesh: contact runs from the ring's tip to the planet's tip, radii on the planet."""
    r = _radii(g)
    tan_a = math.tan(math.radians(g.pressure_angle_deg))
    loa = (r["rb_r"] - r["rb_p"]) * tan_a
    start = max(math.sqrt(r["ra_r"] ** 2 - r["rb_r"] ** 2) - loa, 0.0)
    end = math.sqrt(r["ra_p"] ** 2 - r["rb_p"] ** 2)
    return MeshGeometry(2 * math.pi * r["rb_p"] / g.planet_teeth, start, end, loa, 1.0)


@jit
def dead_zone(d: float, b: float) -> float:
    """Backlash nonlinearity f(d, b): zero inside the clearance |d| ≤ b, elastic contact outside."""
    if d > b:
        return d - b
    if d < -b:
        return d + b
    return 0.0


@jit
def _ramp(x: float) -> float:
    """Smoothstep on [0, 1]: 0 below, 1 above, C¹ in between."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    return x * x * (3.0 - 2.0 * x)


@jit
def friction(mu, load_n, phase_rad, w1, w2, start, end, pitch, arm2_offset, arm2_sign, v_eps):
    """Constant-μ sliding friction of one mesh: (torque on body 1, torque on body 2, dissipated power).

    ``load_n`` ≥ 0 is the mesh's normal load, shared by the tooth pairs in contact; ``phase_rad`` the mesh
    phase (one base pitch per 2π). Sliding velocity v = ω1 ρ1 − ω2 ρ2 reverses at the pitch point; its sign is
    smoothed by tanh(v / v_eps). A pair's share of the load ramps in and out over ``SHARE_RAMP`` of a base
    pitch at the ends of the path of contact instead of jumping: the friction torque stays continuous, which
    the adaptive solver needs (a jump costs it several rejected steps; see README, Performance).
    """
    if load_n <= 0.0 or mu <= 0.0:
        return 0.0, 0.0, 0.0
    x = phase_rad / (2.0 * math.pi)
    s = pitch * (x - math.floor(x))
    ramp = SHARE_RAMP * pitch
    total = 0.0
    for j in range(3):
        rho1 = start + s + j * pitch
        total += _ramp((rho1 - start) / ramp) * _ramp((end - rho1) / ramp)
    if total <= 0.0:
        return 0.0, 0.0, 0.0
    t1 = 0.0
    t2 = 0.0
    power = 0.0
    for j in range(3):
        rho1 = start + s + j * pitch
        weight = _ramp((rho1 - start) / ramp) * _ramp((end - rho1) / ramp)
        if weight == 0.0:
            continue
        f_pair = mu * load_n * weight / total
        rho2 = arm2_offset + arm2_sign * rho1
        v = w1 * rho1 - w2 * rho2
        lam = math.tanh(v / v_eps)
        t1 -= lam * f_pair * rho1
        t2 += lam * f_pair * rho2
        power += lam * f_pair * v
    return t1, t2, power
