"""The training set's feature ranges (issue 22): each feature's 0.5 and 99.5 percentiles over the windows a model was
trained on, written into its card by training (:func:`monitor.training.train`), and the check of a window's
features against them. A window beyond them lies where the classifier has seen (almost) nothing: its label is an
extrapolation, which the answer says and a finding tells (:mod:`monitor.findings`).

Cards written before the ranges were (older models) have none: their windows are not checked — said once per
model in the log, never an error.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence

import numpy as np

log = logging.getLogger(__name__)

#: The percentiles (%) a feature's training range spans.
PERCENTILES = (0.5, 99.5)
#: The card's key for the ranges.
CARD_KEY = "feature_ranges"

_UNCHECKED: set[str] = set()


def feature_ranges(features: np.ndarray, names: Sequence[str]) -> dict:
    """The card's entry for feature rows ``features`` (n_windows, n_features; columns ``names``): the percentiles,
    the windows they are over (the usable ones: a gated window's row is all NaN) and each feature's [low, high] over
    its finite values (None for a feature never defined there)."""
    x = np.asarray(features, dtype=float)
    usable = x[~np.all(np.isnan(x), axis=1)]
    ranges = {}
    for name, column in zip(names, usable.T, strict=True):
        finite = column[np.isfinite(column)]
        ranges[str(name)] = [float(v) for v in np.percentile(finite, PERCENTILES)] if finite.size else None
    return {"percentiles": list(PERCENTILES), "windows": int(usable.shape[0]), "ranges": ranges}


def outside(evidence: Mapping[str, float | None], ranges: dict) -> dict[str, list[float]]:
    """The features of ``evidence`` (a window's named features, None where undefined) beyond ``ranges`` (a card's
    :data:`CARD_KEY` entry): name → [value, low, high]; empty when every feature is within its range."""
    out = {}
    for name, value in evidence.items():
        span = ranges["ranges"].get(name)
        if span is None or value is None or not math.isfinite(value):
            continue
        low, high = span
        if not low <= value <= high:
            out[name] = [float(value), low, high]
    return out


def check(card: Mapping, evidence: Mapping[str, float | None]) -> dict[str, list[float]] | None:
    """A window's features against its model's card: :func:`outside`'s answer, or None when there is nothing to
    check — no features (a refused or implausible window) or a card without ranges (said once per model)."""
    ranges = card.get(CARD_KEY)
    if ranges is None:
        model = str(card.get("model_hash", "?"))[:12]
        if model not in _UNCHECKED:
            _UNCHECKED.add(model)
            log.warning("model %s: its card holds no feature ranges (trained before cards had them), so its windows "
                        "are not checked against the training set's features", model)
        return None
    return outside(evidence, ranges) if evidence else None


def describe(excursions: Mapping[str, Sequence[float]]) -> str:
    """One line naming the features beyond their ranges, with their values and ranges."""
    p = f"{PERCENTILES[0]:g}–{PERCENTILES[1]:g} %"
    items = ", ".join(f"{name} {v:.4g} (training {lo:.4g} … {hi:.4g})" for name, (v, lo, hi) in excursions.items())
    return f"{len(excursions)} feature{'s' if len(excursions) != 1 else ''} beyond the training set's {p} range: " \
           f"{items}"
