"""The section-map exponent on a periodic orbit against its exact answer (printed, no assertions): the period-2 test
point (ζ 0.15, wear 15 µm) refined by Newton's method, the Floquet multipliers of its 2-return map by central
differences at a fixed step (:func:`sim.tangent.section_map_multipliers`), and the tangent (rtol 1e-8) and twin
(rtol 1e-10) estimates over 300, 1000 and 2000 returns from the orbit, beside the exact ln|μ₁| / 2.

Run: python bench/tangent_floquet.py
"""

from __future__ import annotations

import time

import numpy as np

from sim.labels import LabelOptions, label_run, section_map_lyapunov
from sim.params import OperatingPoint
from sim.tangent import section_map_lyapunov_tangent, section_map_multipliers


def main() -> None:
    t0 = time.perf_counter()
    lr = label_run("paper", OperatingPoint(damping_ratio=0.15, wear_um=15.0),
                   options=LabelOptions(section_points=200, lyapunov_returns=0))
    model = lr.result.model
    mu, y = section_map_multipliers(model, lr.result.section_states[-1], 2)
    exact = float(np.log(np.abs(mu[0])) / 2)
    print(f"label {lr.regime.regime} (period {lr.regime.period}); 2-return map multipliers (largest modulus first):")
    print("  " + ", ".join(f"{m.real:+.4f}{m.imag:+.4f}i (|μ| {abs(m):.4f})" for m in mu[:6]))
    print(f"exact leading exponent ln|μ₁| / 2 = {exact:+.5f} per mesh cycle "
          f"(next: {float(np.log(np.abs(mu[2])) / 2):+.5f})")
    print("returns | tangent (last half) | error | twins (last half) | error")
    for n in (300, 1000, 2000):
        t = section_map_lyapunov_tangent(model, y, n)
        w = section_map_lyapunov(model, y, n)
        print(f"{n} | {t.value:+.5f} ({t.last_half:+.5f}) | {t.value - exact:+.5f} | {w.value:+.5f} "
              f"({w.last_half:+.5f}) | {w.value - exact:+.5f}")
    print(f"{time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
