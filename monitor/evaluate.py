"""Held-out evaluation of the regime classifier and the two baselines at several SNRs (issue 6, ``epg evaluate``).

The folds are :func:`monitor.training.grouped_folds` over the operating points; a window at any SNR is in the
test fold of its point. Each fold's model is a clone of the given model's classifier steps (same parameters),
trained on the other folds' windows at the training SNRs, so nothing here is in-sample; each noisy SNR is
scored on EVAL_NOISE_DRAWS realisations of the clean windows (the dataset's own first). Reported per SNR:
macro-F1 and confusion matrices per fold and pooled, coverage (share not ``unknown``) and accuracy on what is
covered, chaotic-vs-regular F1; the period n serving reports for the periodic windows it classifies periodic,
against their true n; the expected calibration error (equal-mass bins, bootstrapped over operating
points) with a reliability plot; and the detectability table — per class, its distinguishing evidence in the
clean windows (dB re the fundamental) against the per-bin noise floor at each SNR.

Choosing a configuration by these scores biases them; :func:`score` (``epg score``) checks a fitted model on a
dataset it never saw.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.metrics import confusion_matrix, f1_score
from sklearn.pipeline import Pipeline

from monitor.analysis import current_spectrum, window_rows
from monitor.baselines import VisualRule, peak_levels, zero_one_labels
from monitor.classifier import (
    CLASSES,
    UNKNOWN,
    WindowFeatures,
    classifier_step,
    feature_step,
    reported_period,
    split_targets,
)
from monitor.features import line_names
from monitor.training import (
    NOISE_DRAWS,
    TRAIN_SNR_DB,
    LabelledWindows,
    columns,
    fit_head,
    grouped_folds,
    macro_f1,
    output_classes,
    training_set,
)
from monitor.window import Window

EVAL_SNR_DB: tuple[float | None, ...] = (None, 70.0, 50.0, 30.0)
PREDICTED = (*CLASSES, UNKNOWN)
#: Noise realisations of the clean windows at each noisy evaluation SNR: one draw's scores move by a window or
#: two, as much as the differences that matter at 50 dB.
EVAL_NOISE_DRAWS = 3
#: Abstention thresholds of the risk–coverage table: ``unknown`` whenever the top probability is under one.
ABSTENTION_THRESHOLDS = (0.5, 0.6, 0.7, 0.8, 0.9)


def _name(snr: float | None) -> str:
    return "clean" if snr is None else f"{snr:g} dB"


def expected_calibration_error(confidence: np.ndarray, correct: np.ndarray, n_bins: int = 10) -> float:
    """ECE with equal-mass bins: the mean over bins of |accuracy − mean confidence|, weighted by bin size."""
    if confidence.size == 0:
        return float("nan")
    order = np.argsort(confidence, kind="stable")
    bins = np.array_split(order, min(n_bins, confidence.size))
    return float(sum(b.size * abs(correct[b].mean() - confidence[b].mean()) for b in bins) / confidence.size)


def bootstrap_ece(confidence: np.ndarray, correct: np.ndarray, points: np.ndarray, n_boot: int = 200,
                  seed: int = 0) -> dict:
    """ECE and its 5–95 % interval, resampling operating points (not windows: windows of a point are alike)."""
    ids = np.unique(points)
    if ids.size == 0:
        return {"ece": float("nan"), "p05": float("nan"), "p95": float("nan"), "windows": 0}
    rows = {p: np.flatnonzero(points == p) for p in ids}
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(n_boot):
        idx = np.concatenate([rows[p] for p in rng.choice(ids, ids.size)])
        draws.append(expected_calibration_error(confidence[idx], correct[idx]))
    return {"ece": expected_calibration_error(confidence, correct), "p05": float(np.percentile(draws, 5)),
            "p95": float(np.percentile(draws, 95)), "windows": int(confidence.size)}


def _summary(true: np.ndarray, predicted: np.ndarray) -> dict:
    """Macro-F1, chaotic-vs-regular F1 (``unknown`` counts as wrong), coverage and accuracy on what is covered."""
    covered = predicted != UNKNOWN
    return {
        "macro_f1": macro_f1(true, predicted),
        "chaotic_vs_regular_f1": float(f1_score(true == "chaotic", predicted == "chaotic", zero_division=0)),
        "coverage": float(covered.mean()) if true.size else float("nan"),
        "accuracy_covered": float(np.mean(true[covered] == predicted[covered])) if covered.any() else float("nan"),
    }


def _confusion(true: np.ndarray, predicted: np.ndarray) -> list[list[int]]:
    """Rows the true classes, columns the predicted ones and ``unknown``."""
    return confusion_matrix(true, predicted, labels=list(PREDICTED))[: len(CLASSES)].tolist()


def _confidence(proba: np.ndarray, classes: np.ndarray, true: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(top-class probability, whether that class is right) per row of ``proba`` (columns ``classes``, the last
    ``unknown``): what the calibration is measured on."""
    top = proba[:, :-1]
    return top.max(axis=1), classes[:-1][np.argmax(top, axis=1)] == true


