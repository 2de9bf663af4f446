"""Accuracy of the compiled solver against a tight scipy DOP853 reference, with and without tooth friction.

On a periodic point of the `paper` preset without impacts (30 A, ε 0.1, e 0.05 b_c), integrates 0.1 s from a
settled state at several rtol with the production step cap (T_mesh/40) and prints the largest error of the
sun–planet deflection relative to its range, with accepted and rejected steps. Friction's smoothed sign at the
pitch point is the kink the controller meets by rejecting steps.

    python bench/bench_accuracy.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from sim import model as M
from sim.integrate import solve
from sim.params import OperatingPoint
from sim.simulate import build, integrate_gear, tolerances

POINT = OperatingPoint(current_a=30.0, error_amplitude=0.05, stiffness_variation=0.1)


def deflection(ys, p):
    return M.diagnostic_blocks(M.diagnostics(ys, p), p.n_planets)["deflection_sp_m"][:, 0]


def main() -> None:
    print(f"{'friction':>8s} {'rtol':>7s} {'max error / range':>18s} {'accepted':>9s} {'rejected':>9s}")
    for mu in (0.05, 0.0):
        model = build("paper", replace(POINT, friction_coefficient=mu))
        p, h_max = model.system, model.mesh_period_s / 40
        r, a = tolerances(model, 1e-9)
        y0 = solve(integrate_gear, model.y0, 0.0, 0.3, p, rtol=r, atol=a, h_max=h_max, sample_dt=0.3).y_end
        t = np.linspace(0.0, 0.1, 2001)
        out = np.empty_like(y0)

        def f(_t, y, p=p, out=out):
            M.rhs(_t, y, p, out)
            return out.copy()

        _, a_ref = tolerances(model, 1e-12)
        ref = deflection(solve_ivp(f, (0, 0.1), y0, method="DOP853", rtol=1e-12, atol=a_ref, t_eval=t,
                                   max_step=h_max).y.T, p)
        for rtol in (1e-6, 1e-7, 1e-8):
            rr, aa = tolerances(model, rtol)
            tr = solve(integrate_gear, y0, 0.0, 0.1, p, rtol=rr, atol=aa, h_max=h_max, sample_dt=0.1 / 2000)
            err = np.max(np.abs(deflection(tr.y, p) - ref)) / np.ptp(ref)
            print(f"{mu:8.2f} {rtol:7.0e} {err:18.2e} {tr.n_accepted:9d} {tr.n_rejected:9d}")


if __name__ == "__main__":
    main()
