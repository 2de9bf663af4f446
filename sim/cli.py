"""The simulator's ``epg`` commands: simulate, bifurcate, regime-map, dataset, compare-paper, calibrate, wear.

Registered by :mod:`epg.cli`, which owns the parser, the exit codes and the error reporting: a
:class:`sim.params.ParameterError` is exit 2, a :class:`sim.simulate.SolverFailure` exit 3 (data kept)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, fields
from pathlib import Path

import numpy as np

from sim.params import OperatingPoint, ParameterError
from sim.presets import DEFAULT_PRESET, PRESETS

# CLI flag -> OperatingPoint field. Defaults come from OperatingPoint (the paper's baseline) or --config.
_OP_FLAGS = {
    "current": "current_a",
    "stator_current": "stator_current_a",
    "load_torque": "load_torque_nm",
    "voltage": "voltage_v",
    "temperature_rise": "temperature_rise_c",
    "wear": "wear_um",
    "damping_ratio": "damping_ratio",
    "stiffness_variation": "stiffness_variation",
    "error_amplitude": "error_amplitude",
    "half_backlash": "half_backlash_um",
    "stiffness": "stiffness_model",
    "winding_temperature_rise": "winding_temperature_rise_c",
    "oil_follows_temperature": "oil_follows_temperature",
}
_LOAD_FIELDS = ("current_a", "stator_current_a", "load_torque_nm")


def _friction(text: str) -> tuple[str, float | None]:
    """``--friction``: a model name, or a number (constant μ; 0 switches friction off)."""
    names = {"xu": "xu", "benedict-kelley": "benedict_kelley"}
    if text.lower() in names:
        return names[text.lower()], None
    try:
        return "constant", float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid friction {text!r}: give xu, benedict-kelley or a number") from None


def _add_op_flags(p: argparse.ArgumentParser) -> None:
    """The paper's knobs and the preset; defaults (the paper's baseline) are applied later, so that a config
    file or a sweep's baseline can stand between them and the explicit flags."""
    p.add_argument("--preset", choices=sorted(PRESETS), default=None, help=f"parameter preset ({DEFAULT_PRESET})")
    load = p.add_mutually_exclusive_group()
    load.add_argument("--current", type=float, metavar="A",
                      help="referred rotor current I_2' setting the load at rated voltage (the paper's knob; 10)")
    load.add_argument("--stator-current", type=float, metavar="A", help="stator RMS current setting the load")
    load.add_argument("--load-torque", type=float, metavar="NM", help="steady load torque at the motor shaft, N m")
    p.add_argument("--voltage", type=float, metavar="V", help="supply line-line RMS voltage (380)")
    p.add_argument("--temperature-rise", type=float, metavar="C", help="gear temperature rise, °C (50)")
    p.add_argument("--wear", type=float, metavar="UM", help="tooth wear depth, µm (10)")
    p.add_argument("--damping-ratio", type=float, help="mesh damping ratio ζ (0.01)")
    p.add_argument("--stiffness-variation", type=float, help="mesh stiffness variation coefficient ε (0.3)")
    p.add_argument("--error-amplitude", type=float, help="transmission-error amplitude in units of b_c (0.2)")
    p.add_argument("--friction", type=_friction, metavar="MODEL|MU",
                   help="tooth friction: xu, benedict-kelley, or a constant coefficient; 0 switches it off (0.05)")
    p.add_argument("--stiffness", choices=("fourier", "potential-energy"), type=str.lower,
                   help="mesh stiffness model (fourier)")
    p.add_argument("--half-backlash", type=float, metavar="UM", help="initial half backlash b_0, µm (10)")
    p.add_argument("--winding-temperature-rise", type=float, metavar="C",
                   help="motor winding temperature rise: resistances +0.39 %%/K (0)")
    p.add_argument("--oil-follows-temperature", action=argparse.BooleanOptionalAction, default=None,
                   help="take the oil viscosity at the gear temperature rise (off)")
    p.add_argument("--seed", type=int, help="seed of the asymmetric planet perturbation (0)")