def _scores(true: np.ndarray, predicted: np.ndarray, fold: np.ndarray, n_folds: int) -> dict:
    per_fold = [macro_f1(true[fold == k], predicted[fold == k]) for k in range(n_folds) if np.any(fold == k)]
    return {
        **_summary(true, predicted),
        "macro_f1_per_fold": per_fold,
        "macro_f1_fold_std": float(np.std(per_fold)) if per_fold else float("nan"),
        "confusion": _confusion(true, predicted),
        "confusion_per_fold": [_confusion(true[fold == k], predicted[fold == k]) for k in range(n_folds)],
    }


def _abstention(true: np.ndarray, proba: np.ndarray, classes: np.ndarray) -> list[dict]:
    """Coverage and the scores on what is covered at each of ABSTENTION_THRESHOLDS (the classifier's own
    threshold is one of them): what abstaining buys where the evidence is weak."""
    top, confidence = classes[np.argmax(proba, axis=1)], proba.max(axis=1)
    return [{"threshold": t, **_summary(true, np.where(confidence >= t, top, UNKNOWN))}
            for t in ABSTENTION_THRESHOLDS]


def _chaos_floor(margin_db: np.ndarray, true: np.ndarray, predicted: np.ndarray, usable: np.ndarray,
                 points: np.ndarray, clean_floor_db: dict) -> dict:
    """The chaos floor's margin over the noise band (``floor_band_margin_db``) per class (percentiles 1, 5, 50,
    95, 99), and every chaotic-vs-regular error with its margin and its point's clean chaos floor (dB re the
    fundamental): where the errors sit against the noise."""
    pct = (1, 5, 50, 95, 99)
    per_class = {c: [float(v) for v in np.percentile(margin_db[usable & (true == c)], pct)]
                 for c in CLASSES if np.any(usable & (true == c))}
    wrong = np.flatnonzero(usable & ((true == "chaotic") != (predicted == "chaotic")))
    return {"percentiles": list(pct), "margin_db": per_class,
            "errors": [{"point_id": str(points[i]), "true": str(true[i]), "predicted": str(predicted[i]),
                        "margin_db": float(margin_db[i]), "clean_floor_db": clean_floor_db.get(points[i])}
                       for i in wrong]}


def _evidence(features: np.ndarray, names: list[str], regime: np.ndarray, period: np.ndarray) -> dict:
    """Per class, the distinguishing evidence level of each clean window (dB): chaos its broadband floor
    (20–400 Hz), a period-n orbit its f_s ± f_mesh/n line (the stronger side; n ∈ {1, 2, 4}), quasi-periodic its
    strongest incommensurate envelope line (dB re the mean modulus)."""
    col = {n: i for i, n in enumerate(names)}
    out: dict[str, list[float]] = {c: [] for c in CLASSES}
    for x, r, n in zip(features, regime, period, strict=True):
        if np.all(np.isnan(x)):
            continue
        if r == "chaotic":
            out[r].append(x[col["floor_band_db"]])
        elif r == "quasi_periodic":
            out[r].append(x[col["envelope_incommensurate_db"]])
        elif n in (1, 2, 4):
            below, above = line_names(1 / n)
            out[r].append(max(x[col[below]], x[col[above]]))
    return out


