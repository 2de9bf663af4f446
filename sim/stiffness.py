"""Mesh stiffness from the potential-energy method, tabulated over one mesh cycle (docs/model.md §3.1).

A tooth is a cantilever of varying thickness on its root circle (Yang & Lin 1987; Tian 2004; Wu, Zuo & Parey
2008). For a contact force F along the line of action at angle α1 to the normal of the tooth centre line, at
distance X_c from the root section and offset h_c from the centre line, the stored energy gives the
compliances

    1/k_b = ∫ [cos α1 (X_c − X) − h_c sin α1]² / (E I) dX,   I = (2h)³ L / 12
    1/k_s = ∫ 1.2 cos² α1 / (G A) dX,   1/k_a = ∫ sin² α1 / (E A) dX,   A = 2h L,  G = E / (2(1 + ν))
    1/k_h = 4 (1 − ν²) / (π E L)                                         (Yang & Sun 1985, load-independent)
    1/k_f = cos² α1 / (E L) [L*(u_f/S_f)² + M*(u_f/S_f) + P*(1 + Q* tan² α1)]        (Sainsot et al. 2004)

and one tooth pair has 1/k = 1/k_h + Σ over both teeth of (1/k_b + 1/k_s + 1/k_a + 1/k_f). The mesh stiffness
is the sum over the pairs in contact; pairs follow the contact bookkeeping of :mod:`sim.mesh`.

Choices [A]:

- External teeth (sun, planet): involute above the base circle; below it, down to the root circle
  (r_f = r − 1.25 m), a segment of the base-circle thickness (Z < 42). Sainsot's fillet-foundation term with
  u_f measured from the root section, S_f = 2 r_f θ_f, θ_f the half tooth angle there, and h_f = r_f/r_int with
  r_int = ``bore_radius_ratio`` · r_f.
- Ring (internal) teeth: the same energy integrals over the ring's own involute tooth (thicker at its root,
  r_f = r + 1.25 m), with α1 from the flank slope. The rim is not modelled as such (Chen & Shao 2013 do):
  Sainsot's foundation term is applied at the ring's root with the ring's own root thickness S_f and the
  same h_f as for the external gears — a proxy for the rim's flexibility, stated as one. Without it the
  ring teeth would sit on a rigid rim and k_rp,m would be ≈ 1.85 k_sp,m.
- Uniform wear of depth h_w on a flank removes h_w of thickness over that flank's active profile only; the
  contact offset and the half thickness both drop by half the summed flank wear of the section (the shift
  of the neutral axis is thereby included for one-sided wear). Sun and ring wear on their loaded flank;
  a planet wears on both flanks (sun side and ring side), each over its own active profile.
- The table: the raw stiffness jumps where a pair enters or leaves contact. V = ½ k(φ) f² needs a bounded
  dk/dφ (decision 7), so the table is the raw curve convolved with a Gaussian of standard deviation
  ``stiffness_smoothing_cycles`` (a stand-in for the load-dependent extension of contact), sampled with its
  exact derivative at ``TABLE_POINTS`` nodes and interpolated by cubic Hermite polynomials, whose
  derivative is the one the right-hand side uses — k and dk/dφ are consistent by construction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.jit import jit
from sim.mesh import MeshGeometry, ring_planet_geometry, sun_planet_geometry
from sim.params import GearParams

#: Nodes of the interpolation table over one mesh cycle, and the finer grid the raw stiffness is sampled on.
TABLE_POINTS = 256
RAW_POINTS = 2048
#: Grid of tooth sections per tooth for the energy integrals.
SECTION_POINTS = 3000

# Sainsot, Velex & Duverger (2004) fillet-foundation coefficients (A..F) for L*, M*, P*, Q* (docs/model.md §3.1).
_SAINSOT = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])


def _inv(a):
    return np.tan(a) - a


@dataclass(frozen=True)
class Tooth:
    """One tooth's sections: radius, distance X from the root section, half thickness h, flank angle α1."""

    radius_m: np.ndarray
    x_m: np.ndarray
    half_m: np.ndarray
    alpha1_rad: np.ndarray
    base_radius_m: float
    root_radius_m: float
    root_half_angle_rad: float
    external: bool

    def compliance(self, rho_m: np.ndarray, g: GearParams, wear: tuple[float, float] = (0.0, 0.0),
                   active_from: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
        """Tooth compliance (m/N: bending + shear + axial + fillet foundation) at contact curvature radii ρ.

        ``wear`` = (loaded flank, other flank) uniform depths, m; ``active_from`` = the radius at which each
        flank's active profile begins (external teeth: wear outward of it; internal: inward of it).
        """
        e, width = g.youngs_modulus_pa, g.face_width_m
        shear_modulus = e / (2 * (1 + g.poisson_ratio))
        r, x = self.radius_m, self.x_m
        worn = sum(w * (r >= a if self.external else r <= a) for w, a in zip(wear, active_from, strict=True))
        half = self.half_m - 0.5 * worn
        inertia = (2 * half) ** 3 * width / 12
        area = 2 * half * width
        j0, j1, j2, k0 = (_cumulative(f, x) for f in (1 / inertia, x / inertia, x * x / inertia, 1 / area))
        r_c = np.sqrt(self.base_radius_m**2 + np.asarray(rho_m, dtype=float) ** 2)
        order = np.argsort(r)

        def at(values: np.ndarray) -> np.ndarray:
            return np.interp(r_c, r[order], values[order])

        x_c, h_c, a1 = at(x), at(half), at(self.alpha1_rad)
        j0, j1, j2, k0 = at(j0), at(j1), at(j2), at(k0)
        ca, sa = np.cos(a1), np.sin(a1)
        # ∫ [ca (X_c − X) − h_c sa]² / I dX expanded in the moments ∫ X^n / I dX.
        bending = (ca**2 * (x_c**2 * j0 - 2 * x_c * j1 + j2) - 2 * ca * sa * h_c * (x_c * j0 - j1)
                   + (h_c * sa) ** 2 * j0) / e
        return (bending + 1.2 * ca**2 * k0 / shear_modulus + sa**2 * k0 / e
                + self._foundation(x_c, h_c, a1, g))

    def _foundation(self, x_c, h_c, a1, g: GearParams) -> np.ndarray:
        theta_f = self.root_half_angle_rad
        h_f = 1.0 / g.bore_radius_ratio
        l_s, m_s, p_s, q_s = _SAINSOT @ np.array([1 / theta_f**2, h_f**2, h_f / theta_f, 1 / theta_f, h_f, 1.0])
        ratio = (x_c - h_c * np.tan(a1)) / (2 * self.root_radius_m * theta_f)
        return np.cos(a1) ** 2 / (g.youngs_modulus_pa * g.face_width_m) * (
            l_s * ratio**2 + m_s * ratio + p_s * (1 + q_s * np.tan(a1) ** 2))


def _cumulative(f: np.ndarray, x: np.ndarray) -> np.ndarray:
    out = np.zeros_like(f)
    out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(x))
    return out


