"""Calibration of the `paper` preset (the stand-in for the seed paper's lost Table 1): ``epg calibrate``.

The paper's regimes need the mesh frequency near the gear's nonlinear resonance; physical steel inertias put
it far below (Ω ≈ 0.06, docs/model.md §4). Candidates: Option B (inertias scaled so Ω = Ω0 at 1440 rpm) for several
Ω0 with in-phase planets 28/20/68, Option B with the antiphase set 30/20/70, and Option A (physical inertias,
motor-shaft stiffness k2 softened so the gear-cluster mode sits near the mesh frequency). Each candidate gets
coarse fresh sweeps of current, temperature rise, wear and damping ratio over the paper's ranges; the report
lists the regimes each sweep crosses and, per regime, what reaches the motor — the i_a line levels at
f_s ± f_m/2 and f_s ± f_m and the broadband floor, in dB re the fundamental.

Selection rule, fixed before looking (no tuning per claim): a candidate qualifies if, over its four sweeps, it
shows period-1, period-n (n ≥ 2), quasi-periodic and chaotic motion and each sweep crosses at least two
regimes; among those, the one whose weakest per-regime distinguishing level (the larger of its f_s ± f_m/2
lines and floor, medianed per regime) is highest wins — the classifier must have something to read.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from sim.labels import LabelOptions
from sim.mesh import base_radii_m
from sim.params import GearParams, Preset
from sim.presets import get_preset
from sim.sweep import KNOBS, SweepSpec, baseline, run

SWEEPS = ("current", "temperature-rise", "wear", "damping-ratio")
OPTIONS = LabelOptions(section_points=1000, lyapunov_returns=500)


def _option_a_k2(g: GearParams, mode_over_mesh: float, motor_inertia_kgm2: float) -> float:
    """Motor-shaft stiffness that puts the two-inertia mode (motor rotor vs gear cluster at the sun) at
    ``mode_over_mesh`` times the mesh frequency at the reference speed."""
    rb_s, rb_p, rb_r = base_radii_m(g)
    cluster = g.sun_inertia_kgm2 + g.planets * g.planet_inertia_kgm2 * (rb_s / rb_p) ** 2 + \
        g.ring_inertia_kgm2 * (rb_s / rb_r) ** 2
    w = mode_over_mesh * g.sun_teeth * g.reference_speed_rpm * 2 * math.pi / 60
    return w**2 / (1 / motor_inertia_kgm2 + 1 / cluster)


def candidates() -> list[Preset]:
    base = get_preset("paper")
    out = []
    for ratio in (1.2, 1.5, 1.8):
        out.append(replace(base, name=f"B-inphase-{ratio:g}", version="cal",
                           description=f"Option B, Ω0 = {ratio:g}, 28/20/68 in phase",
                           gear=replace(base.gear, mesh_frequency_ratio=ratio)))
    anti = replace(base.gear, sun_teeth=30, ring_teeth=70, sun_inertia_kgm2=2.16e-4, ring_inertia_kgm2=3.28e-3)
    out.append(replace(base, name="B-antiphase-1.5", version="cal", description="Option B, Ω0 = 1.5, 30/20/70",
                       gear=anti))
    for mode in (0.9, 1.1):
        g = replace(base.gear, mesh_frequency_ratio=None)
        g = replace(g, motor_shaft_stiffness_nm_per_rad=_option_a_k2(g, mode, base.motor.rotor_inertia_kgm2))
        out.append(replace(base, name=f"A-inphase-{mode:g}", version="cal",
                           description=f"Option A, physical inertias, k2 = {g.motor_shaft_stiffness_nm_per_rad:.3g} "
                                       f"N m/rad (cluster mode at {mode:g} f_m)", gear=g))
    return out


def _label(r: dict) -> str:
    if r["regime"] == "periodic":
        return "period-1" if r["period"] == 1 else "period-n"
    return r["regime"]


def evaluate(records: dict[str, list[dict]]) -> dict:
    """Regimes per sweep, the qualification test and the per-regime line levels of one candidate."""
    per_sweep = {k: sorted({_label(r) for r in recs if r["regime"] not in ("uncertain", "failed")})
                 for k, recs in records.items()}
    found = set().union(*per_sweep.values())
    lines = defaultdict(list)
    for recs in records.values():
        for r in recs:
            if r.get("current_lines_db"):
                lines[_label(r)].append(r["current_lines_db"])
    levels = {}
    for label, rows in lines.items():
        med = {key: float(np.median([row[key] for row in rows])) for key in rows[0]}
        levels[label] = {**med, "points": len(rows)}
    distinguishing = [max(v["fs-fm/2"], v["fs+fm/2"], v["floor_20_400"]) for k, v in levels.items()
                      if k in ("period-n", "quasi_periodic", "chaotic")]
    return {
        "per_sweep": per_sweep,
        "all_four": {"period-1", "period-n", "quasi_periodic", "chaotic"} <= found,
        "each_sweep_two": all(len(v) >= 2 for v in per_sweep.values()),
        "levels": levels,
        "weakest_distinguishing_db": min(distinguishing) if distinguishing else None,
        "counts": {k: dict(Counter(_label(r) for r in recs)) for k, recs in records.items()},
    }


def calibrate(out: Path, *, points: int = 11, workers: int = 2, progress=None) -> Path:
    results = {}
    for cand in candidates():
        records = {}
        for knob in SWEEPS:
            lo, hi = KNOBS[knob][2]
            values = tuple(float(v) for v in np.linspace(lo, hi, points).round(10))
            spec = SweepSpec(kind="bifurcation", preset=cand.to_dict(), axes=((knob, values),),
                             baseline=asdict(baseline(knob)), options=asdict(OPTIONS), fresh=True, seed=0)
            records[knob] = run(spec, out / "sweeps" / cand.name / knob, workers=workers, progress=progress)
        results[cand.name] = (cand, evaluate(records))
    qualified = [(name, ev) for name, (_, ev) in results.items() if ev["all_four"] and ev["each_sweep_two"]]
    choice = max(qualified, key=lambda kv: kv[1]["weakest_distinguishing_db"] or -np.inf)[0] if qualified else None
    path = out / "calibration.md"
    path.write_text(_markdown(results, choice, points))
    return path


def _markdown(results: dict, choice: str | None, points: int) -> str:
    lines = ["# Calibrating the `paper` preset", "",
             "Generated by `epg calibrate` — rerun it to reproduce. Each candidate: fresh sweeps of current, "
             f"temperature rise, wear and damping ratio, {points} values each over the paper's ranges, "
             f"{OPTIONS.section_points} section points and a {OPTIONS.lyapunov_returns}-return exponent per point. "
             "The selection rule is in `sim/calibrate.py`'s docstring.", ""]
    lines += ["| candidate | description | current | temperature | wear | damping | all four | each sweep ≥ 2 |",
              "|---|---|---|---|---|---|---|---|"]
    for name, (cand, ev) in results.items():
        ps = ev["per_sweep"]
        lines.append(f"| {name} | {cand.description} | " + " | ".join(", ".join(ps[k]) or "—" for k in SWEEPS)
                     + f" | {'yes' if ev['all_four'] else 'no'} | {'yes' if ev['each_sweep_two'] else 'no'} |")
    lines += ["", "## What reaches the motor (median i_a levels per regime, dB re the fundamental)", "",
              "| candidate | regime | points | f_s − f_m/2 | f_s + f_m/2 | f_s − f_m | f_s + f_m | floor 20–400 Hz |",
              "|---|---|---|---|---|---|---|---|"]
    for name, (_, ev) in results.items():
        for label, v in sorted(ev["levels"].items()):
            lines.append(f"| {name} | {label} | {v['points']} | {v['fs-fm/2']:.1f} | {v['fs+fm/2']:.1f} | "
                         f"{v['fs-fm']:.1f} | {v['fs+fm']:.1f} | {v['floor_20_400']:.1f} |")
    lines += ["", "## Choice", ""]
    if choice:
        lines.append(f"**{choice}** qualifies and has the highest weakest distinguishing level "
                     f"({results[choice][1]['weakest_distinguishing_db']:.1f} dB re the fundamental).")
    else:
        lines.append("**No candidate qualifies**: none shows all four of period-1, period-n, quasi-periodic and "
                     "chaotic motion with each sweep crossing two regimes. The `paper` preset keeps its "
                     "preliminary values; the per-sweep regimes above say what each candidate does reach.")
    return "\n".join(lines) + "\n"