def evaluate(model: Pipeline, data: LabelledWindows, *, train_snr_db: Sequence[float | None] = TRAIN_SNR_DB,
             noise_draws: int = NOISE_DRAWS, eval_snr_db: Sequence[float | None] = EVAL_SNR_DB,
             eval_noise_draws: int = EVAL_NOISE_DRAWS, n_folds: int = 5, cells_per_axis: int = 4, seed: int = 0,
             n_boot: int = 200) -> dict:
    """Cross-validated metrics of ``model``'s parameters and of both baselines (see the module docstring)."""
    fe = feature_step(model)
    names = list(fe.get_feature_names_out())
    train_set = training_set(data, train_snr_db, seed, noise_draws)
    train_pass = _one_pass(train_set.windows, fe, baselines=True, seed=seed)
    X_train = train_pass.features
    point_folds = grouped_folds(train_set, n_folds, cells_per_axis, seed)
    fold_of = {p: k for k, (_, test) in enumerate(point_folds) for p in train_set.points[test]}
    k_folds = len(point_folds)
    train_fold = np.array([fold_of[p] for p in train_set.points])
    train_regime = train_set.regimes
    usable_train, train_peaks = train_pass.usable, train_pass.peaks

    heads, rules = [], []
    for k in range(k_folds):
        rows = np.flatnonzero(train_fold != k)
        heads.append(fit_head(clone(model), X_train[rows], train_set.subset(rows)))
        fit_rows = [i for i in rows if usable_train[i]]
        rules.append(VisualRule().fit([train_peaks[i] for i in fit_rows], train_regime[fit_rows]))

    report: dict = {"folds": k_folds, "cells_per_axis": cells_per_axis, "train_snr_db": [_name(s) for s in
                                                                                          train_snr_db],
                    "noise_draws": noise_draws, "eval_noise_draws": eval_noise_draws,
                    "windows_per_snr": len(data.at_snr(None)), "points": int(np.unique(data.points).size),
                    "visual_rule_threshold_db": [r.threshold_db_ for r in rules], "snr": {}}
    reliability = {}
    evidence, clean_floor = None, {}
    for snr in eval_snr_db:
        s = training_set(data, [snr], seed, eval_noise_draws)
        read = _one_pass(s.windows, fe, baselines=True, seed=seed)
        X, usable = read.features, read.usable
        regime, period = split_targets(s.targets)
        fold = np.array([fold_of[p] for p in s.points])
        if snr is None:  # each point's clean chaos floor, for the error list of every SNR
            floor = X[:, names.index("floor_band_db")]
            clean_floor = {p: float(np.median(v)) for p in np.unique(s.points)
                           if (v := floor[(s.points == p) & usable]).size}
        classes = output_classes(train_regime)
        proba = np.zeros((len(s), classes.size))
        pred = np.empty(len(s), dtype=object)
        visual = np.empty(len(s), dtype=object)
        reported = np.zeros(len(s), dtype=int)  # the period serving reports (0: none)
        for k in range(k_folds):
            rows = np.flatnonzero(fold == k)
            proba[np.ix_(rows, columns(heads[k].classes_, classes))] = heads[k].predict_proba(X[rows])
            pred[rows] = heads[k].predict(X[rows])
            visual[rows] = rules[k].predict([read.peaks[i] for i in rows])
            for i in rows[pred[rows] == "periodic"]:
                reported[i] = reported_period(heads[k], fe, X[i], X[i: i + 1])[0] or 0
        zero_one, samples = read.zero_one, read.zero_one_samples
        conf, correct = _confidence(proba, classes, regime)
        floors, segment_floors = read.line_floor_db, read.floor_floor_db
        report["snr"][_name(snr)] = {
            "windows": len(s), "usable": int(usable.sum()),
            "noise_floor_db_expected": None if snr is None else -snr - 35.0,
            "noise_floor_db_measured": float(np.median(floors)),
            "floor_noise_db_measured": float(np.median(segment_floors)),
            "classifier": _scores(regime, pred, fold, k_folds),
            "zero_one_test": {**_scores(regime, zero_one, fold, k_folds),
                              "samples_per_window": float(np.median(samples[usable])) if usable.any() else 0.0},
            "visual_rule": _scores(regime, visual, fold, k_folds),
            "calibration": bootstrap_ece(conf[usable], correct[usable], s.points[usable], n_boot, seed),
            "abstention": _abstention(regime, proba, classes),
            "period": _period_scores(regime, period, pred, reported),
            "chaos_floor": _chaos_floor(X[:, names.index("floor_band_margin_db")], regime, pred, usable, s.points,
                                        clean_floor),
        }
        reliability[_name(snr)] = (conf[usable], correct[usable])
        if snr is None:
            evidence = _evidence(X, names, regime, period)
    report["detectability"] = _detectability(evidence or {c: [] for c in CLASSES}, report["snr"])
    pooled_rows = [reliability[k] for k in reliability if report["snr"][k]["usable"]]
    if pooled_rows:
        c = np.concatenate([r[0] for r in pooled_rows])
        ok = np.concatenate([r[1] for r in pooled_rows])
        report["ece_pooled"] = expected_calibration_error(c, ok)
    report["_reliability"] = reliability
    return report