def external_tooth(teeth: int, g: GearParams) -> Tooth:
    """Sections of a standard external tooth from its root circle to its tip."""
    m, a0 = g.module_m, math.radians(g.pressure_angle_deg)
    r_p = m * teeth / 2
    rb, ra, rf = r_p * math.cos(a0), r_p + m, r_p - 1.25 * m
    beta_b = math.pi / (2 * teeth) + _inv(a0)
    r = np.linspace(min(rf, rb), ra, SECTION_POINTS)
    involute = r >= rb
    alpha_r = np.arccos(np.minimum(rb / r, 1.0))
    beta = np.where(involute, math.pi / (2 * teeth) + _inv(a0) - _inv(alpha_r), beta_b)
    half = np.where(involute, r * np.sin(beta), rb * math.sin(beta_b))
    x = np.where(involute, r * np.cos(beta), r * math.cos(beta_b))
    # α1 = α_r − β(r): the line of action's angle to the normal of the centre line (docs/model.md §3.1).
    alpha1 = np.where(involute, alpha_r - beta, 0.0)
    theta_f = math.asin(half[0] / r[0])
    return Tooth(r, x - x[0], half, alpha1, rb, float(r[0]), theta_f, True)


def internal_tooth(teeth: int, g: GearParams) -> Tooth:
    """Sections of a standard internal (ring) tooth from its root circle (outside) to its tip (inside)."""
    m, a0 = g.module_m, math.radians(g.pressure_angle_deg)
    r_p = m * teeth / 2
    rb, ra, rf = r_p * math.cos(a0), r_p - m, r_p + 1.25 * m
    r = np.linspace(rf, max(ra, rb), SECTION_POINTS)
    beta = math.pi / (2 * teeth) - _inv(a0) + _inv(np.arccos(rb / r))
    half = r * np.sin(beta)
    x_abs = r * np.cos(beta)
    x = x_abs[0] - x_abs
    # α1 from the flank slope: the flank tapers towards the tip, tan α1 = −dh/dX.
    alpha1 = np.arctan(-np.gradient(half, x))
    return Tooth(r, x, half, alpha1, rb, rf, float(beta[0]), False)


