"""The JSON model card written beside a trained model (issue 6): what it is, what it was trained on, how well
it did under grouped cross-validation, and where it is not valid."""

from __future__ import annotations

import json
import platform
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from sklearn.pipeline import Pipeline

from monitor.classifier import CLASSES, UNKNOWN, classifier_step, feature_step, model_hash
from monitor.feature_ranges import CARD_KEY
from sim.asset import Asset

LIBRARIES = ("numpy", "scipy", "scikit-learn", "lightgbm", "skops", "numba")

#: What a card with feature ranges says of them (``epg feature-ranges`` adds it to an older card with the ranges).
RANGES_VALIDITY = ("A window whose features lie beyond the training set's 0.5–99.5 % range (feature_ranges) is "
                   "answered with those features named (outside_training_range): its label is an extrapolation.")

VALIDITY = [
    "Trained on simulated windows only (epg's coupled motor–planetary-gear model, sim/); never validated on "
    "measurements from a real motor or gearbox.",
    "Valid for the asset on this card (motor circuit data, tooth counts) at the sample rate and window length "
    "below; windows of another asset, rate or length are outside what it has seen.",
    "Balanced sinusoidal supply, constant load torque, linear magnetics, torsional gear model (README: validity "
    "envelope of the model).",
    "Windows the quality gate refuses or the plausibility check rejects, and windows whose top class probability "
    "is under min_probability, are answered 'unknown' with reasons.",
    RANGES_VALIDITY,
]


def _versions() -> dict:
    out = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = None
    return out


def model_card(model: Pipeline, *, asset: Asset, fs_hz: float, window_s: float, dataset: str,
               dataset_hash: str, metrics: dict, seed: int, feature_ranges: dict | None = None) -> dict:
    """The card; ``feature_ranges`` the training set's (:func:`monitor.training.train`), left out when not known."""
    clf = classifier_step(model)
    card = {
        "model": "epg regime classifier",
        "classes": [*CLASSES, UNKNOWN],
        "estimator": type(clf.estimator).__name__,
        "min_probability": clf.min_probability,
        "features": [str(n) for n in feature_step(model).get_feature_names_out()],
        "sample_rate_hz": fs_hz,
        "window_s": window_s,
        "asset": asset.to_dict(),
        "dataset": dataset,
        "dataset_hash": dataset_hash,
        "seed": seed,
        "model_hash": model_hash(model),
        "metrics": metrics,
        "libraries": _versions(),
        "validity": VALIDITY,
    }
    return card if feature_ranges is None else {**card, CARD_KEY: feature_ranges}


def write_card(card: dict, path: Path) -> None:
    path.write_text(json.dumps(card, indent=1) + "\n")


def read_card(path: Path) -> dict:
    return json.loads(Path(path).read_text())
