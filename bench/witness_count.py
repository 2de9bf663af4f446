"""Count the `uncertain` points of `epg compare-paper`'s five sweeps, and relabel them under both 0–1 test rules.

Reads the sweeps a `epg compare-paper --out OUT` run left under ``OUT/sweeps`` (each point's record and its
``section_points``: every planet's δ_sp and rate, which `sim.sweep.compute_point` stores) and labels every point
again from its stored points and exponent, with nothing simulated:

- **before**: the 0–1 test on the most loaded planet's δ_sp alone (the labeller until issue 21);
- **after**: the 0–1 test on every planet's δ_sp and rate (:func:`sim.labels.k_columns`), K the largest
  (:func:`sim.regimes.witness_k`).

The simulation does not depend on the rule (a record is continued or not on its block verdict, which reads every
column; a branch carries its end state), so this is the rerun of the sweeps under each rule. Prints, per sweep, the
`uncertain` points by kind and the labels that change.

With ``--dataset`` OUT is an `epg dataset` folder, whose points keep no section points: the points whose label the
rule can change (uncertain, quasi-periodic, and chaotic without a converged exponent: :func:`can_change`) are
labelled again by `label_run` (the same preset, operating point, options and seed, so the same run), the others
keep their stored label.

    python bench/witness_count.py OUT [--json rows.jsonl]
    python bench/witness_count.py OUT --rows rows.jsonl     # the tables again from a run's rows
    python bench/witness_count.py --dataset DATASET [--workers 2] [--json rows.jsonl]
"""

from __future__ import annotations

import argparse
import json
import math
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from sim.labels import LabelOptions, column_name, k_columns, label_run, section_points
from sim.paper import judge_all, score
from sim.params import OperatingPoint
from sim.regimes import LyapunovEstimate, RegimeResult, classify_sequence
from sim.sweep import load_records

#: "Clearly positive" exponent of the issue's count, per mesh cycle (the chaos rule's own threshold is 0.01).
LLE_CLEAR = 0.05
#: The chaos rule's K threshold.
K_CHAOS = 0.8

KINDS = ("lle>0.05, K<0.8", "0.01<lle<=0.05, K<0.8", "lle<=0.01, not a torus", "not stationary",
         "exponent not converged")


def kind(block_verdict: str, lle: float | None, converged: bool | None) -> str:
    """Why a point is `uncertain`, in the table's words."""
    if block_verdict in ("drift", "settling"):
        return "not stationary"
    if lle is None or not converged:
        return "exponent not converged"
    if lle > LLE_CLEAR:
        return "lle>0.05, K<0.8"
    if lle > 0.01:
        return "0.01<lle<=0.05, K<0.8"
    return "lle<=0.01, not a torus"


def kind_of(res: RegimeResult) -> str | None:
    if res.regime != "uncertain":
        return None
    return kind(res.block_verdict, res.lle.value if res.lle else None, res.lle.converged if res.lle else None)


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


def relabel(sweep_dir: Path, workers: int) -> list[dict]:
    """Every point of one sweep, labelled before and after."""
    options = LabelOptions(**json.loads((sweep_dir / "sweep.json").read_text())["options"])
    records = load_records(sweep_dir)
    with ProcessPoolExecutor(workers) as pool:
        return list(pool.map(_relabel_stored, records, [sweep_dir] * len(records), [options] * len(records)))


def _relabel_stored(rec: dict, sweep_dir: Path, options: LabelOptions) -> dict:
    """One sweep point labelled again from its stored section points, under both rules."""
    row = {"key": rec["key"], "stored": tag_record(rec)}
    npz = sweep_dir / "points" / f"{rec['key']}.npz"
    if rec["regime"] == "failed" or not npz.exists():
        return {**row, "before": "failed", "after": "failed"}
    with np.load(npz) as z:
        pts = z["section_points"]
    n = pts.shape[1] // 2
    planet = rec["observed_planet"] - 1
    before = label(rec, pts, (planet,), options)
    after = label(rec, pts, k_columns(planet, n), options)
    row.update(before=tag(before), after=tag(after), lle=rec["lle"], lle_converged=rec["lle_converged"],
               k_before=before.k_01, k_after=after.k_01, k_column=column_name(after.k_01_observable, n),
               load_share=rec["load_share"], kind_before=kind_of(before), kind_after=kind_of(after),
               value=next(v for k, v in rec.items() if k not in ("key", "direction", "index") and
                          isinstance(v, (int, float)) and not isinstance(v, bool)),
               direction=rec["direction"])
    return row


def _relabel_point(rec: dict, options: LabelOptions) -> dict:
    """A dataset point labelled again (the same run: preset, operating point, seed), under both rules."""
    lr = label_run("paper", OperatingPoint(**rec["operating_point"]), options=options, seed=rec["sim_seed"])
    pts = section_points(lr.result)[: options.section_points]
    planet = lr.observed_planet
    before = classify_sequence(pts, tol=options.tolerance_bc, observable=planet, lle=lr.regime.lle,
                               estimate_lle=lr.regime.lle is not None)
    after = lr.regime
    return {"key": rec["point_id"], "stored": tag_record(rec), "before": tag(before), "after": tag(after),
            "lle": rec["lle"], "k_stored": rec["k_01"], "k_before": before.k_01, "k_after": after.k_01,
            "k_column": column_name(after.k_01_observable, lr.result.model.system.n_planets),
            "load_share": rec["load_share"], "kind_before": kind_of(before),
            "kind_after": kind_of(after), "value": rec["point_index"], "direction": "point"}