def hertz_compliance(g: GearParams) -> float:
    """Hertzian contact compliance of one tooth pair, m/N (Yang & Sun 1985)."""
    return 4 * (1 - g.poisson_ratio**2) / (math.pi * g.youngs_modulus_pa * g.face_width_m)


@dataclass(frozen=True)
class PairStiffness:
    """Single-tooth-pair stiffness along a mesh's contact path, at body 1's curvature radius ρ_1."""

    geometry: MeshGeometry
    rho_m: np.ndarray
    stiffness_n_per_m: np.ndarray

    def at(self, rho_m) -> np.ndarray:
        return np.interp(rho_m, self.rho_m, self.stiffness_n_per_m)


def _active_from(rb: float, rho_m: float) -> float:
    return math.hypot(rb, rho_m)


def pair_stiffness(g: GearParams, mesh: str, wear_m: float = 0.0, points: int = 401) -> PairStiffness:
    """Single-pair stiffness of the sun–planet (``"sp"``) or ring–planet (``"rp"``) mesh with uniform wear."""
    cos_a = math.cos(math.radians(g.pressure_angle_deg))
    rb_s, rb_p, rb_r = (g.module_m * z / 2 * cos_a for z in (g.sun_teeth, g.planet_teeth, g.ring_teeth))
    sp, rp = sun_planet_geometry(g), ring_planet_geometry(g)
    planet = external_tooth(g.planet_teeth, g)
    # Start of each flank's active profile (radius): where the mating tip reaches.
    planet_sun_side = _active_from(rb_p, sp.arm2_offset_m - sp.contact_end_m)
    planet_ring_side = _active_from(rb_p, rp.contact_start_m)
    geo = sp if mesh == "sp" else rp
    rho1 = np.linspace(geo.contact_start_m, geo.contact_end_m, points)
    rho2 = geo.arm2_offset_m + geo.arm2_sign * rho1
    if mesh == "sp":
        sun = external_tooth(g.sun_teeth, g)
        c1 = sun.compliance(rho1, g, (wear_m, 0.0), (_active_from(rb_s, sp.contact_start_m), 0.0))
        c2 = planet.compliance(rho2, g, (wear_m, wear_m), (planet_sun_side, planet_ring_side))
    elif mesh == "rp":
        ring = internal_tooth(g.ring_teeth, g)
        c1 = planet.compliance(rho1, g, (wear_m, wear_m), (planet_ring_side, planet_sun_side))
        c2 = ring.compliance(rho2, g, (wear_m, 0.0), (_active_from(rb_r, rp.contact_end_m + rp.arm2_offset_m),
                                                      0.0))
    else:
        raise ValueError(f"mesh must be 'sp' or 'rp', got {mesh!r}")
    return PairStiffness(geo, rho1, 1.0 / (hertz_compliance(g) + c1 + c2))


