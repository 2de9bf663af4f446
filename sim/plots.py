"""Figures: the paper's four panels (phase, time, spectrum, Poincaré) plus the stator-current spectrum.

Headless: the Agg backend is selected here, before pyplot is imported. ``REGIME_COLORS`` (:mod:`sim.colors`) is the
project's one colour per regime (Okabe–Ito, colour-blind safe); every figure that colours by regime uses it.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from sim.colors import REGIME_COLORS  # noqa: E402
from sim.simulate import SimulationResult, summary  # noqa: E402
from sim.spectrum import spectrum_db  # noqa: E402


def four_panel(result: SimulationResult, path: Path, *, planet: int | None = None,
               mesh_periods_shown: int = 30) -> Path:
    """Write the run's figure: δ_sp/b_c phase diagram, time history, spectrum and Poincaré section, i_a spectrum.

    ``planet`` (0-based) defaults to the most loaded one, so a floating planet does not hide the dynamics.
    """
    if planet is None:
        planet = int(np.nanargmax(result.load_share)) if np.any(np.isfinite(result.load_share)) else 0
    b_c = result.model.preset.gear.length_scale_m
    s = summary(result)
    f_mesh = s["mesh_frequency_hz"] or 1.0
    w_mesh = 2 * np.pi * f_mesh
    x = result.deflection_sp_m[:, planet] / b_c
    v = result.deflection_rate_sp_m_s[:, planet] / (b_c * w_mesh)
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.5), constrained_layout=True)
    ax = axes[0, 0]
    ax.plot(x, v, lw=0.3, color="0.2")
    ax.set(xlabel=rf"$\delta_{{sp{planet + 1}}}/b_c$", ylabel=r"$\dot\delta_{sp}/(b_c\,\omega_m)$",
           title="Phase diagram")
    ax = axes[0, 1]
    n_show = min(x.size, int(mesh_periods_shown * result.fs_hz / f_mesh))
    ax.plot(result.t_s[-n_show:], x[-n_show:], lw=0.6)
    ax.axhline(result.model.system.b_sp / b_c, color="0.5", ls=":", lw=0.8)
    ax.axhline(-result.model.system.b_sp / b_c, color="0.5", ls=":", lw=0.8)
    ax.set(xlabel="t (s)", ylabel=r"$\delta_{sp}/b_c$", title=f"Time domain (last {mesh_periods_shown} mesh periods)")
    ax = axes[0, 2]
    f, db = spectrum_db(x - np.mean(x), result.fs_hz)
    ax.plot(f / f_mesh, db, lw=0.5)
    ax.set(xlim=(0, 4), ylim=(max(db.min(), -160), 5), xlabel=r"$f/f_m$", ylabel="dB re largest line",
           title=f"Spectrum of δ_sp (f_m = {f_mesh:.1f} Hz)")
    ax = axes[1, 0]
    ax.plot(result.section_deflection_sp_m[:, planet] / b_c,
            result.section_deflection_rate_sp_m_s[:, planet] / (b_c * w_mesh), ".", ms=2, color="k")
    ax.set(xlabel=r"$\delta_{sp}/b_c$", ylabel=r"$\dot\delta_{sp}/(b_c\,\omega_m)$",
           title=f"Poincaré section, planet {planet + 1} (Z_s θ_s = 2πk, {s['section_points']} points)")
    ax = axes[1, 1]
    f, db = spectrum_db(result.i_abc_a[:, 0], result.fs_hz)
    span = result.t_s.size / result.fs_hz
    ax.plot(f, db, lw=0.5)
    ax.set(xlim=(0, min(result.fs_hz / 2, 3 * f_mesh)), ylim=(max(db.min(), -200), 5),
           xlabel=f"f (Hz)   [Hann, one {span:.2f} s window, Δf = {1 / span:.2f} Hz]",
           ylabel="dB re fundamental", title="Stator current i_a spectrum")
    ax = axes[1, 2]
    ax.axis("off")
    op = result.model.op
    lines = [f"preset {result.model.preset.name} v{result.model.preset.version}",
             f"voltage {op.voltage_v:g} V, ΔT {op.temperature_rise_c:g} °C, wear {op.wear_um:g} µm",
             f"ζ {op.damping_ratio:g}, ε {op.stiffness_variation:g}, e {op.error_amplitude:g} b_c, "
             f"μ {op.friction_coefficient:g}",
             f"I_1 (RMS) {s['stator_rms_a']:.3f} A, T_e {s['torque_e_mean_nm']:.2f} N m",
             f"speed {s['speed_motor_mean_rpm']:.1f} rpm, slip {s['slip_mean']:.4f}",
             "load share " + ", ".join(f"{x:.2f}" for x in s["load_share"]),
             f"events: {', '.join(e['kind'] for e in result.events) or 'none'}"]
    ax.text(0, 1, "\n".join(lines), va="top", family="monospace", fontsize=9)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _legend(ax, regimes) -> None:
    for regime in REGIME_COLORS:
        if regime in regimes:
            ax.plot([], [], "s", color=REGIME_COLORS[regime], label=regime.replace("_", "-"))
    ax.legend(loc="upper right", fontsize=8, markerscale=1.5)


def bifurcation_diagram(records: list[dict], sections: dict[str, np.ndarray], knob: str, unit: str, path: Path,
                        *, last: int = 200) -> Path:
    """Section values of δ_sp/b_c (the last ``last`` per point) against the knob, one panel per branch."""
    branches = sorted({r.get("direction", "fresh") for r in records}, key=["forward", "backward", "fresh"].index)
    fig, axes = plt.subplots(len(branches), 1, figsize=(11, 3.6 * len(branches)), squeeze=False, sharex=True,
                             constrained_layout=True)
    for ax, branch in zip(axes[:, 0], branches, strict=True):
        seen = set()
        for r in records:
            if r.get("direction", "fresh") != branch or r["key"] not in sections:
                continue
            y = sections[r["key"]][-last:]
            seen.add(r["regime"])
            size = 3.0 if r["regime"] == "periodic" else 0.8  # a few periodic points must stay visible
            ax.plot(np.full(y.size, r[knob]), y, ".", ms=size, mew=0, color=REGIME_COLORS.get(r["regime"], "#CC79A7"))
        ax.set(ylabel=r"$\delta_{sp}/b_c$ at the section", title=f"{branch} branch")
        _legend(ax, seen)
    axes[-1, 0].set_xlabel(f"{knob} ({unit})" if unit else knob)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def regime_map(records: list[dict], kx: str, ky: str, xs, ys, path: Path, *, units: tuple[str, str] = ("", "")) -> Path:
    """A 2-D map of labels (one colour per regime), periods written in the periodic cells."""
    from matplotlib.colors import ListedColormap

    names = list(REGIME_COLORS)
    grid = np.full((len(ys), len(xs)), np.nan)
    fig, ax = plt.subplots(figsize=(9, 6.5), constrained_layout=True)
    for r in records:
        if r["regime"] in names:
            grid[r["iy"], r["ix"]] = names.index(r["regime"])
            if r["regime"] == "periodic" and r.get("period"):
                ax.text(xs[r["ix"]], ys[r["iy"]], str(r["period"]), ha="center", va="center", fontsize=7,
                        color="white")
    dx = (xs[1] - xs[0]) / 2 if len(xs) > 1 else 0.5
    dy = (ys[1] - ys[0]) / 2 if len(ys) > 1 else 0.5
    ax.imshow(grid, origin="lower", aspect="auto", cmap=ListedColormap([REGIME_COLORS[n] for n in names]),
              vmin=-0.5, vmax=len(names) - 0.5, extent=(xs[0] - dx, xs[-1] + dx, ys[0] - dy, ys[-1] + dy),
              interpolation="nearest")
    ax.set(xlabel=f"{kx} ({units[0]})" if units[0] else kx, ylabel=f"{ky} ({units[1]})" if units[1] else ky,
           title="Regime map (numbers: period n)")
    _legend(ax, {r["regime"] for r in records})
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def wear_figure(result, path: Path) -> Path:
    """Wear prognosis: maximum depth per flank against hours (with the threshold), and the final profiles."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(13, 5), constrained_layout=True)
    for name, depth in result.depth_um.items():
        ax.plot(result.hours, depth, label=name.replace("_", " "))
    ax.axhline(result.threshold_um, color="k", ls="--", lw=0.8, label=f"threshold {result.threshold_um:g} µm")
    if result.hours_to_threshold is not None:
        ax.axvline(result.hours_to_threshold, color="0.5", ls=":", lw=0.8)
    title = (f"{result.hours_to_threshold:.0f} h to threshold ({result.critical_flank.replace('_', ' ')})"
             if result.hours_to_threshold is not None else "threshold not reached in range")
    title += f"; k_w {result.wear_coefficient_m2_per_n:.2g} m²/N, loads {result.source.replace('_', '-')}"
    ax.set(xlabel="operating hours", ylabel="maximum wear depth (µm)", title=title)
    ax.legend(fontsize=8)
    for name, rho in result.profile_rho_m.items():
        line, = bx.plot(1e3 * rho, result.profile_um[name], label=name.replace("_", " "))
        bx.axvline(1e3 * result.pitch_rho_m[name], color=line.get_color(), ls=":", lw=0.7)
    bx.set(xlabel="roll distance on the flank ρ (mm; dotted: pitch point)", ylabel="wear depth (µm)",
           title=f"Wear profile along the flank after {result.hours[-1]:.0f} h")
    bx.legend(fontsize=8)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
