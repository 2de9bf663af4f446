"""The trees of the model as flat compiled arrays (``monitor.forest``) against LightGBM's own prediction paths.

Run: python3 bench/bench_forest.py [MODEL.skops]  (plain printed figures, no assertions; the shipped model
``monitor.models.DEFAULT_MODEL`` by default). The feature rows are those of ``bench_classifier.py``'s simulated
windows (paper preset, wear 15 µm; damping 0.05: chaotic, 0.16: period 2). The period-2 window's row, on which
serving runs both models, goes through the regime model's and the period model's trees three ways, timed
interleaved in one run: ``FlatForest.predict`` (what serving uses), ``Booster.predict`` on one thread
(LightGBM's single-row path) and ``LGBMClassifier.predict_proba`` (what the pipeline would call without
``monitor/forest.py``). Twice: with no analysis between the calls (the paths still take turns, so one's
working set may evict another's), and each call right after a window's analysis (``WindowFeatures.transform``,
untimed), which is how serving meets the trees. The probabilities of the three
are compared on both rows.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as serving runs

import numpy as np  # noqa: E402

from monitor.classifier import classifier_step, feature_step, load_model  # noqa: E402
from monitor.forest import flat_forest  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_classifier import _window  # noqa: E402  (the same simulated windows as the classifier bench)
from bench_features import interleaved  # noqa: E402

FOREST = "monitor.forest FlatForest.predict"
PATHS = (FOREST, "Booster.predict (num_threads=1)", "LGBMClassifier.predict_proba")


def _paths(estimator, row: np.ndarray) -> dict:
    """The three prediction paths of one fitted LGBMClassifier on ``row``, each giving class probabilities."""
    booster = estimator.booster_
    forest = flat_forest(booster)
    if forest is None:
        raise SystemExit(f"{type(estimator).__name__}: a model monitor.forest does not cover")
    return dict(zip(PATHS, (lambda: forest.predict(row), lambda: booster.predict(row, num_threads=1),
                            lambda: estimator.predict_proba(row)), strict=True))


def _as_classes(p: np.ndarray) -> np.ndarray:
    """One row's probabilities per class: a binary booster gives the positive class alone."""
    p = np.reshape(p, (1, -1))
    return np.hstack([1.0 - p, p]) if p.shape[1] == 1 else p


def main(model_path: Path) -> None:
    model = load_model(model_path)
    windows = [_window(0.05), _window(0.16)]
    features, head = feature_step(model), classifier_step(model)
    rows = features.transform(windows)
    estimators = {"regime": head.estimator_, "period": head.period_estimator_}
    for name, est in estimators.items():
        print(f"{name} model: {est.booster_.num_trees()} trees, {est.n_features_in_} features, classes "
              f"{list(est.classes_)}")
        p = {label: np.vstack([_as_classes(_paths(est, rows[i:i + 1])[label]()) for i in range(len(windows))])
             for label in PATHS}
        for label in PATHS[1:]:
            print(f"  max |p_forest - p| against {label}: {np.max(np.abs(p[FOREST] - p[label])):.3g} "
                  f"(rows of a chaotic and a period-2 window)")
    row, w = rows[1:], windows[1]  # the period-2 window: serving runs both models on it
    for setting, before in (("no analysis between the calls", None),
                            ("each call after a window's analysis", lambda: features.transform([w]))):
        cases = {f"{name}: {label}": fn for name, est in estimators.items() for label, fn in _paths(est, row).items()}
        times = interleaved(cases, before=before)
        print(f"\n{setting}, one row, {len(next(iter(times.values())))} calls each, interleaved:")
        for name in estimators:
            ref = times[f"{name}: {FOREST}"]
            for label in PATHS:
                t = times[f"{name}: {label}"]
                print(f"  {name:6s} {label:34s}: median {np.median(t) * 1e6:7.1f} us, best {np.min(t) * 1e6:7.1f} us "
                      f"(the forest's x {np.median(t) / np.median(ref):.2f} by medians, x {t.min() / ref.min():.2f} "
                      "by bests)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_MODEL)
