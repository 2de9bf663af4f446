"""Solver benchmark: the compiled Dormand–Prince against scipy's RK45 on the same model and tolerances.

Three ways through the same right-hand side (``sim.model.rhs`` — one definition):
  1. the compiled solver (numba) — what ``epg simulate`` uses;
  2. scipy ``solve_ivp(method="RK45")`` calling the compiled right-hand side;
  3. scipy ``solve_ivp(method="RK45")`` calling the plain-Python right-hand side, run in a child process with
     ``NUMBA_DISABLE_JIT=1`` so that every function of the model is the plain-Python one.
All three use the same per-component tolerances and the same largest step (T_mesh/40), on the default preset
and operating point, from the same state after a settled transient. JIT time is excluded (a warm-up run first).
Costs are per simulated second, so spans may differ; the ratios are printed side by side.

    python bench/bench_solver.py [--span 1.0] [--scipy-span 0.05] [--python-span 0.01]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

from sim.integrate import solve
from sim.model import rhs
from sim.params import OperatingPoint
from sim.simulate import build, integrate_gear, tolerances


def _setup(rtol: float):
    model = build("paper", OperatingPoint())
    r, a = tolerances(model, rtol)
    h_max = model.mesh_period_s / 40
    return model, r, a, h_max


def scipy_run(span: float, rtol: float, y_start: np.ndarray) -> dict:
    model, r, a, h_max = _setup(rtol)
    p = model.system
    out = np.empty_like(model.y0)
    calls = 0

    def f(t, y):
        nonlocal calls
        calls += 1
        rhs(t, y, p, out)
        return out.copy()

    f(0.0, y_start)  # warm-up (compiles the standalone RHS when JIT is on)
    calls = 0
    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, span), y_start, method="RK45", rtol=rtol, atol=a, max_step=h_max)
    wall = time.perf_counter() - t0
    steps = sol.t.size - 1
    return {"span_s": span, "wall_s": wall, "steps": steps, "rhs": calls, "ok": bool(sol.success)}


def compiled_run(span: float, rtol: float, y_start: np.ndarray) -> dict:
    model, r, a, h_max = _setup(rtol)
    kw = dict(rtol=r, atol=a, h_max=h_max, sample_dt=1 / 20000)
    solve(integrate_gear, y_start, 0.0, 0.01, model.system, **kw)  # warm-up / JIT
    t0 = time.perf_counter()
    tr = solve(integrate_gear, y_start, 0.0, span, model.system, **kw)
    wall = time.perf_counter() - t0
    return {"span_s": span, "wall_s": wall, "steps": tr.n_accepted, "rhs": tr.n_rhs, "ok": tr.ok}


def settled_state(rtol: float) -> np.ndarray:
    model, r, a, h_max = _setup(rtol)
    return solve(integrate_gear, model.y0, 0.0, 0.5, model.system, rtol=r, atol=a, h_max=h_max, sample_dt=0.5).y_end


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--span", type=float, default=1.0, help="simulated seconds for the compiled solver")
    ap.add_argument("--scipy-span", type=float, default=0.05, help="simulated seconds, scipy + compiled RHS")
    ap.add_argument("--python-span", type=float, default=0.01, help="simulated seconds, scipy + plain-Python RHS")
    ap.add_argument("--rtol", type=float, default=1e-6)
    ap.add_argument("--child-python", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child_python:
        y = np.array(json.loads(sys.stdin.read()))
        print(json.dumps(scipy_run(args.python_span, args.rtol, y)))
        return
    y = settled_state(args.rtol)
    rows = {"compiled DOPRI5 (numba)": compiled_run(args.span, args.rtol, y),
            "scipy RK45 + compiled RHS": scipy_run(args.scipy_span, args.rtol, y)}
    env = {**os.environ, "NUMBA_DISABLE_JIT": "1"}
    child = subprocess.run([sys.executable, __file__, "--child-python", "--python-span", str(args.python_span),
                            "--rtol", str(args.rtol)], input=json.dumps(y.tolist()), capture_output=True, text=True,
                           env=env, check=True)
    rows["scipy RK45 + plain-Python RHS"] = json.loads(child.stdout)
    base = rows["compiled DOPRI5 (numba)"]
    per_s = base["wall_s"] / base["span_s"]
    print(f"model: paper preset, default operating point, 4 planets, constant mu; rtol {args.rtol:g}, "
          f"max step T_mesh/40; JIT excluded")
    print(f"{'solver':32s} {'span s':>7s} {'wall s':>8s} {'wall/sim-s':>11s} {'steps':>8s} {'us/step':>8s} "
          f"{'RHS/s':>10s} {'slower x':>9s}")
    for name, r in rows.items():
        w = r["wall_s"] / r["span_s"]
        print(f"{name:32s} {r['span_s']:7.3f} {r['wall_s']:8.3f} {w:11.4f} {r['steps']:8d} "
              f"{1e6 * r['wall_s'] / r['steps']:8.2f} {r['rhs'] / r['wall_s']:10.3g} {w / per_s:9.1f}")


if __name__ == "__main__":
    main()
