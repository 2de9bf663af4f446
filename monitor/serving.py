"""What serving answers for one window, written once for the local ``epg classify``, the REST service and its client.

A :class:`ServedModel` is a loaded model with what identifies it (name, version, hash) and what it takes (the
card's sample rate, window length and asset); :func:`answer` is the answer every path gives — the content of
:meth:`monitor.classifier.Prediction.to_dict`, the evidence (named features), the model and the latency — and
:func:`format_answer` its text form, which ``epg classify`` prints whether it classified locally or through the
service.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from sklearn.pipeline import Pipeline

from monitor import feature_ranges
from monitor.classifier import Prediction, classify_window, load_model
from monitor.model_card import read_card
from monitor.recording import model_window
from monitor.window import Window
from sim.asset import Asset


@dataclass(frozen=True)
class ServedModel:
    """A loaded model and its card; ``name`` is the file stem, ``version`` the card's or the model hash's first
    12 hex digits (a registry assigns versions in part 2)."""

    model: Pipeline
    card: dict
    name: str
    path: Path

    @property
    def version(self) -> str:
        return card_version(self.card)

    @property
    def hash(self) -> str:
        return str(self.card["model_hash"])

    @property
    def sample_rate_hz(self) -> float:
        return float(self.card["sample_rate_hz"])

    @property
    def window_s(self) -> float:
        return float(self.card["window_s"])

    @cached_property
    def asset(self) -> Asset:
        """The asset the model was trained for (the card's): a window's default."""
        return Asset.from_dict(self.card["asset"])

    @cached_property
    def info(self) -> dict:
        return {"name": self.name, "version": self.version, "hash": self.hash}

    def window(self, current_a: np.ndarray, voltage_v: np.ndarray | None, fs_hz: float,
               asset: Asset | None = None, record_s: float | None = None) -> Window:
        """The model's window of a recording (:func:`monitor.recording.model_window`: decimated to the model's
        rate when faster, cut to its window length, or to ``record_s`` — a longer record, which the feature step
        reads as segments of that length, at least it); ValueError when it cannot be made one."""
        if record_s is not None and not record_s >= self.window_s:
            raise ValueError(f"a record of {record_s:g} s: the model needs at least its window, {self.window_s:g} s")
        return model_window(current_a, voltage_v, fs_hz, asset or self.asset, self.sample_rate_hz,
                            self.window_s if record_s is None else record_s)


    def warm_up(self) -> None:
        """Classify two :func:`warm_up_window` windows (currents alone, then with line voltages) as a request's
        are classified, so that a process's first-call costs (lazy imports, the compiled kernels' cache loads:
        ~1 s for a fresh service worker) are paid before its first request rather than in it."""
        for voltage in (False, True):
            w = warm_up_window(self.asset, self.sample_rate_hz, self.window_s, voltage)
            classify_window(self.model, self.window(w.current_a, w.voltage_v, w.fs_hz, w.asset))


def warm_up_window(asset: Asset, fs_hz: float, window_s: float, voltage: bool = False) -> Window:
    """A synthetic window, a clean three-phase current at the asset's supply frequency (and, with ``voltage``, the
    line voltages): what a classifier is first called with (in process, or a service through its client) so that
    its first-call costs come early."""
    t = np.arange(round(window_s * fs_hz)) / fs_hz
    phase = 2 * np.pi * asset.motor.supply_frequency_hz * t[:, None] - np.array([0, 2, 4]) * np.pi / 3
    return Window(10 * np.sin(phase), 565 * np.sin(phase + np.pi / 6) if voltage else None, fs_hz, asset)


def card_version(card: dict) -> str:
    """The version a model's card names: its own, or its model hash's first 12 hex digits."""
    return str(card.get("version") or str(card["model_hash"])[:12])


def card_path(path: Path) -> Path:
    """The card beside a model file."""
    return Path(path).with_suffix(".card.json")


def load_served(path: Path) -> ServedModel:
    """Load a model file and its card; ValueError with the reason when either is missing or refused (skops
    refuses untrusted types)."""
    path = Path(path)
    card = card_path(path)
    if not path.exists() or not card.exists():
        raise ValueError(f"need the model file and its card {card.name}")
    try:
        return ServedModel(load_model(path), read_card(card), path.stem, path)
    except Exception as exc:  # an untrusted type, a broken zip, a foreign file: all refused the same way
        raise ValueError(f"cannot load ({type(exc).__name__}: {exc})") from None


def answer(served: ServedModel, window: Window, started_s: float) -> dict:
    """The answer for one window: the prediction's dict, ``evidence``, ``model`` and ``latency_ms`` (since
    ``started_s``, a :func:`time.perf_counter` reading taken when the request arrived)."""
    return answer_of(served, classify_window(served.model, window), started_s)


def answer_of(served: ServedModel, p: Prediction, started_s: float) -> dict:
    """:func:`answer` of a prediction already made (a caller that also records it in an asset's history).
    ``outside_training_range``: the features beyond the training set's range (:func:`monitor.feature_ranges.check`;
    None: not checked)."""
    return {**p.to_dict(), "evidence": p.evidence, "outside_training_range": feature_ranges.check(served.card,
                                                                                                   p.evidence),
            "model": served.info, "latency_ms": (time.perf_counter() - started_s) * 1e3}


def format_answer(a: dict) -> str:
    """The text ``epg classify`` prints for an answer (local or from the service: the same lines)."""
    quality = a["quality"]
    lines = [f"label: {a['label']} ({a['status']})",
             "probabilities: " + ", ".join(f"{k} {v:.3f}" for k, v in a["probabilities"].items()),
             f"period: {a['period'] if a['period'] is not None else 'none'}",
             "quality: " + ("ok" if quality["ok"] else "; ".join(r["message"] for r in quality["reasons"])),
             *(f"reason: {r['code']}: {r['message']}" for r in a["reasons"]),
             *([f"training range: {feature_ranges.describe(a['outside_training_range'])}"]
               if a.get("outside_training_range") else []),
             f"model: {a['model']['name']} version {a['model']['version']} (hash {a['model']['hash'][:16]})"]
    if "record_s" in a:
        lines.append(f"record: {a['record_s']:g} s used of the recording's {a['recording_s']:g} s")
    return "\n".join(lines)