def _period_scores(regime: np.ndarray, period: np.ndarray, predicted: np.ndarray, reported: np.ndarray) -> dict:
    """Of the periodic windows with a known period n that the classifier calls periodic: how many get a period
    reported, how many of those are their n, and the counts of (true n, reported n; 0 for none)."""
    rows = (regime == "periodic") & (period > 0) & (predicted == "periodic")
    true, got = period[rows], reported[rows]
    pairs = sorted(Counter(zip(true.tolist(), got.tolist(), strict=True)).items())
    return {"windows": int(rows.sum()), "reported": int(np.sum(got > 0)), "correct": int(np.sum(got == true)),
            "pairs": [[t, r, c] for (t, r), c in pairs]}


def score(model: Pipeline, data: LabelledWindows, *, eval_snr_db: Sequence[float | None] = EVAL_SNR_DB,
          eval_noise_draws: int = EVAL_NOISE_DRAWS, seed: int = 0, n_boot: int = 200) -> dict:
    """The fitted ``model`` as it is (nothing refitted) on another dataset's windows, per SNR: macro-F1,
    chaotic-vs-regular F1, coverage, accuracy covered, the confusion matrix, the ECE, per class its recall, and
    the detectability table (:func:`_evidence` of the clean windows against the noise floors each class's evidence
    is read against). An independent check of a configuration chosen by comparing :func:`evaluate`'s
    cross-validated scores, which that choice biases."""
    fe, clf = feature_step(model), classifier_step(model)
    names = list(fe.get_feature_names_out())
    report: dict = {"points": int(np.unique(data.points).size), "windows_per_snr": len(data.at_snr(None)),
                    "record_s": data.windows[0].duration_s if data.windows else None,
                    "eval_noise_draws": eval_noise_draws, "snr": {}}
    evidence = None
    for snr in eval_snr_db:
        s = training_set(data, [snr], seed, eval_noise_draws)
        read = _one_pass(s.windows, fe)
        X, usable = read.features, read.usable
        regime, period = split_targets(s.targets)
        proba = clf.predict_proba(X)
        pred = clf.labels(proba)
        conf, correct = _confidence(proba, clf.classes_, regime)
        line_floor, floor_floor = read.line_floor_db, read.floor_floor_db
        report["snr"][_name(snr)] = {
            "windows": len(s), "usable": int(usable.sum()),
            "noise_floor_db_measured": float(np.nanmedian(line_floor)),
            "floor_noise_db_measured": float(np.nanmedian(floor_floor)),
            "classifier": {**_summary(regime, pred), "confusion": _confusion(regime, pred),
                           "recall": {c: float(np.mean(pred[regime == c] == c)) for c in CLASSES
                                      if np.any(regime == c)}},
            "calibration": bootstrap_ece(conf[usable], correct[usable], s.points[usable], n_boot, seed),
        }
        if snr is None:
            evidence = _evidence(X, names, regime, period)
    report["detectability"] = _detectability(evidence or {c: [] for c in CLASSES}, report["snr"])
    return report