@dataclass(frozen=True)
class MeshStiffness:
    """Mesh stiffness over one mesh cycle (phase x in cycles, x = 0 when a pair enters at ρ_start).

    ``raw_n_per_m`` is the sum over the pairs in contact on ``RAW_POINTS`` phases; ``table`` holds the cubic
    Hermite coefficients (a, b, c, d) per interval of the smoothed curve, k = a + t(b + t(c + t d)) with t the
    position within the interval (see :func:`table_stiffness`).
    """

    pair: PairStiffness
    phase_cycles: np.ndarray
    raw_n_per_m: np.ndarray
    table: np.ndarray

    @property
    def mean_n_per_m(self) -> float:
        return float(np.mean(self.raw_n_per_m))

    @property
    def variation(self) -> float:
        """(k_max − k_min) / (2 k_m) of the raw curve: the counterpart of the Fourier form's ε."""
        return float((self.raw_n_per_m.max() - self.raw_n_per_m.min()) / (2 * self.mean_n_per_m))

    def __call__(self, phase_cycles) -> tuple[np.ndarray, np.ndarray]:
        """(k, dk/dφ) of the table at phases in cycles (φ = 2π x), vectorised over the compiled lookup."""
        x = np.atleast_1d(np.asarray(phase_cycles, dtype=float))
        flat = self.table.ravel()
        out = np.array([table_stiffness(flat, v) for v in x])
        return out[:, 0], out[:, 1]


def mesh_stiffness(g: GearParams, mesh: str, wear_m: float = 0.0) -> MeshStiffness:
    """Tabulate the potential-energy mesh stiffness of one mesh type over its mesh cycle."""
    pair = pair_stiffness(g, mesh, wear_m)
    geo = pair.geometry
    x = np.arange(RAW_POINTS) / RAW_POINTS
    k = np.zeros(RAW_POINTS)
    for j in range(3):
        rho = geo.contact_start_m + (x + j) * geo.base_pitch_m
        k += np.where(rho <= geo.contact_end_m, pair.at(rho), 0.0)
    # Gaussian smoothing in the phase domain, exact derivative from the same Fourier coefficients.
    n = np.arange(RAW_POINTS // 2 + 1)
    spectrum = np.fft.rfft(k) * np.exp(-2 * (math.pi * n * g.stiffness_smoothing_cycles) ** 2)
    smooth = np.fft.irfft(spectrum, RAW_POINTS)
    slope = np.fft.irfft(1j * n * spectrum, RAW_POINTS)  # dk/dφ, φ = 2π x
    step = RAW_POINTS // TABLE_POINTS
    k0, m0 = smooth[::step], slope[::step] * (2 * math.pi / TABLE_POINTS)  # slope per unit t
    k1, m1 = np.roll(k0, -1), np.roll(m0, -1)
    table = np.stack([k0, m0, 3 * (k1 - k0) - 2 * m0 - m1, 2 * (k0 - k1) + m0 + m1], axis=1)
    return MeshStiffness(pair, x, k, np.ascontiguousarray(table))


@jit(inline="always")
def table_stiffness(table, phase_cycles, first=0):
    """(k, dk/dφ) from a flat Hermite table (``n`` intervals of 4 coefficients from row ``first``, see
    :attr:`MeshStiffness.table`) at a phase in cycles; dk/dφ is the interpolant's own derivative."""
    n = TABLE_POINTS
    u = (phase_cycles - math.floor(phase_cycles)) * n
    i = min(int(u), n - 1)
    t = u - i
    j = 4 * (first + i)
    a, b, c, d = table[j], table[j + 1], table[j + 2], table[j + 3]
    return a + t * (b + t * (c + t * d)), (b + t * (2.0 * c + 3.0 * t * d)) * (n / (2.0 * math.pi))