def _op_from_args(args: argparse.Namespace, base: dict) -> OperatingPoint:
    """Operating point: OperatingPoint defaults, then ``base`` (a field dict), then the flags given explicitly.

    ``--friction`` sets the friction model and, for a number, the constant coefficient; a base written before
    a field existed takes that field's default.
    """
    values = {**asdict(OperatingPoint()), **base}
    explicit = {f: getattr(args, flag) for flag, f in _OP_FLAGS.items() if getattr(args, flag) is not None}
    if "stiffness_model" in explicit:
        explicit["stiffness_model"] = explicit["stiffness_model"].replace("-", "_")
    if args.friction is not None:
        explicit["friction_model"], mu = args.friction
        if mu is not None:
            explicit["friction_coefficient"] = mu
    if any(f in explicit for f in _LOAD_FIELDS):
        values.update(dict.fromkeys(_LOAD_FIELDS))
    values.update(explicit)
    return OperatingPoint(**{f.name: values[f.name] for f in fields(OperatingPoint)})


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="simulate one operating point and write signals, metadata and a figure",
                       description="Simulate the coupled motor–planetary-gear model at one operating point. "
                                   "Defaults are the paper's baseline.")
    _add_op_flags(p)
    p.add_argument("--duration", type=float, metavar="S", help="recorded span after the transient, s (2)")
    p.add_argument("--transient", type=float, metavar="S", help="discarded transient, s (1)")
    p.add_argument("--sample-rate", type=float, metavar="HZ", help="output sample rate, Hz (20000)")
    p.add_argument("--rtol", type=float, help="solver relative tolerance (1e-6)")
    p.add_argument("--config", type=Path, metavar="META_JSON", help="rerun a run: its meta.json gives the defaults")
    p.add_argument("--out", type=Path, default=Path("run"), help="output folder (run/)")
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.records import inputs_dict, load_inputs, write_run
    from sim.simulate import SolverFailure, SolverOptions, simulate, summary

    base = load_inputs(args.config) if args.config else {}
    op = _op_from_args(args, base.get("operating_point", asdict(OperatingPoint())))
    solver = dict(base.get("solver", asdict(SolverOptions())))
    if args.sample_rate is not None:
        solver["sample_rate_hz"] = args.sample_rate
    if args.rtol is not None:
        solver["rtol"] = args.rtol
    options = SolverOptions(**solver)
    preset = args.preset or base.get("preset", DEFAULT_PRESET)
    duration = args.duration if args.duration is not None else base.get("duration_s", 2.0)
    transient = args.transient if args.transient is not None else base.get("transient_s", 1.0)
    seed = args.seed if args.seed is not None else base.get("seed", 0)

    bar = tqdm(total=round(transient + duration, 3), unit="s sim", disable=True if args.quiet else None,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")

    def progress(t: float, t_end: float) -> None:
        bar.update(round(t, 3) - bar.n)

    t0 = time.perf_counter()
    result = simulate(preset, op, duration_s=duration, transient_s=transient, seed=seed, options=options,
                      progress=progress)
    bar.close()
    wall = time.perf_counter() - t0
    inputs = inputs_dict(result, duration_s=duration, transient_s=transient, seed=seed, options=options)
    write_run(args.out, result, inputs)
    if not args.no_plot and result.t_s.size > 1:
        from sim.plots import four_panel

        four_panel(result, args.out / "figure.png")
    s = summary(result)
    print(f"wrote {args.out}/ ({result.t_s.size} samples, {s['section_points']} section points) in {wall:.1f} s")
    print(f"stator RMS {s['stator_rms_a']:.3f} A, T_e {s['torque_e_mean_nm']:.2f} N m, "
          f"{s['speed_motor_mean_rpm']:.1f} rpm, load share {', '.join(f'{x:.2f}' for x in s['load_share'])}")
    for e in result.events:
        print(f"event: {e['kind']}: {e.get('detail', '')}", file=sys.stderr)
    if result.stats["status"] not in ("ok", "stalled"):
        raise SolverFailure(f"solver failure at t = {result.stats['t_end_s']:.4g} s: {result.stats['status']}; "
                            f"partial data written to {args.out}/")
    return 0


def _add_label_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--section-points", type=int, default=2000, help="section points labelled per point (2000)")
    p.add_argument("--lyapunov-returns", type=int, default=2000,
                   help="returns for the section-map Lyapunov exponent; 0 skips it (2000)")
    p.add_argument("--workers", type=int, default=2, help="processes (2: one per core)")
    p.add_argument("--out", type=Path, required=True, help="output folder; rerun the same command to resume")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_bifurcate(sub) -> None:
    from sim.sweep import KNOBS

    p = sub.add_parser("bifurcate", help="bifurcation sweep of one knob (forward and backward continuation)",
                       description="Sweep one of the paper's knobs; each point is labelled (periodic n, "
                                   "quasi-periodic, chaotic, uncertain). Other knobs: the paper's baseline for "
                                   "that sweep (docs/model.md decision 4), or as given.")
    p.add_argument("--param", required=True, choices=sorted(KNOBS), help="the knob to sweep")
    p.add_argument("--from", dest="start", type=float, help="first value (the paper's range by default)")
    p.add_argument("--to", dest="stop", type=float, help="last value")
    p.add_argument("--points", type=int, default=400, help="number of values (400)")
    p.add_argument("--fresh", action="store_true",
                   help="independent points from the steady state, in parallel, instead of two continued branches")
    p.add_argument("--figures-at", type=str, metavar="V1,V2", help="four-panel figures at these knob values")
    _add_label_flags(p)
    _add_op_flags(p)
    p.set_defaults(func=_bifurcate)


def _add_regime_map(sub) -> None:
    from sim.sweep import KNOBS

    p = sub.add_parser("regime-map", help="2-D map of regimes over two knobs (independent points, in parallel)")
    p.add_argument("--x", required=True, choices=sorted(KNOBS))
    p.add_argument("--y", required=True, choices=sorted(KNOBS))
    p.add_argument("--x-from", type=float)
    p.add_argument("--x-to", type=float)
    p.add_argument("--y-from", type=float)
    p.add_argument("--y-to", type=float)
    p.add_argument("--nx", type=int, default=16, help="values along x (16)")
    p.add_argument("--ny", type=int, default=11, help="values along y (11)")
    _add_label_flags(p)
    _add_op_flags(p)
    p.set_defaults(func=_regime_map)


def _axis(knob: str, start: float | None, stop: float | None, n: int) -> list[float]:
    from sim.sweep import KNOBS

    lo, hi = KNOBS[knob][2]
    if n < 1:
        raise ParameterError(f"the number of points must be >= 1, got {n}")
    return np.linspace(lo if start is None else start, hi if stop is None else stop, n).round(12).tolist()


def _sweep_progress(quiet: bool):
    from tqdm import tqdm

    bar = tqdm(unit="pt", disable=True if quiet else None)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    return bar, update


def _spec(args: argparse.Namespace, kind: str, axes: tuple, base: OperatingPoint):
    from sim.labels import LabelOptions
    from sim.sweep import SweepSpec

    opts = LabelOptions(section_points=args.section_points, lyapunov_returns=args.lyapunov_returns)
    return SweepSpec(kind=kind, preset=args.preset or DEFAULT_PRESET, axes=axes, baseline=asdict(base),
                     options=asdict(opts), fresh=getattr(args, "fresh", False), seed=args.seed or 0)


def _bifurcate(args: argparse.Namespace) -> int:
    from sim import sweep
    from sim.plots import bifurcation_diagram, four_panel
    from sim.simulate import simulate

    values = _axis(args.param, args.start, args.stop, args.points)
    base = _op_from_args(args, asdict(sweep.baseline(args.param)))
    spec = _spec(args, "bifurcation", ((args.param, tuple(values)),), base)
    bar, update = _sweep_progress(args.quiet)
    t0 = time.perf_counter()
    records = sweep.run(spec, args.out, workers=args.workers, progress=update)
    bar.close()
    wall = time.perf_counter() - t0
    sections = sweep.load_sections(args.out, records)
    sweep.write_csv(records, args.out / "sweep.csv", [args.param])
    unit = sweep.KNOBS[args.param][1]
    bifurcation_diagram(records, sections, args.param, unit, args.out / "bifurcation.png")
    for v in _values(args.figures_at):
        r = simulate(spec.preset, sweep.with_knob(base, args.param, v), duration_s=1.0, transient_s=1.5,
                     seed=spec.seed)
        four_panel(r, args.out / f"four-panel-{args.param}-{v:g}.png")
    _report(records, wall, args.out)
    return 0


def _regime_map(args: argparse.Namespace) -> int:
    from sim import sweep
    from sim.plots import regime_map

    if args.x == args.y:
        raise ParameterError("--x and --y must be different knobs")
    xs = _axis(args.x, args.x_from, args.x_to, args.nx)
    ys = _axis(args.y, args.y_from, args.y_to, args.ny)
    base = _op_from_args(args, asdict(sweep.baseline(args.x)))
    spec = _spec(args, "regime-map", ((args.x, tuple(xs)), (args.y, tuple(ys))), base)
    bar, update = _sweep_progress(args.quiet)
    t0 = time.perf_counter()
    records = sweep.run(spec, args.out, workers=args.workers, progress=update)
    bar.close()
    wall = time.perf_counter() - t0
    sweep.write_csv(records, args.out / "map.csv", [args.x, args.y])
    regime_map(records, args.x, args.y, xs, ys, args.out / "regime-map.png",
               units=(sweep.KNOBS[args.x][1], sweep.KNOBS[args.y][1]))
    _report(records, wall, args.out)
    return 0


def _values(text: str | None) -> list[float]:
    if not text:
        return []
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"--figures-at takes comma-separated numbers, got {text!r}") from None


