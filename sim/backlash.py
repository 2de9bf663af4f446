"""Half backlash of the sun–planet and ring–planet meshes as temperature and wear change it (docs/model.md §3.2).

    b_j(ΔT, h) = b_0 + h − Δb_T,j(ΔT),   clipped at 0 (a tight mesh)

Wear: the paper's single wear depth h acts on both mating flanks, which opens the *normal* backlash by 2h and
so the half backlash by h [A]. Thermal: the center-distance rule j_n = 2 Δa sin α (SDP/SI D190 T47) with each
gear grown by α_g r ΔT and the carrier/housing by α_h a (κ ΔT); for the external mesh the gears' growth closes
the clearance, for the internal one it opens it — ``ring_thermal_sign`` = −1 flips the latter to a reduction,
as the paper's text implies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.params import GearParams


@dataclass(frozen=True)
class Backlash:
    """Half backlash per mesh type, m, after clipping; ``clipped`` names meshes whose clearance closed."""

    sun_planet_m: float
    ring_planet_m: float
    thermal_reduction_sun_planet_m: float
    thermal_reduction_ring_planet_m: float
    clipped: tuple[str, ...]


def thermal_reduction(g: GearParams, temperature_rise_c: float) -> tuple[float, float]:
    """Reduction of the half backlash (m) of the sun–planet and ring–planet meshes at a temperature rise."""
    s = math.sin(math.radians(g.pressure_angle_deg))
    r_s, r_p, r_r = (g.module_m * z / 2 for z in (g.sun_teeth, g.planet_teeth, g.ring_teeth))
    dt_gear = temperature_rise_c
    dt_housing = g.housing_temperature_ratio * temperature_rise_c
    # Half of the normal-backlash change: sin α [growth of the gears - growth of the center distance].
    sp = s * (g.gear_expansion_per_k * (r_s + r_p) * dt_gear - g.housing_expansion_per_k * (r_s + r_p) * dt_housing)
    rp_opening = s * (g.gear_expansion_per_k * (r_r - r_p) * dt_gear
                      - g.housing_expansion_per_k * (r_r - r_p) * dt_housing)
    return sp, -g.ring_thermal_sign * rp_opening


def half_backlash(g: GearParams, half_backlash_um: float, wear_um: float, temperature_rise_c: float) -> Backlash:
    red_sp, red_rp = thermal_reduction(g, temperature_rise_c)
    base = (half_backlash_um + wear_um) * 1e-6
    sp, rp = base - red_sp, base - red_rp
    clipped = tuple(name for name, b in (("sun_planet", sp), ("ring_planet", rp)) if b < 0)
    return Backlash(max(sp, 0.0), max(rp, 0.0), red_sp, red_rp, clipped)
