"""Which witness is wrong where the exponent and the 0–1 test disagree (issue 21): K on every observable.

At each operating point given (default: the paper's baseline and three points the labeller calls `uncertain` with
a clearly positive exponent and a low K, and a clearly chaotic control) the point is labelled as a sweep labels it
(`label_run`, twin exponent, 2000 section points, 1000 returns: `epg compare-paper`'s options), then on the same
record:

- K of the 0–1 test (:func:`sim.regimes.zero_one_test`) on each planet's section deflection δ_sp and rate, on
  the section's sun, motor, planet-carrier-side (ring) and load speeds, on the plain sum Σ δ_sp and on the sum of
  the standardised deflections Σ (δ_sp − mean) / std;
- the tangent section-map exponent (:func:`sim.tangent.section_map_lyapunov_tangent`, rtol 1e-8) from the same
  section state the twins started from, beside the twins' (rtol 1e-10);
- with ``--figure``, each planet's Poincaré section (δ_sp against its rate) of the first point.

    python bench/witness_evidence.py [--figure docs/figures/witness-baseline-section.png] [--json rows.jsonl]
    python bench/witness_evidence.py --point voltage=450 --point current=8.333
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sim.labels import LabelOptions, label_run, section_points
from sim.regimes import zero_one_test
from sim.sweep import baseline, with_knob
from sim.tangent import section_map_lyapunov_tangent

#: The baseline and three of issue 21's disagreeing points (the compare-paper grid's values), and a chaotic control.
POINTS = (("current", 10.0), ("voltage", 450.0), ("temperature-rise", 33.333333333), ("current", 8.3333333333),
          ("wear", 40.0))


def evidence(knob: str, value: float, options: LabelOptions) -> tuple[dict, np.ndarray]:
    """One point's label and its K on every observable; also its section points (for the figure)."""
    op = with_knob(baseline(knob), knob, value)
    t0 = time.perf_counter()
    lr = label_run("paper", op, options=options)
    r, model = lr.result, lr.result.model
    t1 = time.perf_counter()
    tangent = section_map_lyapunov_tangent(model, r.section_states[-1], options.lyapunov_returns)
    t2 = time.perf_counter()
    pts = section_points(r)[: options.section_points]
    n = model.system.n_planets
    states = r.section_states[: len(pts)]
    ix = model.index
    observables = {f"delta_sp{i + 1}": pts[:, i] for i in range(n)}
    observables |= {f"rate_sp{i + 1}": pts[:, n + i] for i in range(n)}
    observables |= {"w_sun": states[:, ix.w_sun], "w_motor": states[:, ix.w_motor], "w_ring": states[:, ix.w_ring],
                    "w_load": states[:, ix.w_load], "sum_delta_sp": pts[:, :n].sum(axis=1)}
    d = pts[:, :n]
    std = d.std(axis=0)
    observables["sum_standardised_delta_sp"] = ((d - d.mean(axis=0)) / np.where(std > 0, std, 1.0)).sum(axis=1)
    k = {name: round(zero_one_test(phi, tol=options.tolerance_bc if name.startswith("delta") else 0.0)[0], 4)
         for name, phi in observables.items()}
    reg = lr.regime
    row = {"knob": knob, "value": value, "regime": reg.regime, "period": reg.period,
           "observed_planet": lr.observed_planet + 1, "load_share": [round(float(s), 4) for s in r.load_share],
           "lle_twin": reg.lle.value if reg.lle else None, "lle_twin_last_half": reg.lle.last_half if reg.lle else None,
           "lle_tangent": tangent.value, "lle_tangent_last_half": tangent.last_half, "k_labeller": reg.k_01,
           "k": k, "extent_delta_sp": [round(float(np.ptp(d[:, i])), 4) for i in range(n)],
           "wall_label_s": round(t1 - t0, 1), "wall_tangent_s": round(t2 - t1, 1)}
    return row, pts


def figure(pts: np.ndarray, n: int, title: str, path: str) -> None:
    """Each planet's section points, δ_sp / b_c against its rate / (b_c ω_mesh)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 3.2), constrained_layout=True)
    for i, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(pts[:, i], pts[:, n + i], ".", ms=1.5, color="k")
        ax.set_title(f"planet {i + 1}", fontsize=9)
        ax.set_xlabel("δ_sp / b_c")
        if i == 0:
            ax.set_ylabel("δ̇_sp / (b_c ω_mesh)")
    fig.suptitle(title, fontsize=9)
    fig.savefig(path, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--point", action="append", default=[], help="KNOB=VALUE (repeatable; default: POINTS)")
    ap.add_argument("--section-points", type=int, default=2000)
    ap.add_argument("--returns", type=int, default=1000)
    ap.add_argument("--figure", help="PNG of the first point's Poincaré sections")
    ap.add_argument("--json", help="append each point's row to this JSON-lines file")
    args = ap.parse_args()
    points = [(p.split("=")[0], float(p.split("=")[1])) for p in args.point] or list(POINTS)
    options = LabelOptions(section_points=args.section_points, lyapunov_returns=args.returns)
    for j, (knob, value) in enumerate(points):
        row, pts = evidence(knob, value, options)
        print(json.dumps(row), flush=True)
        if args.json:
            with open(args.json, "a") as f:
                f.write(json.dumps(row) + "\n")
        if j == 0 and args.figure:
            figure(pts, len(row["load_share"]), f"{knob} {value:g}: {row['regime']}, twin λ {row['lle_twin']:+.3f}, "
                   f"load share {', '.join(f'{s:.3f}' for s in row['load_share'])}", args.figure)


if __name__ == "__main__":
    main()