def _report(records: list[dict], wall: float, out: Path) -> None:
    from collections import Counter

    counts = Counter(r["regime"] if r["regime"] != "periodic" else f"periodic-{r['period']}" for r in records)
    print(f"wrote {out}/ ({len(records)} points in {wall:.1f} s this run): "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))


def _add_dataset(sub) -> None:
    from sim.dataset import SAMPLERS

    p = sub.add_parser("dataset", help="labelled dataset of sensor windows over sampled operating points",
                       description="Sample operating points over current, voltage, temperature rise, wear and "
                                   "damping ratio (the paper's ranges unless --ranges), label each, and cut it into "
                                   "three-phase current and line-voltage windows at each SNR. Resumable: rerun the "
                                   "same command to continue.")
    p.add_argument("--points", type=int, default=100, help="operating points (100; a grid needs k^d)")
    p.add_argument("--sampler", choices=SAMPLERS, default="lhs", help="Latin hypercube or full grid (lhs)")
    p.add_argument("--ranges", metavar="KNOB=LO:HI,...",
                   help="ranges over the paper's, e.g. current=0:50,voltage=300:420; KNOB=V fixes a knob")
    p.add_argument("--snr-db", default="clean,70,50,30", metavar="LIST",
                   help="window sets: SNRs in dB, 'clean' for none (clean,70,50,30)")
    p.add_argument("--windows-per-point", type=int, default=2, metavar="K", help="windows per point and SNR (2)")
    p.add_argument("--window-rate", type=float, default=10000.0, metavar="HZ", help="window sample rate (10000)")
    p.add_argument("--window", type=float, default=1.0, metavar="S", help="window length, s (1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the sampler, the simulator and the sensor draws (0)")
    p.add_argument("--min-class-points", type=int, default=0, metavar="N",
                   help="refine around any trainable class with fewer than N points (0: no refinement)")
    p.add_argument("--refine-rounds", type=int, default=4, metavar="R", help="refinement rounds at most (4)")
    p.add_argument("--refine-points", type=int, default=24, metavar="K",
                   help="new points per short class and round (24)")
    p.add_argument("--refine-radius", type=float, default=0.03, metavar="F",
                   help="refinement step, fraction of each knob's range (0.03)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster, e.g. tcp://HOST:8786 (instead of local processes)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    _add_label_flags(p)
    p.set_defaults(func=_dataset)


def _dataset(args: argparse.Namespace) -> int:
    from sim.dataset import DatasetConfig, generate, parse_ranges, parse_snrs
    from sim.labels import LabelOptions
    from sim.sensor import SensorModel

    config = DatasetConfig(
        points=args.points, sampler=args.sampler, ranges=parse_ranges(args.ranges), snr_db=parse_snrs(args.snr_db),
        windows_per_point=args.windows_per_point, seed=args.seed, preset=args.preset,
        sensor=SensorModel(fs_hz=args.window_rate, window_s=args.window), min_class_points=args.min_class_points,
        refine_rounds=args.refine_rounds, refine_points=args.refine_points, refine_radius=args.refine_radius,
        options=LabelOptions(section_points=args.section_points, lyapunov_returns=args.lyapunov_returns))
    report = generate(config, args.out, workers=args.workers, scheduler=args.scheduler, quiet=args.quiet)
    rate = f", {report.windows / report.wall_s:.2f} windows/s" if report.computed == report.points else ""
    print(f"wrote {args.out}/ ({report.points} points, {report.windows} windows; {report.computed} points computed "
          f"in {report.wall_s:.1f} s this run{rate}): " + ", ".join(f"{k} {v}" for k, v in report.regimes.items()))
    return 0


def _add_compare_paper(sub) -> None:
    p = sub.add_parser("compare-paper", help="regenerate docs/paper-comparison.md: the paper's claims vs epg's sweeps",
                       description="Sweep the five knobs (resumable; sweeps kept under OUT/sweeps) and write "
                                   "OUT/paper-comparison.md with the diagrams and a verdict per claim.")
    p.add_argument("--out", type=Path, default=Path("docs"), help="output folder (docs/)")
    p.add_argument("--points", type=int, default=41, help="values per knob (41)")
    p.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    p.add_argument("--section-points", type=int, default=2000)
    p.add_argument("--lyapunov-returns", type=int, default=1000)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_compare_paper)