@dataclass(frozen=True)
class _Pass:
    """What one pass over a set of windows gives the scores: the feature rows (NaN rows for the refused), per
    window the per-bin noise floor its lines are read against (the whole record's transform's) and the one its
    floors are (a long record's segments'; the same for a window of one segment), dB re the fundamental
    (:meth:`CurrentFeatures.noise_floors_db`; NaN for non-finite samples), and, where asked for, the visual
    rule's peaks and the 0–1 test's labels and samples of each usable window."""

    features: np.ndarray
    line_floor_db: np.ndarray
    floor_floor_db: np.ndarray
    peaks: list[np.ndarray | None] | None = None
    zero_one: np.ndarray | None = None
    zero_one_samples: np.ndarray | None = None

    @property
    def usable(self) -> np.ndarray:
        return ~np.all(np.isnan(self.features), axis=1)


def _one_pass(windows: Sequence[Window], fe: WindowFeatures, *, baselines: bool = False,
              seed: int = 0) -> _Pass:
    """Everything the scores read of ``windows``, each window read once (a noisy copy is made as it is read:
    :class:`monitor.training.NoisyWindows`); with ``baselines``, the visual rule's peaks and the 0–1 test too
    (``seed`` its)."""
    n = len(windows)
    X = np.empty((n, len(fe.get_feature_names_out())))
    floors = np.full((n, 2), np.nan)
    peaks: list[np.ndarray | None] = [None] * n
    zero_one, samples = np.full(n, UNKNOWN, dtype=object), np.zeros(n, dtype=int)
    for i, w in enumerate(windows):
        analysis = fe.analyse(w)
        X[i] = analysis.features
        rows = analysis.spectrum.rows if analysis.spectrum is not None else window_rows(w)
        if rows.finite:
            spec = analysis.spectrum if analysis.spectrum is not None else current_spectrum(w, rows)
            floors[i] = fe.current_features.noise_floors_db(w, spec)
        if baselines and not np.all(np.isnan(X[i])):
            peaks[i] = peak_levels(w, fe)
            labels, counts = zero_one_labels([w], np.ones(1, dtype=bool), seed)
            zero_one[i], samples[i] = labels[0], counts[0]
    return _Pass(X, floors[:, 0], floors[:, 1], *((peaks, zero_one, samples) if baselines else ()))


