"""Class shares of a dataset's points, design round by design round (README, `epg dataset`: the refinement).

Run: python3 bench/dataset_shares.py DATASET_DIR [DATASET_DIR ...]  (plain printed counts, no assertions).
Read from the manifest (``sim.dataset.open_dataset``; one row per window, so one row per point is kept): the
points of each class in the base design (``design_round`` 0: the hypercube or grid) and in each refinement
round, the periodic points by period, and the share of each class in the base design — the figure a plain
hypercube of that size gives without refinement.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from sim.dataset import TRAINABLE, open_dataset

#: Column order of the table: the trainable classes, then the points that are left out of training.
CLASSES = (*TRAINABLE, "uncertain", "failed")


def shares(path: Path) -> str:
    """The dataset's point counts per class and design round, as printed text."""
    ds = open_dataset(path)
    points = ds.manifest.drop_duplicates("point_id")
    config = ds.config
    refinement = config.get("refinement", {})
    lines = [f"{path}: {len(points)} points ({config['sampler']} of {config['points']}, --min-class-points "
             f"{refinement.get('min_class_points', 0)}), {len(ds.manifest)} manifest rows, "
             f"{int(ds.trainable.sum())} trainable windows"]
    unexpected = sorted(set(points["regime"]) - set(CLASSES))
    table = pd.crosstab(points["design_round"], points["regime"]).reindex(columns=[*CLASSES, *unexpected],
                                                                         fill_value=0)
    table["points"] = table.sum(axis=1)
    table.loc["all"] = table.sum()
    table.index = [_round_name(r) for r in table.index]
    lines.append(table.to_string())
    periodic = points[points["regime"] == "periodic"]
    if len(periodic):
        by_period = periodic.groupby(["design_round", "period"], dropna=False).size().unstack(fill_value=0)
        by_period.loc["all"] = by_period.sum()
        by_period.index = [_round_name(r) for r in by_period.index]
        lines.append("periodic points by period n:\n" + by_period.to_string())
    base = table.loc[_round_name(0)]
    n = base["points"]
    lines.append("base design: " + ", ".join(f"{c} {base[c]} of {n} ({100 * base[c] / n:.1f} %)"
                                              for c in table.columns[:-1]))
    return "\n".join(lines)


def _round_name(design_round: int | str) -> str:
    return {0: "base (round 0)", "all": "all"}.get(design_round, f"refinement {design_round}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", type=Path, metavar="DATASET_DIR")
    print("\n\n".join(shares(p) for p in parser.parse_args().datasets))
