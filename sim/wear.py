"""Archard wear progression of the flanks over operating hours (docs/model.md §3.6) — the maintenance prognosis.

Law: Archard (1953) in the single-point form of Flodin & Andersson (Wear 207, 1997): a flank point P that
passes through the contact once gains the depth

    Δh_P = k_w p_P s_P,   s_P = 2 a_H |u_1 − u_2| / u_P

with p the mean Hertz pressure over the contact band (π/4 p_max; over a Hertzian band p_mean 2 a_H = w, the
load per face width) and u_P the surface velocity of P's own body (u = ω ρ). Each flank point is identified
by its contact position on the line of action; the wear of both mating flanks at a position is integrated
together. Passes per hour: a sun or ring tooth meets N planets per revolution, a planet tooth the sun (or the
ring) once per planet revolution.

Loads: the mesh force over one mesh cycle is taken from a short simulated run at the operating point
(``source="simulated"``, 1 s transient discarded, 0.5 s recorded at 100 kHz: each planet's sun–planet and
ring–planet forces averaged in bins of the mesh phase, i.e. the dynamic load and the planets' unequal load
sharing), or from the quasi-static mesh (``source="quasi_static"``: the steady motor torque shared equally by
the planets). Sun and ring flanks collect the passes of every planet with that planet's load; each planet's
flanks wear with its own load, and the most worn planet is reported. Within a mesh position the force is
shared by the pairs in contact in proportion to their potential-energy pair stiffness, after the gap that
wear opens on each pair: F_j = k_j max(δ − g_j, 0), g_j = h_1 + h_2 at the pair (docs/model.md §3.6) — so a worn
pair carries less, which makes the wear profile, not only its depth, evolve. Explicit Euler in hours (the
"wear step" of docs/model.md §3.6) with steps that add at most 0.1 µm anywhere; the loads and speeds of the run are
held while the profile wears (the backlash and stiffness changes wear causes are not fed back).

The depth reported against hours is each flank's maximum; the time to the threshold (default 38 µm, the
paper's replace-gear limit) is the first hour at which any flank reaches it, interpolated between steps, or
linearly extrapolated from the last wear rate if the range ends before it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.mesh import MeshGeometry, hertz_contact
from sim.params import OperatingPoint, ParameterError, Preset
from sim.presets import get_preset
from sim.stiffness import pair_stiffness

#: The paper's replace-gear wear limit, µm.
REPLACE_GEAR_UM = 38.0
#: Flanks, in reporting order: (name, mesh, body of that mesh).
FLANKS = (("sun", "sp", 1), ("planet_sun_side", "sp", 2), ("planet_ring_side", "rp", 1), ("ring", "rp", 2))
SOURCES = ("simulated", "quasi_static")
#: Largest wear added to any flank point in one integration step, m.
MAX_STEP_M = 0.1e-6


@dataclass(frozen=True)
class MeshLoad:
    """What wears one mesh: mesh force against the mesh phase (cycles, uniform bins) and the body speeds."""

    phase_cycles: np.ndarray
    force_n: np.ndarray
    w1_rad_s: float
    w2_rad_s: float

    def at(self, phase_cycles: np.ndarray) -> np.ndarray:
        return np.interp(phase_cycles % 1.0, self.phase_cycles, self.force_n, period=1.0)


@dataclass(frozen=True)
class WearResult:
    """Wear against hours: ``depth_um[name]`` (max over the flank), profiles at the end along each flank."""

    hours: np.ndarray
    depth_um: dict[str, np.ndarray]
    profile_rho_m: dict[str, np.ndarray]
    profile_um: dict[str, np.ndarray]
    pitch_rho_m: dict[str, float]
    threshold_um: float
    hours_to_threshold: float | None
    hours_to_threshold_extrapolated: float | None
    critical_flank: str
    source: str
    wear_coefficient_m2_per_n: float
    loads: dict[str, list[MeshLoad]]


class _MeshWear:
    """The wear state of one mesh type on a grid of contact positions ρ_1: the shared flank (sun or ring, met
    by every planet) and each planet's flank, with each planet's own load."""

    def __init__(self, preset: Preset, mesh: str, loads: list[MeshLoad], points: int):
        g = preset.gear
        self.pair = pair_stiffness(g, mesh)
        self.geo: MeshGeometry = self.pair.geometry
        geo = self.geo
        self.rho1 = np.linspace(geo.contact_start_m, geo.contact_end_m, points)
        self.rho2 = geo.arm2_offset_m + geo.arm2_sign * self.rho1
        self.planet_body = 2 if mesh == "sp" else 1
        self.shared = np.zeros(points)
        self.planets = [np.zeros(points) for _ in loads]
        self.loads = loads
        self.width = g.face_width_m
        self.hertz_c = g.youngs_modulus_pa / (2 * (1 - g.poisson_ratio**2)) / (math.pi * g.face_width_m)
        # At each contact position: the mesh phase, the pairs in contact, and which of them is this one.
        offset = (self.rho1 - geo.contact_start_m) / geo.base_pitch_m
        self.phase = offset % 1.0
        self.own = np.floor(offset).astype(int)
        self.pairs = np.stack([geo.contact_start_m + (self.phase + j) * geo.base_pitch_m for j in range(3)])

    def flank(self, body: int, planet: int) -> np.ndarray:
        return self.planets[planet] if body == self.planet_body else self.shared

    def pair_loads(self, force: np.ndarray, gaps: np.ndarray) -> np.ndarray:
        """Load of the pair at each contact position: stiffness-proportional after the wear gaps."""
        rho = self.pairs
        inside = rho <= self.geo.contact_end_m + 1e-12
        k = np.where(inside, self.pair.at(rho), 0.0)
        gap = np.where(inside, np.interp(rho, self.rho1, gaps), np.inf)
        # Σ k_j max(δ − g_j, 0) = F over the active set, pairs taken in order of increasing gap.
        order = np.argsort(gap, axis=0)
        k_s, g_s = np.take_along_axis(k, order, 0), np.take_along_axis(gap, order, 0)
        delta = np.full(force.shape, np.inf)
        for n in range(1, 4):
            kk, gg = k_s[:n], np.where(np.isfinite(g_s[:n]), g_s[:n], 0.0)
            trial = (force + np.sum(kk * gg, axis=0)) / np.maximum(np.sum(kk, axis=0), 1e-30)
            nxt = g_s[n] if n < 3 else np.full(force.shape, np.inf)
            ok = np.isfinite(g_s[n - 1]) & (trial <= nxt) & ~np.isfinite(delta)
            delta = np.where(ok, trial, delta)
        own_k = np.take_along_axis(k, self.own[None], 0)[0]
        own_gap = np.take_along_axis(gap, self.own[None], 0)[0]
        return own_k * np.maximum(delta - own_gap, 0.0)

    def rates(self, k_w: float) -> tuple[np.ndarray, list[np.ndarray]]:
        """Wear rates (m/h) of the shared flank and of each planet's flank: every planet's passes wear its own
        flank and the shared one, Δh per pass = k_w p_mean s, s = 2 a |u1 − u2| / u_P (Flodin–Andersson)."""
        shared = np.zeros_like(self.shared)
        planets = []
        for i, load in enumerate(self.loads):
            f_j = self.pair_loads(load.at(self.phase), self.shared + self.planets[i])
            p_max, half_width, _ = hertz_contact(f_j, self.rho1, self.rho2, self.geo.arm2_offset_m, self.hertz_c,
                                                 self.width)
            u = (load.w1_rad_s * self.rho1, load.w2_rad_s * self.rho2)
            w = (load.w1_rad_s, load.w2_rad_s)
            for body in (1, 2):
                per_pass = k_w * (math.pi / 4) * p_max * 2 * half_width * np.abs(u[0] - u[1]) / u[body - 1]
                rate = per_pass * 3600 * w[body - 1] / (2 * math.pi)  # one pass per revolution of the body
                if body == self.planet_body:
                    planets.append(rate)
                else:
                    shared += rate
        return shared, planets

    def apply(self, rates: tuple[np.ndarray, list[np.ndarray]], hours: float) -> None:
        self.shared = self.shared + rates[0] * hours
        self.planets = [h + r * hours for h, r in zip(self.planets, rates[1], strict=True)]

    def worst(self, body: int) -> np.ndarray:
        """The deepest-worn flank of a body (the shared one, or the most worn planet's)."""
        if body != self.planet_body:
            return self.shared
        return max(self.planets, key=np.max)


def _simulated_loads(preset: Preset, op: OperatingPoint, bins: int, seed: int) -> dict[str, list[MeshLoad]]:
    from sim import model as M
    from sim.simulate import SolverOptions, simulate

    r = simulate(preset, op, duration_s=0.5, transient_s=1.0, seed=seed, options=SolverOptions(sample_rate_hz=100000))
    if not r.ok or r.t_s.size == 0:
        raise ParameterError(f"the simulated run at this operating point did not complete: {r.stats['status']}")
    p, ix = r.model.system, r.model.index
    blocks = M.diagnostic_blocks(M.diagnostics(r.states, p), p.n_planets)
    phi = p.z_s * r.states[:, ix.theta_sun]
    w_s, w_r = float(np.mean(r.states[:, ix.w_sun])), float(np.mean(r.states[:, ix.w_ring]))
    centres = (np.arange(bins) + 0.5) / bins
    out: dict[str, list[MeshLoad]] = {"sp": [], "rp": []}
    for i in range(p.n_planets):
        w_p = float(np.mean(r.states[:, ix.w_planet.start + i]))
        for mesh, offsets, force, w in (("sp", p.off_sp, blocks["force_sp_n"], (w_s, w_p)),
                                        ("rp", p.off_rp, blocks["force_rp_n"], (w_p, w_r))):
            x = ((phi - offsets[i]) / (2 * math.pi)) % 1.0
            which = np.minimum((x * bins).astype(int), bins - 1)
            f = np.maximum(force[:, i], 0.0)  # back-flank contact is not modelled
            mean = np.bincount(which, f, bins) / np.maximum(np.bincount(which, minlength=bins), 1)
            out[mesh].append(MeshLoad(centres, mean, *w))
    return out


def _quasi_static_loads(preset: Preset, op: OperatingPoint) -> dict[str, list[MeshLoad]]:
    from sim.simulate import build

    model = build(preset, op)
    p, d = model.system, model.derived
    w_s = d["speed_initial_rpm"] * 2 * math.pi / 60
    w_p, w_r = w_s * p.rb_s / p.rb_p, w_s * p.rb_s / p.rb_r
    f_sp = d["load_torque_motor_nm"] / (p.n_planets * p.rb_s)
    f_rp = d["load_torque_output_nm"] / (p.n_planets * p.rb_r)
    phase = np.array([0.0, 0.5])
    n = p.n_planets
    return {"sp": [MeshLoad(phase, np.full(2, f_sp), w_s, w_p)] * n,
            "rp": [MeshLoad(phase, np.full(2, f_rp), w_p, w_r)] * n}


def parse_hours(text: str) -> tuple[float, float]:
    """``"0:20000"`` → (0, 20000); a single number means from 0."""
    try:
        parts = [float(x) for x in text.split(":")]
    except ValueError:
        parts = []
    if len(parts) == 1:
        parts = [0.0, parts[0]]
    if len(parts) != 2 or not (math.isfinite(parts[0]) and math.isfinite(parts[1])) or not 0 <= parts[0] < parts[1]:
        raise ParameterError(f"hours = {text!r}: give START:END with 0 <= START < END (e.g. 0:20000)")
    return parts[0], parts[1]


def wear_progression(preset: Preset | str, op: OperatingPoint, *, hours: tuple[float, float] = (0.0, 20000.0),
                     steps: int = 200, threshold_um: float = REPLACE_GEAR_UM, source: str = "simulated",
                     points: int = 121, phase_bins: int = 64, seed: int = 0) -> WearResult:
    """Integrate Archard wear from new flanks over ``hours`` (reported from ``hours[0]``), see the module."""
    preset = get_preset(preset) if isinstance(preset, str) else preset
    if source not in SOURCES:
        raise ParameterError(f"source = {source!r} must be one of {SOURCES}")
    if not 1 <= steps <= 100000:
        raise ParameterError(f"steps = {steps!r} is outside the allowed range [1, 100000]")
    if not threshold_um > 0:
        raise ParameterError(f"threshold_um = {threshold_um!r} must be > 0")
    start, end = hours
    k_w = preset.gear.wear_coefficient_m2_per_n
    loads = (_simulated_loads(preset, op, phase_bins, seed) if source == "simulated"
             else _quasi_static_loads(preset, op))
    meshes = {m: _MeshWear(preset, m, loads[m], points) for m in ("sp", "rp")}
    t = np.linspace(0.0, end, steps + 1)
    if start > 0:
        t = np.unique(np.concatenate([t, [start]]))
    depth = {name: np.zeros(t.size) for name, _, _ in FLANKS}
    rates = {}
    for n in range(1, t.size):
        left = t[n] - t[n - 1]
        while left > 0:
            # Sub-steps: no flank point may wear more than MAX_STEP_M per step, well below the ~1 µm mesh
            # deflection that decides the load sharing between worn pairs (explicit Euler would oscillate).
            rates = {m: mw.rates(k_w) for m, mw in meshes.items()}
            peak = max(max(np.max(r[0]), *(np.max(x) for x in r[1])) for r in rates.values())
            dt = min(left, MAX_STEP_M / peak) if peak > 0 else left
            for m, mw in meshes.items():
                mw.apply(rates[m], dt)
            left = left - dt if dt < left else 0.0
        dt = t[n] - t[n - 1]
        for name, mesh, body in FLANKS:
            depth[name][n] = 1e6 * np.max(meshes[mesh].worst(body))
            rates[name] = (depth[name][n] - depth[name][n - 1]) / dt
    keep = t >= start
    worst = max(depth, key=lambda k: depth[k][-1])
    reached = [(float(np.interp(threshold_um, depth[k], t)), k) for k in depth if depth[k][-1] >= threshold_um]
    to_threshold = min(reached) if reached else None
    extrapolated = (to_threshold[0] if to_threshold else
                    end + (threshold_um - depth[worst][-1]) / rates[worst] if rates[worst] > 0 else None)
    profile_rho, profile = {}, {}
    for name, mesh, body in FLANKS:
        mw = meshes[mesh]
        profile_rho[name] = mw.rho1 if body == 1 else mw.rho2
        profile[name] = 1e6 * mw.worst(body)
    return WearResult(
        hours=t[keep], depth_um={k: v[keep] for k, v in depth.items()}, profile_rho_m=profile_rho,
        profile_um=profile, pitch_rho_m=_pitch_points(preset), threshold_um=threshold_um,
        hours_to_threshold=to_threshold[0] if to_threshold else None,
        hours_to_threshold_extrapolated=extrapolated,
        critical_flank=to_threshold[1] if to_threshold else worst, source=source, wear_coefficient_m2_per_n=k_w,
        loads=loads)


def _pitch_points(preset: Preset) -> dict[str, float]:
    """Curvature radius of the pitch point on each flank (where sliding, and so wear, vanishes)."""
    g = preset.gear
    a = math.radians(g.pressure_angle_deg)
    rb = {z: g.module_m * z / 2 * math.cos(a) for z in (g.sun_teeth, g.planet_teeth, g.ring_teeth)}
    return {"sun": rb[g.sun_teeth] * math.tan(a), "planet_sun_side": rb[g.planet_teeth] * math.tan(a),
            "planet_ring_side": rb[g.planet_teeth] * math.tan(a), "ring": rb[g.ring_teeth] * math.tan(a)}


def write_wear(out_dir: Path, result: WearResult) -> None:
    """``wear.csv`` (depth per flank against hours), ``wear_profile.csv`` (final profiles), ``wear.json``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    names = list(result.depth_um)
    np.savetxt(out_dir / "wear.csv", np.column_stack([result.hours, *(result.depth_um[n] for n in names)]),
               delimiter=",", header="hours," + ",".join(f"{n}_um" for n in names), comments="", fmt="%.6g")
    columns = [c for n in names for c in (result.profile_rho_m[n], result.profile_um[n])]
    header = ",".join(f"{n}_rho_m,{n}_um" for n in names)
    np.savetxt(out_dir / "wear_profile.csv", np.column_stack(columns), delimiter=",", header=header, comments="",
               fmt="%.6g")
    summary = {"threshold_um": result.threshold_um, "hours_to_threshold": result.hours_to_threshold,
               "hours_to_threshold_extrapolated": result.hours_to_threshold_extrapolated,
               "critical_flank": result.critical_flank, "source": result.source,
               "wear_coefficient_m2_per_n": result.wear_coefficient_m2_per_n,
               "final_depth_um": {n: float(result.depth_um[n][-1]) for n in names}}
    (out_dir / "wear.json").write_text(json.dumps(summary, indent=2))
