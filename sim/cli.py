"""The ``epg`` command line. Exit codes: 0 done, 2 bad arguments or parameters, 3 solver failure (data kept)."""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import asdict, fields
from pathlib import Path

from sim.params import OperatingPoint, ParameterError
from sim.presets import DEFAULT_PRESET, PRESETS

EXIT_USAGE = 2
EXIT_SOLVER = 3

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
    "friction": "friction_coefficient",
    "half_backlash": "half_backlash_um",
}
_LOAD_FIELDS = ("current_a", "stator_current_a", "load_torque_nm")


def _add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="simulate one operating point and write signals, metadata and a figure",
                       description="Simulate the coupled motor–planetary-gear model at one operating point. "
                                   "Defaults are the paper's baseline.")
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
    p.add_argument("--friction", type=float, metavar="MU", help="tooth friction coefficient; 0 switches it off (0.05)")
    p.add_argument("--half-backlash", type=float, metavar="UM", help="initial half backlash b_0, µm (10)")
    p.add_argument("--duration", type=float, metavar="S", help="recorded span after the transient, s (2)")
    p.add_argument("--transient", type=float, metavar="S", help="discarded transient, s (1)")
    p.add_argument("--sample-rate", type=float, metavar="HZ", help="output sample rate, Hz (20000)")
    p.add_argument("--rtol", type=float, help="solver relative tolerance (1e-6)")
    p.add_argument("--seed", type=int, help="seed of the asymmetric planet perturbation (0)")
    p.add_argument("--config", type=Path, metavar="META_JSON", help="rerun a run: its meta.json gives the defaults")
    p.add_argument("--out", type=Path, default=Path("run"), help="output folder (run/)")
    p.add_argument("--no-plot", action="store_true", help="skip the figure")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_simulate)


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from sim.records import inputs_dict, load_inputs, write_run
    from sim.simulate import SolverOptions, simulate, summary

    base = load_inputs(args.config) if args.config else {}
    op_values = dict(base.get("operating_point", asdict(OperatingPoint())))
    explicit = {f: getattr(args, flag) for flag, f in _OP_FLAGS.items() if getattr(args, flag) is not None}
    if any(f in explicit for f in _LOAD_FIELDS):
        op_values.update(dict.fromkeys(_LOAD_FIELDS))
    op_values.update(explicit)
    op = OperatingPoint(**{f.name: op_values[f.name] for f in fields(OperatingPoint)})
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
        print(f"epg: solver failure at t = {result.stats['t_end_s']:.4g} s: {result.stats['status']}; "
              f"partial data written", file=sys.stderr)
        return EXIT_SOLVER
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="epg", description="Regime monitoring of motor-driven planetary gearboxes.")
    sub = parser.add_subparsers(dest="command", required=True)
    _add_simulate(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ParameterError as exc:
        print(f"epg {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("epg: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
