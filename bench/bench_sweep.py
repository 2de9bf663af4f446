"""Sweep benchmark: one bifurcation sweep at the labeller's lengths, and its cost through scipy, as a ratio.

Runs ``epg bifurcate``'s machinery (forward and backward continued branches, one per core, 2000 section points
and a 2000-return section-map exponent per point, at the labelling tolerances) on the current knob, then
measures scipy ``solve_ivp(RK45)`` with the plain-Python right-hand side (a child process with
``NUMBA_DISABLE_JIT=1``) on a short span at the same tolerance, and prices the sweep's simulated seconds at
that rate. Printed side by side; nothing is asserted.

    python bench/bench_sweep.py [--points 400] [--workers 2] [--out /tmp/epg-bench-sweep]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from sim.labels import LABEL_SOLVER, LabelOptions
from sim.sweep import SweepSpec, baseline, run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=400)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("/tmp/epg-bench-sweep"))
    ap.add_argument("--python-span", type=float, default=0.01, help="simulated s for the scipy + Python RHS rate")
    ap.add_argument("--fresh", action="store_true", help="independent points (one labelled point per value)")
    ap.add_argument("--friction-model", default="constant", choices=("constant", "xu", "benedict_kelley"))
    ap.add_argument("--lyapunov-returns", type=int, default=LabelOptions().lyapunov_returns,
                    help="returns for the section-map exponent; 0 times the sweep without it")
    args = ap.parse_args()
    shutil.rmtree(args.out, ignore_errors=True)
    values = tuple(float(v) for v in np.linspace(0.0, 50.0, args.points).round(10))
    options = LabelOptions(lyapunov_returns=args.lyapunov_returns)
    spec = SweepSpec(kind="bifurcation", preset="paper", axes=(("current", values),),
                     baseline=asdict(replace(baseline("current"), friction_model=args.friction_model)),
                     options=asdict(options), fresh=args.fresh, seed=0)
    t0 = time.perf_counter()
    records = run(spec, args.out, workers=args.workers)
    wall = time.perf_counter() - t0
    ok = [r for r in records if "timings_s" in r]
    sim_cpu = sum(r["timings_s"]["simulate"] for r in ok)
    lle_cpu = sum(r["timings_s"]["lyapunov"] for r in ok)
    simulated = sum(r["timings_s"]["simulated_s"] for r in ok)
    child = subprocess.run(
        [sys.executable, str(Path(__file__).with_name("bench_solver.py")), "--child-python", "--python-span",
         str(args.python_span), "--rtol", str(LABEL_SOLVER.rtol)],
        input=json.dumps(_settled().tolist()), capture_output=True, text=True, check=True,
        env={**__import__("os").environ, "NUMBA_DISABLE_JIT": "1"})
    py = json.loads(child.stdout)
    py_rate = py["wall_s"] / py["span_s"]  # wall seconds per simulated second
    scipy_sim_cpu = py_rate * simulated
    mode = "fresh points" if args.fresh else "forward + backward continued branches"
    mode += f", {args.friction_model} friction"
    print(f"sweep: current 0-50 A, {args.points} values, {mode}: {len(records)} labelled points, "
          f"{args.workers} workers, labeller lengths (2000 section points, {args.lyapunov_returns}-return exponent)")
    print(f"  wall time                         {wall:9.1f} s  ({wall / 60:.2f} min)")
    print(f"  simulation CPU time (all points)  {sim_cpu:9.1f} s  ({simulated:.0f} simulated s)")
    print(f"  Lyapunov-exponent CPU time        {lle_cpu:9.1f} s")
    print(f"  scipy RK45 + Python RHS, same tolerance: {py_rate:.2f} s per simulated s "
          f"-> the sweep's simulations would take {scipy_sim_cpu / 3600:.1f} CPU-hours, "
          f"{scipy_sim_cpu / sim_cpu:.0f}x the compiled solver")


def _settled() -> np.ndarray:
    from sim.params import OperatingPoint
    from sim.simulate import simulate

    return simulate("paper", OperatingPoint(), duration_s=0.01, transient_s=0.5).states[-1]


if __name__ == "__main__":
    main()