def score_markdown(report: dict) -> str:
    """:func:`score`'s tables as markdown."""
    lines = [f"The fitted model on {report['points']} points ({report['windows_per_snr']} clean windows of "
             f"{report['record_s']:g} s, each noisy SNR in {report['eval_noise_draws']} noise realisations of them):",
             "", "| SNR | usable | macro-F1 | coverage | accuracy covered | chaotic-vs-regular F1 | recall chaotic, "
             "periodic, quasi-periodic | ECE [5–95 %] | confusion (rows chaotic, periodic, quasi_periodic; columns + "
             "unknown) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, s in report["snr"].items():
        c, e = s["classifier"], s["calibration"]
        recall = ", ".join(f"{c['recall'][k]:.2f}" if k in c["recall"] else "–" for k in CLASSES)
        lines.append(f"| {name} | {s['usable']}/{s['windows']} | {c['macro_f1']:.3f} | {c['coverage']:.2f} | "
                     f"{c['accuracy_covered']:.3f} | {c['chaotic_vs_regular_f1']:.3f} | {recall} | {e['ece']:.3f} "
                     f"[{e['p05']:.3f}–{e['p95']:.3f}] | {c['confusion']} |")
    lines += ["", _detectability_markdown(report), ""]
    return "\n".join(lines)


def _detectability(evidence: dict[str, list[float]], snr: dict) -> dict:
    """Per class, its clean evidence's median against each SNR's measured per-bin noise floor: the lines'
    (periodic, quasi-periodic) against the whole record's transform's, chaos's broadband floor against the floors'
    (``floor_noise_db_measured`` where the report has it: a long record's segments', which a floor is read
    in; a longer record steadies a floor, it does not lift it over the noise as a coherent line)."""
    out = {}
    for c in CLASSES:
        v = np.asarray(evidence[c], dtype=float)
        v = v[np.isfinite(v)]
        row = {"windows": int(v.size)}
        if v.size:
            row.update(median_db=float(np.median(v)), p10_db=float(np.percentile(v, 10)),
                       p90_db=float(np.percentile(v, 90)))
            key = "floor_noise_db_measured" if c == "chaotic" else "noise_floor_db_measured"
            row["margin_db"] = {k: float(np.median(v) - s.get(key, s["noise_floor_db_measured"]))
                                for k, s in snr.items()}
        out[c] = row
    return out


def _detectability_markdown(report: dict) -> str:
    """The detectability table and the measured noise floors, markdown."""
    lines = ["Detectability (clean windows; dB re the fundamental, quasi-periodic: envelope line dB re the mean "
             "modulus) against the measured per-bin noise floor:", "",
             "| class | windows | median | p10–p90 | " + " | ".join(f"margin {k}" for k in report["snr"]) + " |",
             "|---|---|---|---|" + "---|" * len(report["snr"])]
    for c, row in report["detectability"].items():
        if "median_db" not in row:
            lines.append(f"| {c} | 0 | – | – |" + " – |" * len(report["snr"]))
            continue
        lines.append(f"| {c} | {row['windows']} | {row['median_db']:.1f} | {row['p10_db']:.1f} to "
                     f"{row['p90_db']:.1f} | " + " | ".join(f"{m:.1f}" for m in row["margin_db"].values()) + " |")
    floors = ", ".join(f"{k}: {s['noise_floor_db_measured']:.1f}" for k, s in report["snr"].items())
    text = "\n".join(lines) + f"\n\nMeasured noise floor per bin (dB re the fundamental): {floors}."
    if all("floor_noise_db_measured" in s for s in report["snr"].values()):
        text += " The floors' (a long record's segments'): " + ", ".join(
            f"{k}: {s['floor_noise_db_measured']:.1f}" for k, s in report["snr"].items()) + "."
    return text


def reliability_plot(reliability: dict[str, tuple[np.ndarray, np.ndarray]], path: Path, n_bins: int = 10) -> None:
    """Accuracy against confidence per equal-mass bin, one line per SNR."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 5))
    ax.plot([0, 1], [0, 1], color="0.6", lw=1, ls="--", label="perfect")
    for name, (conf, correct) in reliability.items():
        if conf.size == 0:
            continue
        order = np.argsort(conf, kind="stable")
        bins = np.array_split(order, min(n_bins, conf.size))
        ax.plot([conf[b].mean() for b in bins], [correct[b].mean() for b in bins], marker="o", label=name)
    ax.set(xlabel="confidence (top-class probability)", ylabel="accuracy", xlim=(0, 1.02), ylim=(0, 1.02),
           title="Reliability (held-out folds, equal-mass bins)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def markdown(report: dict) -> str:
    """The report's tables as markdown."""
    lines = [f"Held-out evaluation: {report['folds']} grouped folds over cells of the operating points "
             f"({report['points']} points, {report['windows_per_snr']} clean windows, each noisy SNR in "
             f"{report['eval_noise_draws']} noise realisations of them); classifier trained at "
             f"{', '.join(report['train_snr_db'])} ({report['noise_draws']} realisations of each noisy level).", "",
             "| SNR | usable | classifier macro-F1 (fold std) | coverage | accuracy covered | chaotic-vs-regular F1 "
             "| 0–1 test macro-F1 | visual rule macro-F1 | ECE [5–95 %] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, s in report["snr"].items():
        c, z, v, e = s["classifier"], s["zero_one_test"], s["visual_rule"], s["calibration"]
        lines.append(f"| {name} | {s['usable']}/{s['windows']} | {c['macro_f1']:.3f} ({c['macro_f1_fold_std']:.3f}) "
                     f"| {c['coverage']:.2f} | {c['accuracy_covered']:.3f} | {c['chaotic_vs_regular_f1']:.3f} | "
                     f"{z['macro_f1']:.3f} | {v['macro_f1']:.3f} | {e['ece']:.3f} [{e['p05']:.3f}–{e['p95']:.3f}] |")
    z_samples = [s["zero_one_test"]["samples_per_window"] for s in report["snr"].values()]
    lines += ["", f"0–1 test: {max(z_samples):.0f} samples per window (one per estimated mesh period). Visual rule "
                  f"thresholds per fold (dB re mean modulus): {report['visual_rule_threshold_db']}.", "",
              _detectability_markdown(report), "",
              "Abstention (risk–coverage): `unknown` whenever the top probability is under the threshold; coverage, "
              "accuracy on the covered windows, macro-F1 and chaotic-vs-regular F1 (abstentions count as wrong):", "",
              "| SNR | " + " | ".join(f"≥ {t:g}" for t in ABSTENTION_THRESHOLDS) + " |",
              "|---|" + "---|" * len(ABSTENTION_THRESHOLDS)]
    for name, s in report["snr"].items():
        lines.append(f"| {name} | " + " | ".join(
            f"cov {a['coverage']:.2f}, acc {a['accuracy_covered']:.3f}, F1 {a['macro_f1']:.3f}, "
            f"c-v-r {a['chaotic_vs_regular_f1']:.3f}" for a in s["abstention"]) + " |")
    lines += ["", "Period n of the periodic windows classified periodic (true n known): reported when the period "
                  "classifier gives n with probability ≥ 0.8 and, for n > 1, the f_s ± f_mesh/n line stands 10 dB "
                  "above the noise floor (what `classify` prints); the counts of true n → reported n (0: none):", "",
              "| SNR | windows | period reported | correct of reported | true n → reported n: count |",
              "|---|---|---|---|---|"]
    for name, s in report["snr"].items():
        p = s["period"]
        pairs = ", ".join(f"{t}→{r}: {c}" for t, r, c in p["pairs"]) or "–"
        lines.append(f"| {name} | {p['windows']} | {p['reported']} | {p['correct']} | {pairs} |")
    lines += ["", "The chaos floor against the noise: `floor_band_margin_db` (20–400 Hz median over the noise band's, "
                  "dB) per class, percentiles 1 / 5 / 50 / 95 / 99, and the chaotic-vs-regular errors with their "
                  "margin and their point's clean chaos floor (dB re the fundamental):", "",
              "| SNR | " + " | ".join(CLASSES) + " | errors: true→predicted (margin; clean floor) |",
              "|---|" + "---|" * len(CLASSES) + "---|"]
    for name, s in report["snr"].items():
        cf = s["chaos_floor"]
        cells = [" / ".join(f"{v:.2f}" for v in cf["margin_db"][c]) if c in cf["margin_db"] else "–" for c in CLASSES]
        errors = ", ".join(f"{e['true']}→{e['predicted']} ({e['margin_db']:.1f}; "
                           + ("–" if e["clean_floor_db"] is None else f"{e['clean_floor_db']:.1f}") + ")"
                           for e in cf["errors"]) or "none"
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {errors} |")
    lines += ["",
              "Pooled confusion (rows true chaotic, periodic, quasi_periodic; columns + unknown):", ""]
    for name, s in report["snr"].items():
        lines.append(f"- {name}: classifier {s['classifier']['confusion']}, 0–1 {s['zero_one_test']['confusion']}, "
                     f"visual {s['visual_rule']['confusion']}")
    return "\n".join(lines) + "\n"


def write_report(report: dict, out: Path) -> tuple[Path, Path, Path]:
    """evaluation.json, evaluation.md and reliability.png in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    reliability_plot(report["_reliability"], out / "reliability.png")
    public = {k: v for k, v in report.items() if not k.startswith("_")}
    return (*_write_tables(out, "evaluation", public, markdown(report)), out / "reliability.png")


def write_score(report: dict, out: Path) -> tuple[Path, Path]:
    """score.json and score.md (:func:`score`'s) in ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    return _write_tables(out, "score", report, score_markdown(report))


def _write_tables(out: Path, stem: str, report: dict, text: str) -> tuple[Path, Path]:
    """A report as ``stem``.json and its markdown as ``stem``.md."""
    (out / f"{stem}.json").write_text(json.dumps(report, indent=1, default=float) + "\n")
    (out / f"{stem}.md").write_text(text)
    return out / f"{stem}.json", out / f"{stem}.md"
