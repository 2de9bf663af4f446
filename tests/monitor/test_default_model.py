"""The shipped model against feature drift: its card names the features the pipeline computes, and on two
committed windows it answers with the probabilities stored beside them. A change to the window analysis, the
features or the model file that moves the shipped model's answers fails here; one made on purpose (a retrained
model) renews the stored answers with ``python3 tests/monitor/test_default_model.py --write``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from monitor.classifier import classifier_step, classify_window, feature_step, load_model, model_hash
from monitor.model_card import read_card
from monitor.models import DEFAULT_MODEL
from monitor.window import Window
from sim.asset import Asset

DATA = Path(__file__).parent / "data"
#: 16-bit ADC codes (full scale ±50 A, ±800 V) of two windows of 1 s at 10 kHz, three phase currents and the
#: line voltages: the model's windows (monitor.recording.model_window) of ``epg simulate`` at its defaults and
#: of damping ratio 0.16 at 15 µm wear (paper preset, 20 kHz, 0.5 s transient).
WINDOWS = DATA / "default_model_windows.npz"
EXPECTED = DATA / "default_model_expected.json"


def committed_windows(asset: Asset) -> dict[str, Window]:
    with np.load(WINDOWS) as f:
        names = sorted(k.removesuffix("_current") for k in f.files if k.endswith("_current"))
        return {name: Window(f[f"{name}_current"] * float(f["current_lsb_a"]),
                             f[f"{name}_voltage"] * float(f["voltage_lsb_v"]), float(f["fs_hz"]), asset)
                for name in names}


def answers(model, windows: dict[str, Window]) -> dict:
    """What the model says of each window: serving's answer, and the period classifier's n and probability."""
    out = {}
    for name, w in windows.items():
        p = classify_window(model, w)
        n, prob = classifier_step(model).predict_period(feature_step(model).analyse(w).features[None, :])
        out[name] = {"label": p.label, "status": p.status, "probabilities": p.probabilities, "period": p.period,
                     "period_classifier": {"n": int(n[0]), "probability": float(prob[0])}}
    return out


@pytest.fixture(scope="module")
def shipped():
    card = read_card(DEFAULT_MODEL.with_suffix(".card.json"))
    return load_model(DEFAULT_MODEL), card, Asset.from_dict(card["asset"])


def test_the_card_names_the_features_the_pipeline_computes(shipped):
    model, card, _ = shipped
    assert card["features"] == [str(n) for n in feature_step(model).get_feature_names_out()]
    assert card["model_hash"] == model_hash(model)


def test_the_committed_windows_get_the_stored_answers(shipped):
    model, card, asset = shipped
    stored = json.loads(EXPECTED.read_text())
    assert stored["model_hash"] == card["model_hash"], "the stored answers are another model's: renew them"
    got = answers(model, committed_windows(asset))
    assert set(got) == set(stored["windows"])
    for name, want in stored["windows"].items():
        have = got[name]
        assert (have["label"], have["status"], have["period"]) == (want["label"], want["status"], want["period"])
        assert have["probabilities"] == pytest.approx(want["probabilities"], rel=1e-9, abs=1e-12), name
        assert have["period_classifier"] == pytest.approx(want["period_classifier"], rel=1e-9, abs=1e-12), name


if __name__ == "__main__" and sys.argv[1:] == ["--write"]:
    card = read_card(DEFAULT_MODEL.with_suffix(".card.json"))
    model = load_model(DEFAULT_MODEL)
    EXPECTED.write_text(json.dumps({"model_hash": card["model_hash"],
                                    "windows": answers(model, committed_windows(Asset.from_dict(card["asset"])))},
                                   indent=1) + "\n")
    print(f"wrote {EXPECTED}")
