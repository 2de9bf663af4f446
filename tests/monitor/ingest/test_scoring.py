"""The score's comparison figure: ``epg evaluate``'s accuracy and the bound a stream of n covered windows is held to."""

from __future__ import annotations

import json
import math

import pytest
from scipy.stats import binom

from monitor.ingest.scoring import evaluation_figure, score


def _evaluation(tmp_path, folds: list[list[list[int]]], accuracy: float):
    path = tmp_path / "evaluation.json"
    path.write_text(json.dumps({"snr": {"70 dB": {"classifier": {
        "accuracy_covered": accuracy, "coverage": 1.0, "confusion_per_fold": folds}}}}))
    return path


def _timeline(n_windows: int) -> dict:
    return {"node": 1, "wall_start_s": 0.0, "speed": 1.0, "lead_in_s": 0.0, "sensor": {"current_snr_db": 70.0},
            "stretches": [{"index": 0, "regime": "chaotic", "start_s": 0.0, "end_s": float(n_windows),
                           "holds_from_s": 0.0}]}


def _results(labels: list[str]) -> list[dict]:
    return [{"asset": 1, "start_sample": 10_000 * i, "fs_hz": 10_000.0, "prediction": {"label": label}}
            for i, label in enumerate(labels)]


# Two folds of 3 classes + unknown: 49/50 and 47/50 right, so accuracy 0.96 and fold std 0.02.
FOLDS = [[[49, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]], [[47, 3, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]]


def test_the_bound_is_the_folds_and_the_streams_spread_together(tmp_path):
    path = _evaluation(tmp_path, FOLDS, 0.96)
    alone = evaluation_figure(path, 70.0)
    assert alone["accuracy_fold_std"] == pytest.approx(0.02) and alone["bound"] == pytest.approx(0.92)
    fig = evaluation_figure(path, 70.0, 25)
    assert fig["windows_std"] == pytest.approx(math.sqrt(0.96 * 0.04 / 25))
    assert fig["bound"] == pytest.approx(0.96 - 2 * math.hypot(0.02, math.sqrt(0.96 * 0.04 / 25)))
    assert fig["bound"] < alone["bound"] and evaluation_figure(path, 50.0, 25) is None


def test_a_stream_classified_as_well_as_evaluate_says_holds_the_bound_most_of_the_time(tmp_path):
    # 25 windows, 22 agreeing (0.88): the folds' bound alone (0.92) rejects it, though 25 windows classified at
    # exactly 0.96 agree 22 times or fewer with probability 0.08; with the stream's own spread (0.872) it holds.
    path = _evaluation(tmp_path, FOLDS, 0.96)
    s = score(_results(["chaotic"] * 22 + ["periodic"] * 3), _timeline(25), 1.0, path)
    assert s["total"]["covered"] == 25 and s["total"]["agreement"] == pytest.approx(0.88)
    assert s["total"]["agreement"] < evaluation_figure(path, 70.0)["bound"] and binom.cdf(22, 25, 0.96) > 0.05
    assert s["evaluate"]["holds"] and s["evaluate"]["windows"] == 25
    worse = score(_results(["chaotic"] * 20 + ["periodic"] * 5), _timeline(25), 1.0, path)
    assert not worse["evaluate"]["holds"]  # 0.80: below 0.96 − 2 × 0.045 = 0.87
