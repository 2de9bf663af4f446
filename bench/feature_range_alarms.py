"""How often the training-range check (monitor.feature_ranges) fires: on the model's own training windows (in
sample: by construction each feature is beyond its 0.5–99.5 % range in ~1 % of them, so windows with one or more
features beyond are the check's floor of false alarms) against windows the model has not seen at a noise level it
was not trained on (the clean windows with the sensor model's noise at 40 dB: over the quality gate's limit, under
the training's 50 dB). Prints, for each, the share of windows with at least 1, 2, 3, 5 features beyond, and the share
of operating points all of whose windows have one beyond (what the findings' settled-windows rule sees).

    python3 bench/feature_range_alarms.py --dataset DIR --model monitor/models/default.skops
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from monitor.classifier import feature_step
from monitor.feature_ranges import outside
from monitor.serving import load_served
from monitor.training import labelled_from_dataset, training_feature_ranges, training_features

COUNTS = (1, 2, 3, 5)


def shares(name: str, points: np.ndarray, beyond: np.ndarray, usable: np.ndarray) -> None:
    n = int(usable.sum())
    cells = "  ".join(f">= {k}: {np.mean(beyond[usable] >= k):6.1%}" for k in COUNTS)
    pts = np.unique(points[usable])
    every = np.mean([np.all(beyond[usable & (points == p)] >= 1) for p in pts])
    print(f"{name:34s} {n:5d} windows  {cells}  points with every window beyond: {every:6.1%} of {len(pts)}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dataset", type=Path, required=True)
    p.add_argument("--model", type=Path, default=Path("monitor/models/default.skops"))
    args = p.parse_args()
    served = load_served(args.model)
    t0 = time.perf_counter()
    data = labelled_from_dataset(args.dataset)
    full, x = training_features(served.model, data)
    ranges = training_feature_ranges(served.model, x)
    names = [str(n) for n in feature_step(served.model).get_feature_names_out()]

    def counts(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        usable = ~np.all(np.isnan(rows), axis=1)
        beyond = np.array([len(outside({k: (None if np.isnan(v) else float(v)) for k, v in zip(names, r,
                                                                                              strict=True)}, ranges))
                           for r in rows])
        return beyond, usable

    beyond, usable = counts(x)
    shares("training windows (in sample)", full.points, beyond, usable)
    noisy, xn = training_features(served.model, data, snr_levels=(40.0,), noise_draws=1, seed=1)
    beyond, usable = counts(xn)
    shares("the clean windows at 40 dB (unseen)", noisy.points, beyond, usable)
    print(f"({time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
