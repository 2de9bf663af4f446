"""Sweep benchmark: one bifurcation sweep at the labeller's lengths, and its cost through scipy, as a ratio.

Runs ``epg bifurcate``'s machinery (forward and backward continued branches, one per core, 2000 section points
and a 2000-return section-map exponent per point, at the labelling tolerances) on the current knob, then
measures scipy ``solve_ivp(RK45)`` with the plain-Python right-hand side (a child process with
``NUMBA_DISABLE_JIT=1``) on a short span at the same tolerance, and prices the sweep's simulated seconds at
that rate. Printed side by side; nothing is asserted.

With ``--compare-exponents`` the same sweep runs three times in one process — without the exponent, with the
twin-trajectory exponent (rtol 1e-10) and with the tangent riding on the labelling run — and prints each
"sweep with exponent / sweep without" wall-time ratio.

    python bench/bench_sweep.py [--points 400] [--workers 2] [--out /tmp/epg-bench-sweep] [--compare-exponents]
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from collections import Counter
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from sim.labels import LABEL_SOLVER, LYAPUNOV_METHODS, LabelOptions, label_run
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
    ap.add_argument("--lyapunov-method", default=LabelOptions().lyapunov_method, choices=LYAPUNOV_METHODS)
    ap.add_argument("--compare-exponents", action="store_true",
                    help="time the sweep without the exponent, with the twins and with the tangent, in this run")
    args = ap.parse_args()
    if args.compare_exponents:
        _compare_exponents(args)
        return
    wall, records, _ = _sweep(args, args.lyapunov_returns, args.lyapunov_method)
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
    print(f"sweep: {_mode(args)}: {len(records)} labelled points, {args.workers} workers, labeller lengths "
          f"(2000 section points, {args.lyapunov_returns}-return {args.lyapunov_method} exponent)")
    print(f"  wall time                         {wall:9.1f} s  ({wall / 60:.2f} min)")
    print(f"  simulation CPU time (all points)  {sim_cpu:9.1f} s  ({simulated:.0f} simulated s)")
    print(f"  Lyapunov-exponent CPU time        {lle_cpu:9.1f} s")
    print(f"  scipy RK45 + Python RHS, same tolerance: {py_rate:.2f} s per simulated s "
          f"-> the sweep's simulations would take {scipy_sim_cpu / 3600:.1f} CPU-hours, "
          f"{scipy_sim_cpu / sim_cpu:.0f}x the compiled solver")


def _mode(args) -> str:
    mode = "fresh points" if args.fresh else "forward + backward continued branches"
    return f"current 0-50 A, {args.points} values, {mode}, {args.friction_model} friction"


def _children_cpu_s() -> float:
    """CPU seconds of the finished worker processes so far (a sweep's pool is joined when it returns)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _sweep(args, returns: int, method: str) -> tuple[float, list[dict], float]:
    """One bifurcation sweep from scratch: (wall time s, its records, its workers' CPU time s)."""
    shutil.rmtree(args.out, ignore_errors=True)
    values = tuple(float(v) for v in np.linspace(0.0, 50.0, args.points).round(10))
    options = LabelOptions(lyapunov_returns=returns, lyapunov_method=method)
    spec = SweepSpec(kind="bifurcation", preset="paper", axes=(("current", values),),
                     baseline=asdict(replace(baseline("current"), friction_model=args.friction_model)),
                     options=asdict(options), fresh=args.fresh, seed=0)
    t0, cpu0 = time.perf_counter(), _children_cpu_s()
    records = run(spec, args.out, workers=args.workers)
    return time.perf_counter() - t0, records, _children_cpu_s() - cpu0


def _compare_exponents(args) -> None:
    """The sweep without the exponent, with the twins and with the tangent; the ratios to the first."""
    label_run("paper", options=LabelOptions(section_points=100, lyapunov_returns=20))  # compiled and cached once,
    label_run("paper", options=LabelOptions(section_points=100, lyapunov_returns=20, lyapunov_method="twin"))
    runs = {"without": _sweep(args, 0, "tangent")}  # so no sweep's workers pay for numba
    for method in LYAPUNOV_METHODS:
        runs[method] = _sweep(args, args.lyapunov_returns, method)
    print(f"sweep: {_mode(args)}, {args.workers} workers, 2000 section points, {args.lyapunov_returns}-return "
          "exponent")
    print(f"  {'exponent':<9} {'points':>6} {'wall s':>8} {'ratio':>6} {'CPU s':>8} {'ratio':>6}  regimes")
    base, base_cpu = runs["without"][0], runs["without"][2]
    for name, (wall, records, cpu) in runs.items():
        counts = Counter(r["regime"] for r in records)
        print(f"  {name:<9} {len(records):>6} {wall:8.1f} {wall / base:6.2f} {cpu:8.1f} {cpu / base_cpu:6.2f}  "
              + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    print("  (CPU s: the workers' user + system time, less sensitive than the wall time to a loaded machine)")
    agree = sum(a["regime"] == b["regime"] for a, b in zip(_by_key(runs["twin"][1]), _by_key(runs["tangent"][1]),
                                                            strict=True))
    print(f"  twin and tangent give the same regime at {agree} of {len(runs['twin'][1])} points")


def _by_key(records: list[dict]) -> list[dict]:
    return sorted(records, key=lambda r: r["key"])


def _settled() -> np.ndarray:
    from sim.params import OperatingPoint
    from sim.simulate import simulate

    return simulate("paper", OperatingPoint(), duration_s=0.01, transient_s=0.5).states[-1]


if __name__ == "__main__":
    main()
