"""The done-when check of the atlas (issue 22): the advice along the paper's current and voltage sweeps against
``epg bifurcate`` at the same points, with the atlas's own labeller options, other knobs at the paper's baseline.

    python3 bench/advice_agreement.py [--atlas monitor/models/atlas/atlas.parquet] [--out bench-out/advice]
                                      [--points check|other]

Runs (or resumes) ``epg bifurcate --fresh --param current`` and ``--param voltage`` (independent points from the
steady state, as the atlas's) into OUT, then asks :func:`monitor.advice.advise` at each swept value (the knob I₂′
given directly, as the sweep's knob is I₂′) and counts the points whose expected class (periodic / quasi-periodic /
chaotic / uncertain) is the class the sweep found: over all points, and over those where the advice says no
boundary crosses the atlas's cell. Prints them per sweep and overall, with the wall time of the sweeps and the
machine's load. A rerun reuses the finished sweeps (``epg bifurcate`` resumes).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

from monitor.advice import Readings, advise
from monitor.atlas import DEFAULT_ATLAS, Atlas, regime_class, regime_name
from sim import sweep
from sim.asset import Asset
from sim.params import OperatingPoint
from sim.presets import get_preset

#: The sweeps' values: between the atlas's grid values (on a grid value a fresh sweep's point is the atlas's own
#: computation, the same labeller from the same state: they agree by construction), so the check measures the
#: interpolation rule against points the atlas never computed.
SWEEPS = {"current": (2.5, 47.5, 10), "voltage": (215.0, 485.0, 10)}
#: Other points between the grid values (``--points other``: a quarter of the current's 5 A spacing off the grid,
#: every 15 V), to test a rule on points other than those it was judged by.
OTHER_SWEEPS = {"current": (1.25, 48.75, 20), "voltage": (207.5, 492.5, 20)}


def run_sweep(knob: str, atlas: Atlas, out: Path, sweeps: dict = SWEEPS) -> float:
    lo, hi, n = sweeps[knob]
    o = atlas.meta["options"]
    cmd = [sys.executable, "-m", "epg", "bifurcate", "--param", knob, "--from", str(lo), "--to", str(hi),
           "--points", str(n), "--section-points", str(o["section_points"]), "--lyapunov-returns",
           str(o["lyapunov_returns"]), "--preset", atlas.meta["preset"], "--fresh", "--out", str(out / knob),
           "--quiet"]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def agreement(knob: str, atlas: Atlas, out: Path) -> tuple[int, ...]:
    """Print each point's classes; (agreeing, points) over all points, off a boundary cell, and where both the
    advice and the sweep decided a class (neither uncertain)."""
    asset = Asset.from_preset(get_preset(atlas.meta["preset"]))
    base = OperatingPoint()
    rows = []
    for r in sorted(sweep.load_records(out / knob), key=lambda r: r["index"]):
        point = {"current_a": base.current_a, "voltage_v": base.voltage_v, sweep.KNOBS[knob][0]: r[knob]}
        a = advise(atlas, asset, Readings(voltage_v=point["voltage_v"], temperature_rise_c=base.temperature_rise_c,
                                          wear_um=base.wear_um, current_a=point["current_a"]))
        expected = regime_class(a.regime) if a.regime else "outside"
        found = regime_class(regime_name(r["regime"], r.get("period")))
        boundary = bool(a.expected and a.expected["boundary"])
        rows.append((expected == found, boundary, "uncertain" not in (expected, found)))
        print(f"  {knob} {r[knob]:8.3f}: atlas {expected:15s} bifurcate {found:15s}"
              f"{'' if expected == found else '  <- differs'}{'  (boundary cell)' if boundary else ''}")
    inner = [same for same, boundary, _ in rows if not boundary]
    decided = [same for same, _, both in rows if both]
    return sum(r[0] for r in rows), len(rows), sum(inner), len(inner), sum(decided), len(decided)


def _share(same: int, n: int) -> str:
    return f"{same}/{n} = {100 * same / max(n, 1):.1f} %"


def _summary(f) -> str:
    return f"{_share(*f[:2])}; off a boundary cell {_share(*f[2:4])}; where both decided {_share(*f[4:])}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--atlas", type=Path, default=DEFAULT_ATLAS)
    p.add_argument("--out", type=Path, default=Path("bench-out/advice"))
    p.add_argument("--points", choices=("check", "other"), default="check",
                   help="the done-when check's points (halfway between grid values), or others between them")
    args = p.parse_args()
    atlas = Atlas.load(args.atlas)
    sweeps = SWEEPS if args.points == "check" else OTHER_SWEEPS
    totals = [0] * 6
    for knob in sweeps:
        wall = run_sweep(knob, atlas, args.out, sweeps)
        print(f"epg bifurcate --fresh --param {knob}: {wall:.0f} s this run (load {os.getloadavg()[0]:.1f})")
        figures = agreement(knob, atlas, args.out)
        totals = [t + f for t, f in zip(totals, figures, strict=True)]
        print(f"  agree {_summary(figures)}")
    print(f"overall: agree {_summary(totals)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
