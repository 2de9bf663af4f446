"""Gear-mesh pieces: involute contact geometry, the backlash dead zone and tooth friction (docs/model.md §1.4, §3.5).

Conventions (docs/model.md §1.2–1.4): displacements along the line of action (LOA), positive for drive-flank
compression; angles positive in each body's running direction. For one mesh, body 1 is the driver (sun for
the sun–planet mesh, planet for the ring–planet mesh) and body 2 the driven one. A contact point is located by
its curvature radius on body 1, ρ_1 ∈ [ρ_start, ρ_end]; body 2's radius is ρ_2 = offset + sign·ρ_1 (external:
L − ρ_1; internal: L + ρ_1). Tooth pairs are one base pitch apart; the pair count follows the rectangular-wave
contact pattern whatever stiffness model is used (decision 6).

Friction models, per tooth pair (docs/model.md §3.5):

- constant μ;
- Xu, Kahraman, Anderson & Maddock, J. Mech. Des. 129 (2007) 58, EHL regression
  μ = exp(f) P_h^b2 |SR|^b3 V_e^b6 ν0^b7 R^b8, f = b1 + b4 |SR| P_h log10 ν0 + b5 exp(−|SR| P_h log10 ν0)
  + b9 exp(S), with P_h the pair's Hertz pressure (GPa), SR = (u1 − u2)/V_e, V_e = (u1 + u2)/2 (m/s), ν0 in
  mPa·s, R in m, S in µm; clamped to its validity range: P_h to 0.5–2.5 GPa, |SR| ≤ 1.5, V_e ≥ 0.5 m/s [A];
- Benedict & Kelley, ASLE Trans. 4 (1961) 59, in SI form μ = 0.0127 C_R log10[29.66 w / (ν0 V_s V_r²)],
  C_R = 1 (ground flanks), w = F_j/L (N/m), V_s = |u1 − u2|, V_r = u1 + u2; it diverges at the pitch point, so
  V_s and V_r are floored at the sign-smoothing velocity and μ is capped at 0.1 (and floored at 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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


#: Friction models (integer selectors of the compiled right-hand side).
FRICTION_CONSTANT, FRICTION_XU, FRICTION_BENEDICT_KELLEY = 0, 1, 2
FRICTION_MODELS = {"constant": FRICTION_CONSTANT, "xu": FRICTION_XU, "benedict_kelley": FRICTION_BENEDICT_KELLEY}

# Xu, Kahraman, Anderson & Maddock (2007) EHL regression b1..b9 (docs/model.md §3.5).
XU_B = (-8.916465, 1.03303, 1.036077, -0.354068, 2.812084, -0.100601, 0.752755, -0.390958, 0.620305)
#: Validity clamps of the Xu regression [A, docs/model.md §3.5]: Hertz pressure (GPa), slide-to-roll ratio,
#: entraining velocity floor (m/s).
XU_PRESSURE_GPA = (0.5, 2.5)
XU_SLIDE_ROLL_MAX = 1.5
XU_ENTRAINING_MIN_M_PER_S = 0.5
#: Benedict & Kelley (1961): the formula diverges at the pitch point; μ is capped here, and V_s, V_r floored at
#: the sliding-sign smoothing velocity.
BK_MU_MAX = 0.1


@dataclass(frozen=True)
class Lubrication:
    """Compiled constants of the lubricated friction models (SI unless stated).

    ``hertz_c`` = E*/(π L): p_max = sqrt(F_j hertz_c / R) for a pair load F_j on the effective radius R
    (:func:`hertz_contact`); ``face_width`` = L;
    ``xu_c0`` = b1 + b9 exp(S) + b7 ln ν0 and ``xu_lv`` = log10 ν0 (ν0 in mPa·s, S in µm);
    ``bk_c`` = 29.66 / (ν0 L): Benedict–Kelley's log argument is bk_c F_j / (V_s V_r²).
    """

    hertz_c: float
    face_width: float
    xu_c0: float
    xu_lv: float
    bk_c: float

    @classmethod
    def of(cls, g: GearParams, viscosity_mpa_s: float) -> Lubrication:
        e_star = g.youngs_modulus_pa / (2 * (1 - g.poisson_ratio**2))  # both bodies steel
        b = XU_B
        return cls(e_star / (math.pi * g.face_width_m), g.face_width_m,
                   b[0] + b[8] * math.exp(g.surface_roughness_um) + b[6] * math.log(viscosity_mpa_s),
                   math.log10(viscosity_mpa_s), 29.66 / (viscosity_mpa_s * g.face_width_m))

    def astuple(self) -> tuple[float, ...]:
        return self.hertz_c, self.face_width, self.xu_c0, self.xu_lv, self.bk_c


@jit(inline="always")
def hertz_contact(pair_load_n, rho1, rho2, arm2_offset, hertz_c, face_width):
    """Line-contact Hertz of one tooth pair: (max pressure Pa, half width m, effective radius m).

    R = ρ1 ρ2 / (ρ1 ± ρ2): external ρ1 + ρ2 and internal ρ2 − ρ1 both equal the mesh's ``arm2_offset`` (its
    line-of-action length). p_max = sqrt(w E*/(π R)) and a = sqrt(4 w R/(π E*)), w = F_j / L (so p_max a =
    2w/π). Works on scalars and, from Python, on arrays.
    """
    r_eff = rho1 * rho2 / arm2_offset
    p_max = np.sqrt(pair_load_n * hertz_c / r_eff)
    half_width = 2.0 / (math.pi * face_width) * np.sqrt(pair_load_n * r_eff / hertz_c)
    return p_max, half_width, r_eff


@jit(inline="always")
def _lubricated_mu(model, pair_load_n, rho1, rho2, u1, u2, arm2_offset, v_eps, lube):
    """μ of one tooth pair under the Xu or Benedict–Kelley model, validity clamps applied."""
    hertz_c, face_width, xu_c0, xu_lv, bk_c = lube
    v_s = abs(u1 - u2)
    if model == FRICTION_XU:
        p_max, _, r_eff = hertz_contact(pair_load_n, rho1, rho2, arm2_offset, hertz_c, face_width)
        p_gpa = 1e-9 * p_max
        p_gpa = min(max(p_gpa, XU_PRESSURE_GPA[0]), XU_PRESSURE_GPA[1])
        v_e = max(0.5 * (u1 + u2), XU_ENTRAINING_MIN_M_PER_S)
        sr = min(v_s / v_e, XU_SLIDE_ROLL_MAX)
        if sr <= 0.0:
            return 0.0
        q = sr * p_gpa * xu_lv
        b = XU_B
        return math.exp(xu_c0 + b[1] * math.log(p_gpa) + b[2] * math.log(sr) + b[3] * q + b[4] * math.exp(-q)
                        + b[5] * math.log(v_e) + b[7] * math.log(r_eff))
    v_r = max(u1 + u2, v_eps)
    mu = 0.0127 * math.log10(bk_c * pair_load_n / (max(v_s, v_eps) * v_r * v_r))
    return min(max(mu, 0.0), BK_MU_MAX)


@jit
def friction(model, mu, load_n, phase_rad, w1, w2, start, end, pitch, arm2_offset, arm2_sign, v_eps, lube):
    """Sliding friction of one mesh: (torque on body 1, torque on body 2, dissipated power).

    ``load_n`` ≥ 0 is the mesh's normal load, shared by the tooth pairs in contact (the rectangular contact
    pattern, decision 6); ``phase_rad`` the mesh phase (one base pitch per 2π). A pair's share ramps in and out
    over ``SHARE_RAMP`` of a base pitch at the ends of the path of contact instead of jumping, so the friction
    torque stays continuous, which the adaptive solver needs (docs/assumptions.md). Each pair has its own
    curvature radii (friction arms) ρ1, ρ2, surface velocities u = ω ρ and sliding velocity v = u1 − u2, which
    reverses at the pitch point; its sign is smoothed by tanh(v / v_eps). ``model``: constant ``mu`` (0
    switches friction off), or μ per pair from the Xu or Benedict–Kelley formula with that pair's load, Hertz
    pressure and entraining velocity (``lube``, see :class:`Lubrication`). The dissipated power Σ μ λ F_j v is
    ≥ 0 in any state.
    """
    if load_n <= 0.0 or (model == FRICTION_CONSTANT and mu <= 0.0):
        return 0.0, 0.0, 0.0
    x = phase_rad / (2.0 * math.pi)
    s = pitch * (x - math.floor(x))
    inv_ramp = 1.0 / (SHARE_RAMP * pitch)
    # Pair j sits at ρ1 = start + s + j·pitch. Only pair 0 can be inside its entry ramp (s < ramp < pitch);
    # any pair can be inside the exit ramp. Weights once, then the pairs (this function is the RHS's hot spot).
    rho0 = start + s
    weights = (_ramp(s * inv_ramp) * _ramp((end - rho0) * inv_ramp), _ramp((end - rho0 - pitch) * inv_ramp),
               _ramp((end - rho0 - 2.0 * pitch) * inv_ramp))
    total = weights[0] + weights[1] + weights[2]
    if total <= 0.0:
        return 0.0, 0.0, 0.0
    share = load_n / total
    inv_v_eps = 1.0 / v_eps
    t1 = 0.0
    t2 = 0.0
    power = 0.0
    for j in range(3):
        weight = weights[j]
        if weight == 0.0:
            continue
        f_pair = share * weight
        rho1 = rho0 + j * pitch
        rho2 = arm2_offset + arm2_sign * rho1
        u1 = w1 * rho1
        u2 = w2 * rho2
        v = u1 - u2
        mu_j = mu if model == FRICTION_CONSTANT else _lubricated_mu(model, f_pair, rho1, rho2, u1, u2,
                                                                    arm2_offset, v_eps, lube)
        f_t = mu_j * math.tanh(v * inv_v_eps) * f_pair
        t1 -= f_t * rho1
        t2 += f_t * rho2
        power += f_t * v
    return t1, t2, power
