"""Two datasets' labels point by point (printed, no assertions): class counts side by side and every operating
point whose regime moved, with both exponents and 0–1 K, matched by the knobs' values (not by point id: the id
hashes the labeller's settings, which is what changes).

Run: python bench/dataset_diff.py BEFORE_DIR AFTER_DIR
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import pandas as pd

from sim.dataset import open_dataset
from sim.params import KNOBS

FIELDS = [field for field, *_ in KNOBS.values()]


def points(folder: Path) -> pd.DataFrame:
    """One row a point (its first window's labels), keyed by the rounded knob values."""
    m = open_dataset(folder).manifest.drop_duplicates("point_id")
    m["key"] = [" | ".join(f"{v:g}" for v in row) for row in zip(*(m[k].round(9) for k in FIELDS), strict=True)]
    return m.set_index("key")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before", type=Path)
    ap.add_argument("after", type=Path)
    args = ap.parse_args()
    a, b = points(args.before), points(args.after)
    ca, cb = Counter(a["regime"]), Counter(b["regime"])
    print("regime | before | after | change")
    for r in sorted(set(ca) | set(cb)):
        print(f"{r} | {ca[r]} | {cb[r]} | {cb[r] - ca[r]:+d}")
    both = a.index.intersection(b.index)
    only_a, only_b = a.loc[a.index.difference(b.index)], b.loc[b.index.difference(a.index)]
    print(f"points: before {len(a)}, after {len(b)}, the same knobs in both {len(both)}; only before "
          f"{len(only_a)} ({_counts(only_a)}), only after {len(only_b)} ({_counts(only_b)}) — refinement rounds "
          "seeded by labels that moved")
    moved = [k for k in both if a.at[k, "regime"] != b.at[k, "regime"]]
    print(f"labels moved at {len(moved)} of {len(both)} common points:")
    print("current A | voltage V | temperature rise °C | wear µm | ζ | before (λ, K) | after (λ, K)")
    for k in moved:
        x, y = a.loc[k], b.loc[k]
        print(f"{k} | {x['regime']} ({x['lle']:+.4f}, {x['k_01']:.2f}) | "
              f"{y['regime']} ({y['lle']:+.4f}, {y['k_01']:.2f})")


def _counts(frame: pd.DataFrame) -> str:
    return ", ".join(f"{r} {n}" for r, n in sorted(Counter(frame["regime"]).items())) or "none"


if __name__ == "__main__":
    main()
