"""The training set's feature ranges: the percentiles training writes into the card, the check of a window against
them (inside, outside, an old card without them), and the shipped model's card holding them."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from test_default_model import committed_windows

from monitor import feature_ranges
from monitor.feature_ranges import CARD_KEY, PERCENTILES, check, outside
from monitor.models import DEFAULT_MODEL
from monitor.serving import answer, load_served
from monitor.training import with_noise


def test_percentiles_over_the_usable_rows():
    rng = np.random.default_rng(0)
    x = np.column_stack([rng.normal(size=1000), np.full(1000, np.nan), rng.uniform(size=1000)])
    x[::10, 2] = np.nan  # a feature undefined in some windows: its range is over the others
    gated = np.full((5, 3), np.nan)  # windows the gate refused: no row of theirs counts
    r = feature_ranges.feature_ranges(np.vstack([x, gated]), ["a", "never", "c"])
    assert r["percentiles"] == [0.5, 99.5] and r["windows"] == 1000
    assert r["ranges"]["a"] == pytest.approx(list(np.percentile(x[:, 0], PERCENTILES)))
    assert r["ranges"]["c"] == pytest.approx(list(np.percentile(x[np.isfinite(x[:, 2]), 2], PERCENTILES)))
    assert r["ranges"]["never"] is None


def test_a_window_inside_and_outside():
    ranges = {"percentiles": [0.5, 99.5], "windows": 10, "ranges": {"a": [0.0, 1.0], "b": [-5.0, 5.0], "n": None}}
    assert outside({"a": 0.5, "b": 5.0, "n": 3.0, "other": 9.0, "u": None}, ranges) == {}
    assert outside({"a": 1.5, "b": -6.0, "n": 3.0}, ranges) == {"a": [1.5, 0.0, 1.0], "b": [-6.0, -5.0, 5.0]}
    card = {"model_hash": "f" * 64, CARD_KEY: ranges}
    assert check(card, {"a": 2.0}) == {"a": [2.0, 0.0, 1.0]}
    assert check(card, {}) is None  # a refused or implausible window has no features to check
    assert feature_ranges.describe({"a": [2.0, 0.0, 1.0]}) == \
        "1 feature beyond the training set's 0.5–99.5 % range: a 2 (training 0 … 1)"


def test_an_old_card_is_not_checked_and_said_once(caplog):
    card = {"model_hash": "0123456789ab" + "0" * 52}
    with caplog.at_level(logging.WARNING, logger="monitor.feature_ranges"):
        assert check(card, {"a": 1.0}) is None
        assert check(card, {"a": 2.0}) is None
    said = [r.getMessage() for r in caplog.records]
    assert len(said) == 1 and "model 0123456789ab: its card holds no feature ranges" in said[0]


def test_epg_classify_prints_the_features_beyond():
    from monitor.serving import format_answer

    answer = {"label": "chaotic", "status": "classified", "probabilities": {"chaotic": 0.9}, "period": None,
              "quality": {"ok": True, "reasons": []}, "reasons": [],
              "model": {"name": "default", "version": "v", "hash": "0" * 64}, "outside_training_range": None}
    assert "training range" not in format_answer(answer)
    text = format_answer({**answer, "outside_training_range": {"thd_db": [-10.0, -80.0, -20.0]}})
    assert "training range: 1 feature beyond the training set's 0.5–99.5 % range: thd_db -10 (training -80 … -20)" \
        in text.splitlines()


def test_the_shipped_card_a_window_inside_and_the_same_window_noisier_than_training_outside():
    """The shipped card's ranges (of the default dataset's training windows) hold every feature; a committed window
    at 50 dB (a training level) has its noise floors inside, and at most one of the 49 features past a 0.5–99.5 %
    range's edge (each range leaves 1 % of the training windows out: with the card of 03bdbbd45f4b, noise seed 1
    puts octave_125hz_margin_db 0.03 dB under its range, seeds 2 and 4 put nothing outside); at 40 dB — under what
    the model was trained on, over the quality gate's limit — its noise floors and lines lie beyond, and the
    answer names them."""
    served = load_served(DEFAULT_MODEL)
    ranges = served.card[CARD_KEY]
    assert list(ranges["ranges"]) == served.card["features"] and ranges["percentiles"] == [0.5, 99.5]
    window = committed_windows(served.asset)["damping_0.16_wear_15um"]
    floors = {"floor_noise_db", "floor_mesh_db", "envelope_noise_db"}
    for seed in (1, 2):
        trained = answer(served, with_noise(window, 50.0, seed=seed), 0.0)["outside_training_range"]
        assert len(trained) <= 1 and not floors & set(trained), (seed, trained)
    noisy = answer(served, with_noise(window, 40.0, seed=1), 0.0)
    assert noisy["status"] == "classified"
    beyond = noisy["outside_training_range"]
    assert floors <= set(beyond) and len(beyond) > 5
    value, low, high = beyond["floor_noise_db"]
    assert value > high and [low, high] == ranges["ranges"]["floor_noise_db"]