def _compare_paper(args: argparse.Namespace) -> int:
    from sim.labels import LabelOptions
    from sim.paper import compare

    bar, update = _sweep_progress(args.quiet)
    opts = LabelOptions(section_points=args.section_points, lyapunov_returns=args.lyapunov_returns)
    path = compare(args.out, preset=args.preset, points=args.points, options=opts, workers=args.workers,
                   progress=update)
    bar.close()
    print(f"wrote {path}")
    return 0


def _add_calibrate(sub) -> None:
    p = sub.add_parser("calibrate", help="rerun the calibration of the paper preset and write calibration.md",
                       description="Coarse sweeps of each candidate parameter set (Option A/B, tooth counts); "
                                   "report regimes and stator-current line levels; apply the selection rule.")
    p.add_argument("--out", type=Path, default=Path("docs/calibration"), help="output folder (docs/calibration)")
    p.add_argument("--points", type=int, default=11, help="values per sweep (11)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_calibrate)


def _calibrate(args: argparse.Namespace) -> int:
    from sim.calibrate import calibrate

    bar, update = _sweep_progress(args.quiet)
    path = calibrate(args.out, points=args.points, workers=args.workers, progress=update)
    bar.close()
    print(f"wrote {path}")
    return 0


def _add_wear(sub) -> None:
    p = sub.add_parser("wear", help="Archard wear prognosis over operating hours: table, CSV, figure",
                       description="Integrate Archard wear (Flodin–Andersson single-point form) of the sun, planet "
                                   "and ring flanks over operating hours at one operating point, and report the "
                                   "hours until a wear threshold.")
    _add_op_flags(p)
    p.add_argument("--config", type=Path, metavar="META_JSON", help="operating point and preset from a run's meta.json")
    p.add_argument("--hours", default="0:20000", metavar="START:END", help="operating hours (0:20000)")
    p.add_argument("--steps", type=int, default=200, help="wear steps over the range (200)")
    p.add_argument("--threshold", type=float, default=None, metavar="UM",
                   help="wear threshold, µm (38: the paper's replace-gear limit)")
    p.add_argument("--wear-coefficient", type=float, metavar="M2_PER_N",
                   help="Archard wear coefficient k_w, m²/N (the preset's: 5e-18)")
    p.add_argument("--quasi-static", action="store_true",
                   help="loads from the quasi-static mesh instead of a short simulated run")
    p.add_argument("--out", type=Path, default=Path("wear"), help="output folder (wear/)")
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.set_defaults(func=_wear)


def _wear(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from sim.presets import get_preset
    from sim.records import load_inputs
    from sim.wear import REPLACE_GEAR_UM, parse_hours, wear_progression, write_wear

    base = load_inputs(args.config) if args.config else {}
    op = _op_from_args(args, base.get("operating_point", {}))
    preset = get_preset(args.preset or base.get("preset", DEFAULT_PRESET))
    if args.wear_coefficient is not None:
        preset = replace(preset, gear=replace(preset.gear, wear_coefficient_m2_per_n=args.wear_coefficient))
    threshold = REPLACE_GEAR_UM if args.threshold is None else args.threshold
    result = wear_progression(preset, op, hours=parse_hours(args.hours), steps=args.steps, threshold_um=threshold,
                              source="quasi_static" if args.quasi_static else "simulated", seed=args.seed or 0)
    write_wear(args.out, result)
    if not args.no_plot:
        from sim.plots import wear_figure

        wear_figure(result, args.out / "wear.png")
    names = list(result.depth_um)
    print(f"Archard wear, k_w = {result.wear_coefficient_m2_per_n:.3g} m²/N, loads: {result.source}; "
          f"maximum depth per flank, µm")
    print(f"{'hours':>9s} " + " ".join(f"{n:>16s}" for n in names))
    rows = np.unique(np.linspace(0, result.hours.size - 1, min(11, result.hours.size)).round().astype(int))
    for i in rows:
        print(f"{result.hours[i]:9.0f} " + " ".join(f"{result.depth_um[n][i]:16.2f}" for n in names))
    if result.hours_to_threshold is not None:
        print(f"threshold {threshold:g} µm reached after {result.hours_to_threshold:.0f} h ({result.critical_flank})")
    elif result.hours_to_threshold_extrapolated is not None:
        print(f"threshold {threshold:g} µm not reached by {result.hours[-1]:.0f} h; extrapolated "
              f"{result.hours_to_threshold_extrapolated:.0f} h ({result.critical_flank})")
    else:
        print(f"threshold {threshold:g} µm not reached: no wear at this operating point")
    print(f"wrote {args.out}/")
    return 0


def add_commands(sub) -> None:
    """Register the simulator's subcommands on ``sub`` (an argparse subparsers action)."""
    _add_simulate(sub)
    _add_bifurcate(sub)
    _add_regime_map(sub)
    _add_dataset(sub)
    _add_compare_paper(sub)
    _add_calibrate(sub)
    _add_wear(sub)