def tag_record(rec: dict) -> str:
    return f"periodic {rec['period']}" if rec["regime"] == "periodic" else rec["regime"]


def can_change(rec: dict) -> bool:
    """Whether the largest K over the planets can change a stored label: periodic and not-stationary labels come
    before K, and a chaotic label with a converged exponent only needs K above 0.8, which the largest K keeps."""
    if rec["regime"] in ("uncertain", "quasi_periodic"):
        return True
    return rec["regime"] == "chaotic" and not rec.get("lle_converged")


def relabel_dataset(out: Path, workers: int) -> list[dict]:
    """Every point of a dataset: the stored label for the ones no rule change can move, the others run again."""
    options = LabelOptions(**json.loads((out / "dataset.json").read_text())["config"]["label_options"])
    records = [json.loads(p.read_text()) for p in sorted((out / "points").glob("*.json"))]
    rows = []
    for rec in records:
        if not can_change(rec):
            stored = tag_record(rec)
            rows.append({"key": rec["point_id"], "stored": stored, "before": stored, "after": stored,
                         "kind_before": None if rec["regime"] != "uncertain" else
                         kind(rec["block_verdict"], rec["lle"], rec["lle_converged"])})
    todo = [r for r in records if can_change(r)]
    print(f"{len(records)} points, {len(todo)} of them labelled again ({workers} workers)", flush=True)
    with ProcessPoolExecutor(workers) as pool:
        rows += list(pool.map(_relabel_point, todo, [options] * len(todo)))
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


def paper_verdicts(out: Path, sweeps: dict[str, list[dict]]) -> None:
    """`epg compare-paper`'s claim verdicts on the same points under each rule (sim.paper's judge)."""
    for rule in ("before", "after"):
        records = {}
        for name, rows in sweeps.items():
            by_key = {r["key"]: r for r in rows}
            records[name] = []
            for rec in load_records(out / "sweeps" / name):
                regime, *period = by_key[rec["key"]][rule].split()
                records[name].append({**rec, "regime": regime, "period": int(period[0]) if period else None})
        verdicts = judge_all(records)
        print(f"\ncompare-paper verdicts, {rule}: {score([v for _, v in verdicts])}")
        for claim, v in verdicts:
            print(f"  {claim.knob}: {claim.text}: {v.verdict}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path, help="the --out folder of an `epg compare-paper` run (or, with --dataset, "
                    "of an `epg dataset` run)")
    ap.add_argument("--dataset", action="store_true", help="OUT is a dataset: run again the points whose label the "
                    "rule can change")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, help="write every point's row here (JSON lines)")
    ap.add_argument("--rows", type=Path, help="read the rows a run wrote with --json instead of labelling again")
    args = ap.parse_args()
    if args.rows:
        sweeps = {}
        for line in args.rows.read_text().splitlines():
            row = json.loads(line)
            sweeps.setdefault(row.pop("sweep"), []).append(row)
    elif args.dataset:
        sweeps = {"dataset": relabel_dataset(args.out, args.workers)}
    else:
        sweeps = {d.name: relabel(d, args.workers) for d in sorted((args.out / "sweeps").iterdir())
                  if (d / "sweep.json").exists()}
    table(sweeps)
    if not args.dataset:
        paper_verdicts(args.out, sweeps)
    for rule in ("before", "after"):  # the run's own labels are one rule's: which one it ran under
        differ = [(n, r["key"], r["stored"], r[rule]) for n, rows in sweeps.items() for r in rows
                  if r["stored"] != r[rule]]
        print(f"\nstored labels that differ from the '{rule}' relabelling: {len(differ)}"
              + "".join(f"\n  {n} {k}: stored {s}, {rule} {b}" for n, k, s, b in differ[:12])
              + ("\n  ..." if len(differ) > 12 else ""))
    print("\nchanged points:")
    for name, rows in sweeps.items():
        for r in rows:
            if r["before"] != r["after"]:
                lle = "none" if r["lle"] is None else f"{r['lle']:+.3f}"
                print(f"  {name} {r['direction']} {r['value']:g}: {r['before']} ({r['kind_before']}) → {r['after']}"
                      f"  lle {lle}"
                      f" K {r['k_before']:.3f} → {r['k_after']:.3f} ({r['k_column']}), load share "
                      + ", ".join(f"{s:.3f}" for s in r["load_share"]))
    if args.json:
        args.json.write_text("".join(json.dumps({"sweep": n, **r}) + "\n" for n, rows in sweeps.items() for r in rows))


if __name__ == "__main__":
    main()
