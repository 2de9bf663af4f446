"""The shipped atlas's `uncertain` points labelled again, under the 0–1 test's old observable and the new one.

Each of them is run again as the atlas ran it (`monitor.atlas.sweep_spec`'s task: from the steady state, the
atlas's label options, seed 0); "before" is the most loaded planet's K alone, "after" the labeller's own label
(K the largest over every section column, `sim.labels.k_columns`). One JSON line per point.

    python bench/witness_atlas.py [--workers 2]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor

import pandas as pd

from monitor.atlas import ATLAS_KNOBS, DEFAULT_OPTIONS, sweep_spec
from monitor.models import DEFAULT_ATLAS
from sim.labels import column_name, label_run, section_points
from sim.regimes import classify_sequence
from sim.sweep import check_knob


def one(task) -> dict:
    lr = label_run(task.preset, task.op, options=DEFAULT_OPTIONS, seed=task.seed)
    pts = section_points(lr.result)[: DEFAULT_OPTIONS.section_points]
    before = classify_sequence(pts, tol=DEFAULT_OPTIONS.tolerance_bc, observable=lr.observed_planet,
                               lle=lr.regime.lle)
    return {**task.coords, "before": before.regime, "after": lr.regime.regime, "lle": lr.regime.lle.value,
            "converged": lr.regime.lle.converged, "k_before": before.k_01, "k_after": lr.regime.k_01,
            "k_column": column_name(lr.regime.k_01_observable, lr.result.model.system.n_planets),
            "load_share": [round(float(s), 3) for s in lr.result.load_share]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    table = pd.read_parquet(DEFAULT_ATLAS)
    fields = [check_knob(k) for k in ATLAS_KNOBS]
    axes = {k: tuple(sorted(table[f].unique())) for k, f in zip(ATLAS_KNOBS, fields, strict=True)}
    want = {tuple(row) for row in table.loc[table["regime"] == "uncertain", fields].itertuples(index=False)}
    todo = [t for t in sweep_spec("paper", axes, DEFAULT_OPTIONS).tasks()["map"]
            if tuple(getattr(t.op, f) for f in fields) in want]
    print(f"{len(table)} atlas points; {len(todo)} uncertain labelled again", flush=True)
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(one, todo):
            print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
