"""The section-map exponent against the twins' separation and tolerance (README, "How runs are labelled").

Run: python3 bench/lyapunov_separation.py [--returns N]  (plain printed figures, no assertions; ~2 min of one
core's CPU at the labeller's 2000 returns). Two points of the ``paper`` preset, each brought onto its attractor
by the labeller itself (``sim.labels.label_run`` at its own lengths, rtol 1e-8, no exponent): a stable period-2
(ζ 0.15, wear 15 µm, the point of ``LabelOptions``' docstring) and a chaotic one (20 A, the other knobs at
their defaults). From the same section state, ``sim.labels.section_map_lyapunov`` (seed 0, as the labeller)
is run at every separation × twin rtol of the grid; the table gives the exponent per mesh cycle, whether it
converged (last half within 20 % or 1e-3 of the whole), its wall time and its CPU time (which a shared, loaded
machine does not inflate; the solver runs on one thread). A period-2 orbit must read negative: a positive
figure there is the solver's noise at the dead-zone kinks, not the dynamics.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

from sim.labels import LABEL_SOLVER, LabelOptions, label_run, section_map_lyapunov  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402

POINTS = {
    "period-2 (ζ 0.15, wear 15 µm)": OperatingPoint(damping_ratio=0.15, wear_um=15.0),
    "chaotic (20 A)": OperatingPoint(current_a=20.0),
}
SEPARATIONS = (1e-6, 1e-5, 1e-4, 1e-3)
TWIN_RTOLS = (1e-8, 1e-10)


def main(returns: int) -> None:
    labeller = LabelOptions()
    print(f"section-map exponent per mesh cycle, {returns} returns per estimate (the labeller's own: "
          f"{labeller.lyapunov_returns}; its setting: separation {labeller.perturbation:g}, twin rtol "
          f"{labeller.lyapunov_rtol:g}); start states from label_run at rtol {LABEL_SOLVER.rtol:g}, "
          f"{labeller.section_points} section points")
    total, cpu = time.perf_counter(), time.process_time()
    for name, op in POINTS.items():
        t0, c0 = time.perf_counter(), time.process_time()
        run = label_run("paper", op, options=LabelOptions(lyapunov_returns=0))
        regime = run.regime
        period = f", period {regime.period}" if regime.period else ""
        print(f"\n{name}: labelled {regime.regime}{period} without the exponent "
              f"(wall {time.perf_counter() - t0:.1f} s, CPU {time.process_time() - c0:.1f} s)")
        print("  separation twin rtol  exponent converged  wall s   CPU s")
        state = run.result.section_states[-1]
        for rtol in TWIN_RTOLS:
            for separation in SEPARATIONS:
                t0, c0 = time.perf_counter(), time.process_time()
                lle = section_map_lyapunov(run.result.model, state, returns, perturbation=separation, rtol=rtol,
                                           max_step_per_mesh=LABEL_SOLVER.max_step_per_mesh)
                print(f"  {separation:10.0e} {rtol:9.0e} {lle.value:+9.4f} {str(lle.converged):>9s} "
                      f"{time.perf_counter() - t0:7.2f} {time.process_time() - c0:7.2f}")
    print(f"\ntotal: wall {time.perf_counter() - total:.0f} s, CPU {time.process_time() - cpu:.0f} s")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--returns", type=int, default=LabelOptions().lyapunov_returns,
                        help="section returns per estimate (default: the labeller's)")
    main(parser.parse_args().returns)
