"""Registrable models for the registry's tests: variants of the shipped model (its classifier's abstention
threshold moved, so another file, another hash, the same features) with their cards, and refused files."""

from __future__ import annotations

import copy
import pickle
from functools import lru_cache
from pathlib import Path

from sklearn.base import BaseEstimator
from sklearn.pipeline import Pipeline

from monitor.classifier import classifier_step, load_model, model_hash, save_model
from monitor.model_card import read_card, write_card
from monitor.models import DEFAULT_MODEL
from monitor.serving import card_path


@lru_cache(maxsize=1)
def _default() -> tuple[Pipeline, dict]:
    return load_model(DEFAULT_MODEL), read_card(card_path(DEFAULT_MODEL))


def variant(folder: Path, min_probability: float = 0.55, name: str = "variant") -> Path:
    """``folder/NAME.skops`` and its card: the shipped model abstaining under ``min_probability``."""
    model, card = _default()
    model = copy.deepcopy(model)
    classifier_step(model).min_probability = min_probability
    path = Path(folder) / f"{name}.skops"
    save_model(model, path)
    write_card({**card, "min_probability": min_probability, "model_hash": model_hash(model)}, card_path(path))
    return path


class Payload(BaseEstimator):
    """A type outside the trusted set: skops must refuse to build it."""

    def fit(self, X, y=None):
        return self


def untrusted(folder: Path) -> Path:
    """A skops file holding :class:`Payload` (an untrusted type), with the shipped model's card."""
    path = Path(folder) / "untrusted.skops"
    save_model(Pipeline([("payload", Payload())]), path)
    write_card(_default()[1], card_path(path))
    return path


def pickled(folder: Path) -> Path:
    """A pickle under a .skops name (the format skops exists to avoid), with the shipped model's card."""
    path = Path(folder) / "pickled.skops"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(pickle.dumps(_default()[0]))
    write_card(_default()[1], card_path(path))
    return path
