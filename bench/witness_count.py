"""Count the `uncertain` points of `epg compare-paper`'s five sweeps, and relabel them under both 0–1 test rules.

Reads the sweeps a `epg compare-paper --out OUT` run left under ``OUT/sweeps`` (each point's record and its
``section_points``: every planet's δ_sp and rate, which `sim.sweep.compute_point` stores) and labels every point
again from its stored points and exponent, with nothing simulated:

- **before**: the 0–1 test on the most loaded planet's δ_sp alone (the labeller until issue 21);
- **after**: the 0–1 test on every planet's δ_sp, K the largest (:func:`sim.regimes.witness_k`).

The simulation does not depend on the rule (a record is continued or not on its block verdict, which reads every
column; a branch carries its end state), so this is the rerun of the sweeps under each rule. Prints, per sweep, the
`uncertain` points by kind and the labels that change.

    python bench/witness_count.py OUT [--json rows.jsonl]
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np

from sim.labels import LabelOptions
from sim.regimes import LyapunovEstimate, RegimeResult, classify_sequence
from sim.sweep import load_records

#: "Clearly positive" exponent of the issue's count, per mesh cycle (the chaos rule's own threshold is 0.01).
LLE_CLEAR = 0.05
#: The chaos rule's K threshold.
K_CHAOS = 0.8

KINDS = ("lle>0.05, K<0.8", "0.01<lle<=0.05, K<0.8", "lle<=0.01, not a torus", "not stationary",
         "exponent not converged")


def kind(res: RegimeResult) -> str:
    """Why a point is `uncertain`, in the table's words."""
    if res.block_verdict in ("drift", "settling"):
        return "not stationary"
    if res.lle is None or not res.lle.converged:
        return "exponent not converged"
    if res.lle.value > LLE_CLEAR:
        return "lle>0.05, K<0.8"
    if res.lle.value > 0.01:
        return "0.01<lle<=0.05, K<0.8"
    return "lle<=0.01, not a torus"


def label(rec: dict, pts: np.ndarray, columns: tuple[int, ...], options: LabelOptions) -> RegimeResult:
    """A point's label from its stored section points and exponent (the labeller's final call)."""
    lle = None
    if options.lyapunov_returns and rec.get("lle") is not None:
        lle = LyapunovEstimate(rec["lle"], math.nan, math.nan, bool(rec["lle_converged"]), options.lyapunov_returns,
                               "return")
    return classify_sequence(pts[: options.section_points], tol=options.tolerance_bc, observable=columns, lle=lle,
                             seed=0, estimate_lle=False if lle is None else True)


def tag(res: RegimeResult) -> str:
    return f"periodic {res.period}" if res.regime == "periodic" else res.regime


def relabel(sweep_dir: Path) -> list[dict]:
    """Every point of one sweep, labelled before and after."""
    options = LabelOptions(**json.loads((sweep_dir / "sweep.json").read_text())["options"])
    rows = []
    for rec in load_records(sweep_dir):
        row = {"key": rec["key"], "stored": rec["regime"]}
        npz = sweep_dir / "points" / f"{rec['key']}.npz"
        if rec["regime"] == "failed" or not npz.exists():
            rows.append({**row, "before": "failed", "after": "failed"})
            continue
        with np.load(npz) as z:
            pts = z["section_points"]
        n = pts.shape[1] // 2
        planet = rec["observed_planet"] - 1
        before = label(rec, pts, (planet,), options)
        after = label(rec, pts, (planet, *(i for i in range(n) if i != planet)), options)
        row.update(before=tag(before), after=tag(after), lle=rec["lle"], lle_converged=rec["lle_converged"],
                   k_before=before.k_01, k_after=after.k_01, k_planet=after.k_01_observable + 1,
                   load_share=rec["load_share"], kind_before=kind(before) if before.regime == "uncertain" else None,
                   kind_after=kind(after) if after.regime == "uncertain" else None,
                   value=next(v for k, v in rec.items() if k not in ("key", "direction", "index") and
                              isinstance(v, (int, float)) and not isinstance(v, bool)),
                   direction=rec["direction"])
        rows.append(row)
    return rows


def table(sweeps: dict[str, list[dict]]) -> None:
    head = ("| sweep | points | failed | uncertain before | " + " | ".join(KINDS) +
            " | uncertain after | what changed |")
    print(head)
    print("|---|" + "---:|" * (4 + len(KINDS)) + "---|")
    total = Counter()
    for name, rows in sweeps.items():
        unc = Counter(r["kind_before"] for r in rows if r["before"] == "uncertain")
        changed = Counter(f"{r['before']} → {r['after']}" for r in rows if r["before"] != r["after"])
        c = Counter(points=len(rows), failed=sum(r["before"] == "failed" for r in rows),
                    before=sum(r["before"] == "uncertain" for r in rows),
                    after=sum(r["after"] == "uncertain" for r in rows), **{k: unc.get(k, 0) for k in KINDS})
        total += c
        total.update({f"changed {k}": v for k, v in changed.items()})
        print(f"| {name} | {c['points']} | {c['failed']} | {c['before']} | "
              + " | ".join(str(unc.get(k, 0)) for k in KINDS)
              + f" | {c['after']} | {', '.join(f'{k} {v}' for k, v in sorted(changed.items())) or '—'} |")
    changed = {k[8:]: v for k, v in total.items() if k.startswith("changed ")}
    print(f"| all | {total['points']} | {total['failed']} | {total['before']} | "
          + " | ".join(str(total[k]) for k in KINDS)
          + f" | {total['after']} | {', '.join(f'{k} {v}' for k, v in sorted(changed.items())) or '—'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path, help="the --out folder of an `epg compare-paper` run")
    ap.add_argument("--json", type=Path, help="write every point's row here (JSON lines)")
    args = ap.parse_args()
    sweeps = {d.name: relabel(d) for d in sorted((args.out / "sweeps").iterdir()) if (d / "sweep.json").exists()}
    stored_vs_before = [(n, r["key"], r["stored"], r["before"]) for n, rows in sweeps.items() for r in rows
                        if r["stored"].split()[0] != r["before"].split()[0]]
    table(sweeps)
    print(f"\nstored labels the 'before' relabelling does not reproduce: {len(stored_vs_before)}"
          + "".join(f"\n  {n} {k}: stored {s}, before {b}" for n, k, s, b in stored_vs_before))
    print("\nchanged points:")
    for name, rows in sweeps.items():
        for r in rows:
            if r["before"] != r["after"]:
                print(f"  {name} {r['direction']} {r['value']:g}: {r['before']} → {r['after']}  lle {r['lle']:+.3f}"
                      f" K {r['k_before']:.3f} → {r['k_after']:.3f} (planet {r['k_planet']}), load share "
                      + ", ".join(f"{s:.3f}" for s in r["load_share"]))
    if args.json:
        args.json.write_text("".join(json.dumps({"sweep": n, **r}) + "\n" for n, rows in sweeps.items() for r in rows))


if __name__ == "__main__":
    main()
