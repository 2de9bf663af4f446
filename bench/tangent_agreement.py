"""Sign agreement of the tangent and the twin section-map exponents across the paper's five sweeps.

Each point (fresh, from the steady state, the knob's baseline of ``sim.sweep.baseline``) is labelled with the
tangent riding on its labelling run (rtol 1e-8, its first ``--returns`` returns after the transient); the twin
exponent (rtol 1e-10, separation 1e-4) then starts from the same record's first section state for the same
returns, so both measure the same stretch of the same orbit. A point counts where the twin exponent is clear of
zero: |λ| > 3 × its convergence spread |λ_last half − λ|. Prints a markdown table and the disagreements.

    python bench/tangent_agreement.py [--points 13] [--workers 2] [--section-points 1000] [--returns 1000]
        [--json rows.jsonl]      # every finished point is appended there at once
    python bench/tangent_agreement.py --report rows.jsonl   # the tables from the points finished so far
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict

import numpy as np

from sim.labels import LabelOptions, label_run, section_map_lyapunov
from sim.sweep import KNOBS, baseline, with_knob


def _point(job: tuple[str, float, int, int]) -> dict:
    knob, value, section_points, returns = job
    op = with_knob(baseline(knob), knob, value)
    options = LabelOptions(section_points=section_points, lyapunov_returns=returns, lyapunov_method="tangent")
    row = {"knob": knob, "value": value}
    t0 = time.perf_counter()
    try:
        lr = label_run("paper", op, options=options)
    except (FloatingPointError, ValueError) as exc:
        return {**row, "failed": str(exc)}
    t1 = time.perf_counter()
    twin = section_map_lyapunov(lr.result.model, lr.result.section_states[0], returns)
    t2 = time.perf_counter()
    tan = lr.regime.lle
    return {**row, "regime": lr.regime.regime, "tangent": asdict(tan), "twin": asdict(twin),
            "label_s": t1 - t0, "twin_s": t2 - t1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=13, help="values per knob, evenly over the paper's range")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--section-points", type=int, default=1000)
    ap.add_argument("--returns", type=int, default=1000)
    ap.add_argument("--json", default=None, help="append every finished point's record here (JSON lines)")
    ap.add_argument("--report", default=None, help="only print the tables of the points in this JSON-lines file")
    args = ap.parse_args()
    if args.report:
        with open(args.report) as fh:
            rows = [json.loads(line) for line in fh if line.strip()]
        print(f"{len(rows)} points from {args.report}\n")
        _tables(rows)
        return
    grid = {knob: np.linspace(lo, hi, args.points).round(10) for knob, (_, _, (lo, hi)) in KNOBS.items()}
    jobs = [(knob, float(grid[knob][i]), args.section_points, args.returns) for i in range(args.points)
            for knob in KNOBS]  # knob by knob at each step of the grid: a partial run covers every sweep
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(args.workers) as pool:
        for done in as_completed([pool.submit(_point, job) for job in jobs]):
            rows.append(done.result())
            if args.json:
                with open(args.json, "a") as fh:
                    fh.write(json.dumps(rows[-1]) + "\n")
    wall = time.perf_counter() - t0
    print(f"{len(jobs)} fresh points ({args.points} per knob), {args.section_points} section points, "
          f"{args.returns} returns; wall {wall:.0f} s on {args.workers} workers\n")
    _tables(rows)


def _tables(rows: list[dict]) -> None:
    """The agreement table per sweep, then every point with both exponents."""
    print("| sweep | points | failed | twin clear of zero | signs agree | agreement |")
    print("|---|---:|---:|---:|---:|---:|")
    disagreements, total_clear, total_agree = [], 0, 0
    for knob in KNOBS:
        mine = [r for r in rows if r["knob"] == knob]
        ok = [r for r in mine if "failed" not in r]
        clear = [r for r in ok if abs(r["twin"]["value"]) > 3 * abs(r["twin"]["last_half"] - r["twin"]["value"])]
        agree = [r for r in clear if np.sign(r["twin"]["value"]) == np.sign(r["tangent"]["value"])]
        disagreements += [r for r in clear if r not in agree]
        total_clear, total_agree = total_clear + len(clear), total_agree + len(agree)
        share = f"{len(agree) / len(clear):.1%}" if clear else "-"
        print(f"| {knob} | {len(mine)} | {len(mine) - len(ok)} | {len(clear)} | {len(agree)} | {share} |")
    share = f"{total_agree / total_clear:.1%}" if total_clear else "-"
    print(f"| all | {len(rows)} | {sum('failed' in r for r in rows)} | {total_clear} | {total_agree} | {share} |")
    print("\n| sweep | value | label | twin λ (last half) | tangent λ (last half) |")
    print("|---|---:|---|---:|---:|")
    for r in sorted(rows, key=lambda r: (list(KNOBS).index(r["knob"]), r["value"])):
        if "failed" in r:
            print(f"| {r['knob']} | {r['value']:g} | failed: {r['failed'][:60]} | | |")
            continue
        mark = " **disagree**" if r in disagreements else ""
        print(f"| {r['knob']} | {r['value']:g} | {r['regime']}{mark} | {r['twin']['value']:+.4f} "
              f"({r['twin']['last_half']:+.4f}) | {r['tangent']['value']:+.4f} ({r['tangent']['last_half']:+.4f}) |")
    ok = [r for r in rows if "failed" not in r]
    print(f"\nwall per point (in its worker): labelling with the tangent "
          f"{np.mean([r['label_s'] for r in ok]):.1f} s, "
          f"twin exponent alone {np.mean([r['twin_s'] for r in ok]):.1f} s (means over {len(ok)} points)")


if __name__ == "__main__":
    main()
