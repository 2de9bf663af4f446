"""Labelled windows, grouped cross-validation over contiguous cells of the operating-point space, training.

A window's label is its run's simulator ground truth; windows of one run (one operating point) are strongly
alike, and so are runs at neighbouring operating points. So folds never split a point, and group whole
*cells*: each knob that varies is cut into ``cells_per_axis`` runs of consecutive values, a cell is one run per
knob, and sklearn's StratifiedGroupKFold deals the cells to folds keeping each class in every test fold when
the cells allow it.

Datasets are read through :func:`sim.dataset.open_dataset` (``epg dataset``'s format).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.metrics import f1_score
from sklearn.model_selection import StratifiedGroupKFold
from sklearn.pipeline import Pipeline

from monitor.classifier import CLASSES, UNKNOWN, RegimeClassifier, classifier_step, feature_step, split_targets, target
from monitor.feature_ranges import feature_ranges
from monitor.window import Window
from sim.params import OperatingPoint
from sim.sensor import SensorModel

#: Training SNRs (None: clean) and noise realisations per noisy level (under ≈ 35 dB the quality gate refuses a
#: window: too noisy). Each level weighs the same in the fit (:func:`level_weights`), however many draws it has.
TRAIN_SNR_DB: tuple[float | None, ...] = (None, 70.0, 50.0)
NOISE_DRAWS = 3

#: The numeric operating-point fields a cell may be cut along (those that vary in a dataset); model choices
#: (strings, switches) are not a place in the operating space.
OPERATING_FIELDS = tuple(f.name for f in fields(OperatingPoint) if f.default is None
                         or (isinstance(f.default, int | float) and not isinstance(f.default, bool)))


class StoredWindows(Sequence[Window]):
    """A dataset's windows read from its store when asked for (rows ``rows`` of the manifest, each its first
    ``n_samples`` if given), never held: the default dataset at 16 s is 13 GB of float32 on disk, twice that as
    the float64 windows the feature step reads."""

    def __init__(self, ds, rows: np.ndarray, n_samples: int | None = None):
        self.ds, self.rows, self.n_samples = ds, np.asarray(rows, dtype=int), n_samples

    def __len__(self) -> int:
        return self.rows.size

    def __getitem__(self, i):
        if isinstance(i, slice):
            return StoredWindows(self.ds, self.rows[i], self.n_samples)
        return Window(*self.ds.signals(int(self.rows[i]), self.n_samples), self.ds.asset)


class NoisyWindows(Sequence[Window]):
    """Windows made when read: item i is ``source[index[i]]``, with the sensor model's white noise at
    ``snr_db[i]`` where that is a number (:func:`with_noise`, seed ``seeds[i]``; NaN: the window as it is). Never
    held: a training set of 16 s records at two SNRs in three draws each is six times the clean windows' memory
    (about 20 GB for the default dataset), where the feature step needs one window at a time. Reading an item
    twice gives the same samples."""

    def __init__(self, source: Sequence[Window], index: np.ndarray, snr_db: np.ndarray,
                 seeds: Sequence[tuple[int, ...] | None]):
        index, snr_db = np.asarray(index, dtype=int), np.asarray(snr_db, dtype=float)
        if not index.size == snr_db.size == len(seeds):
            raise ValueError(f"{index.size} windows, {snr_db.size} SNRs, {len(seeds)} seeds")
        self.source, self.index, self.snr_db, self.seeds = source, index, snr_db, list(seeds)

    @classmethod
    def of(cls, windows: Sequence[Window]) -> NoisyWindows:
        """``windows`` as they are (a NoisyWindows stays itself)."""
        if isinstance(windows, NoisyWindows):
            return windows
        return cls(windows, np.arange(len(windows)), np.full(len(windows), np.nan), [None] * len(windows))

    def __len__(self) -> int:
        return self.index.size

    def __getitem__(self, i):
        if isinstance(i, slice):
            return self.take(np.arange(len(self))[i])
        w, snr = self.source[int(self.index[i])], self.snr_db[i]
        return w if np.isnan(snr) else with_noise(w, float(snr), self.seeds[i])

    def take(self, index: np.ndarray) -> NoisyWindows:
        """The windows at positions ``index``, still made when read."""
        index = np.asarray(index, dtype=int)
        return NoisyWindows(self.source, self.index[index], self.snr_db[index], [self.seeds[i] for i in index])

    def with_noise(self, snr_db: float, seeds: Sequence[tuple[int, ...]]) -> NoisyWindows:
        """These (clean) windows with noise at ``snr_db``, window i seeded by ``seeds[i]``."""
        if not np.all(np.isnan(self.snr_db)):
            raise ValueError("noise is added to clean windows only")
        return NoisyWindows(self.source, self.index, np.full(len(self), float(snr_db)), seeds)


def take(windows: Sequence[Window], index: np.ndarray) -> Sequence[Window]:
    """``windows`` at positions ``index`` (a :class:`NoisyWindows` stays one, nothing read)."""
    return windows.take(index) if isinstance(windows, NoisyWindows) else [windows[i] for i in index]


def chain(parts: Sequence[Sequence[Window]]) -> Sequence[Window]:
    """Window sequences one after another; a :class:`NoisyWindows` if any part is one. Nothing is read when the
    parts share one source (the parts of one dataset's :class:`LabelledWindows`) or their sources are lists."""
    if not any(isinstance(p, NoisyWindows) for p in parts):
        return [w for p in parts for w in p]
    lazy = [NoisyWindows.of(p) for p in parts]
    sources = list({id(p.source): p.source for p in lazy}.values())
    if len(sources) == 1:
        source, offsets = sources[0], [0] * len(lazy)
    else:  # several sources: one list of their windows (references for list sources)
        source = [w for s in sources for w in s]
        start = dict(zip(map(id, sources), np.cumsum([0, *map(len, sources)]).tolist(), strict=False))
        offsets = [start[id(p.source)] for p in lazy]
    return NoisyWindows(source, np.concatenate([p.index + o for p, o in zip(lazy, offsets, strict=True)]),
                        np.concatenate([p.snr_db for p in lazy]), [x for p in lazy for x in p.seeds])


@dataclass(frozen=True)
class LabelledWindows:
    """Windows with their targets (:func:`monitor.classifier.target`), operating-point ids, SNR (NaN clean),
    and the operating point of each (field → array) for the cells."""

    windows: Sequence[Window]
    targets: np.ndarray
    points: np.ndarray
    snr_db: np.ndarray
    operating: dict[str, np.ndarray]
    source_hash: str = ""

    def __len__(self) -> int:
        return len(self.windows)

    @property
    def regimes(self) -> np.ndarray:
        return split_targets(self.targets)[0]

    def subset(self, index: np.ndarray) -> LabelledWindows:
        index = np.asarray(index, dtype=int)
        return LabelledWindows(take(self.windows, index), self.targets[index], self.points[index],
                               self.snr_db[index], {k: v[index] for k, v in self.operating.items()},
                               self.source_hash)

    def at_snr(self, snr_db: float | None, seed: int = 0, draw: int = 0) -> LabelledWindows:
        """The windows at ``snr_db`` (None: clean): the dataset's own where it has any, else its clean windows
        with the sensor model's white noise at that SNR on current and voltage (seeded per window). ``draw`` ≥ 1:
        another noise realisation of the clean windows (seeded by the draw too), never the dataset's own. The
        noisy copies are :class:`NoisyWindows`: made when read."""
        if snr_db is None:
            return self.subset(np.flatnonzero(np.isnan(self.snr_db)))
        own = np.flatnonzero(np.isclose(self.snr_db, snr_db))
        if own.size and draw == 0:
            return self.subset(own)
        clean = self.subset(np.flatnonzero(np.isnan(self.snr_db)))
        extra = (draw,) if draw else ()
        noisy = NoisyWindows.of(clean.windows).with_noise(
            snr_db, [(seed, i, int(round(snr_db * 1000)), *extra) for i in range(len(clean))])
        return LabelledWindows(noisy, clean.targets, clean.points, np.full(len(clean), float(snr_db)),
                               clean.operating, clean.source_hash)


def with_noise(window: Window, snr_db: float, seed: Sequence[int] | int) -> Window:
    """``window`` with the sensor model's white noise at ``snr_db`` (fundamental over noise in 0 to fs/2)."""
    sensor = SensorModel(fs_hz=window.fs_hz, window_s=window.duration_s, current_snr_db=snr_db,
                         voltage_snr_db=None if window.voltage_v is None else snr_db)
    draws = {"start_sample": 0, "noise_seed": int(np.random.default_rng(seed).integers(0, 2**63 - 1)),
             "current_gain": [1.0] * 3, "current_offset_a": [0.0] * 3, "voltage_gain": [1.0] * 3,
             "voltage_offset_v": [0.0] * 3}
    phases = window.phases
    current = phases if phases.shape[1] == 3 else np.repeat(phases, 3, axis=1)
    sw = sensor.replay(current, window.voltage_v, window.fs_hz, draws)
    cur = sw.current_a if phases.shape[1] == 3 else sw.current_a[:, 0]
    return Window(cur, sw.voltage_v, window.fs_hz, window.asset, window.speed_rpm)


def cells(operating: dict[str, np.ndarray], cells_per_axis: int = 4) -> np.ndarray:
    """Cell id of each row: every field that varies cut into ``cells_per_axis`` runs of consecutive distinct
    values (so a sweep's neighbours share a cell), combined over the fields."""
    ids = np.zeros(len(next(iter(operating.values()))), dtype=np.int64)
    for name in sorted(operating):
        values = np.asarray(operating[name], dtype=float)
        distinct = np.unique(values[np.isfinite(values)])
        if distinct.size < 2:
            continue
        edges = distinct[np.linspace(0, distinct.size, cells_per_axis + 1).astype(int)[1:-1]]
        ids = ids * cells_per_axis + np.searchsorted(edges, np.nan_to_num(values, nan=-np.inf), side="right")
    return ids


def grouped_folds(data: LabelledWindows, n_folds: int = 5, cells_per_axis: int = 4,
                  seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """(train, test) indices of grouped k-fold over cells; fewer folds if there are fewer cells."""
    groups = cells(data.operating, cells_per_axis)
    n = min(n_folds, np.unique(groups).size)
    if n < 2:
        raise ValueError(f"grouped cross-validation needs at least 2 cells of operating points, got {n}")
    cv = StratifiedGroupKFold(n_splits=n, shuffle=True, random_state=seed)
    return list(cv.split(np.zeros(len(data)), data.regimes, groups))


@dataclass(frozen=True)
class CrossValidation:
    """Out-of-fold results: ``fold`` of each window (its test fold), and per window the held-out probabilities
    (columns ``classes``) and label of the model trained on the other folds."""

    fold: np.ndarray
    classes: np.ndarray
    proba: np.ndarray
    predicted: np.ndarray


def training_set(data: LabelledWindows, snr_levels: Sequence[float | None], seed: int = 0,
                 noise_draws: int = 1) -> LabelledWindows:
    """The trainable windows at each SNR level, ``noise_draws`` realisations of each noisy one (the clean ones
    once), concatenated: the model learns what noise does to features, and near the noise floor — where one
    realisation of a window's floor scatters by a few tenths of a dB, as much as the evidence it carries — from
    more than one draw."""
    if noise_draws < 1:
        raise ValueError(f"noise_draws must be >= 1, got {noise_draws}")
    parts = [data.at_snr(s, seed, d) for s in snr_levels for d in range(1 if s is None else noise_draws)]
    return LabelledWindows(chain([p.windows for p in parts]), np.concatenate([p.targets for p in parts]),
                           np.concatenate([p.points for p in parts]), np.concatenate([p.snr_db for p in parts]),
                           {k: np.concatenate([p.operating[k] for p in parts]) for k in data.operating},
                           data.source_hash)


def level_weights(snr_db: np.ndarray) -> np.ndarray:
    """Sample weights giving each SNR level (NaN: clean) the same total weight, the mean level's row count: more
    noise draws of a level add realisations of its windows, not weight against the others (unweighted, three
    draws at 50 dB cost a point of macro-F1 on the clean windows)."""
    level = np.where(np.isnan(snr_db), -np.inf, snr_db)
    values, index, counts = np.unique(level, return_inverse=True, return_counts=True)
    return (len(level) / values.size) / counts[index]


def fit_head(model: Pipeline, X: np.ndarray, data: LabelledWindows) -> RegimeClassifier:
    """Fit ``model``'s classifier step (in place) on feature rows ``X`` of ``data``, weighted by
    :func:`level_weights`; returns the step."""
    return classifier_step(model).fit(X, data.targets, sample_weight=level_weights(data.snr_db))


def cross_validate(model: Pipeline, data: LabelledWindows, features: np.ndarray,
                   folds: list[tuple[np.ndarray, np.ndarray]]) -> CrossValidation:
    """Fit the classifier part of ``model`` (a clone) on each fold's training rows of precomputed ``features``
    (the feature step is stateless) and predict its test rows."""
    fold = np.full(len(data), -1)
    classes = output_classes(data.regimes)
    proba, predicted = np.zeros((len(data), classes.size)), np.empty(len(data), dtype=object)
    for k, (train, test) in enumerate(folds):
        head = fit_head(clone(model), features[train], data.subset(train))
        proba[np.ix_(test, columns(head.classes_, classes))] = head.predict_proba(features[test])
        predicted[test] = head.predict(features[test])
        fold[test] = k
    return CrossValidation(fold, classes, proba, predicted)


def output_classes(regimes: np.ndarray) -> np.ndarray:
    """The classifier's output columns for a dataset: its regimes, then ``unknown`` (a fold's model may lack a
    class its training folds did not have)."""
    return np.array([*(c for c in CLASSES if np.any(regimes == c)), UNKNOWN], dtype=object)


def columns(have: np.ndarray, want: np.ndarray) -> np.ndarray:
    """Positions in ``want`` of the classes ``have``."""
    return np.array([int(np.flatnonzero(want == c)[0]) for c in have])


def macro_f1(true: np.ndarray, predicted: np.ndarray) -> float:
    """Macro-F1 over the regime classes present in ``true``; ``unknown`` counts as a wrong answer."""
    labels = [c for c in CLASSES if np.any(true == c)]
    return float(f1_score(true, predicted, labels=labels, average="macro", zero_division=0))


def training_features(model: Pipeline, data: LabelledWindows, *,
                      snr_levels: Sequence[float | None] = TRAIN_SNR_DB, noise_draws: int = NOISE_DRAWS,
                      seed: int = 0) -> tuple[LabelledWindows, np.ndarray]:
    """The windows ``model`` is trained on (:func:`training_set` of ``data``) and their feature rows from its
    feature step (stateless: the same rows whether the model is fitted or not)."""
    full = training_set(data, snr_levels, seed, noise_draws)
    return full, feature_step(model).fit(full.windows).transform(full.windows)


def training_feature_ranges(model: Pipeline, features: np.ndarray) -> dict:
    """The card's feature ranges (:func:`monitor.feature_ranges.feature_ranges`) of the training windows' feature
    rows ``features`` (:func:`training_features`), named by ``model``'s feature step."""
    return feature_ranges(features, feature_step(model).get_feature_names_out())


@dataclass(frozen=True)
class Trained:
    """What :func:`train` gives the card: the metrics (macro-F1 per fold, mean and spread, the fold layout) and the
    training set's feature ranges."""

    metrics: dict
    feature_ranges: dict


def train(model: Pipeline, data: LabelledWindows, *, snr_levels: Sequence[float | None] = TRAIN_SNR_DB,
          noise_draws: int = NOISE_DRAWS, n_folds: int = 5, cells_per_axis: int = 4, seed: int = 0) -> Trained:
    """Grouped CV of ``model`` on ``data`` at ``snr_levels`` (``noise_draws`` realisations of each noisy level),
    then the fit on all of it (``model`` is fitted in place). Returns the metrics and the training set's feature
    ranges."""
    full, features = training_features(model, data, snr_levels=snr_levels, noise_draws=noise_draws, seed=seed)
    folds = grouped_folds(full, n_folds, cells_per_axis, seed)
    cv = cross_validate(model, full, features, folds)
    regimes = full.regimes
    per_fold = [macro_f1(regimes[test], cv.predicted[test]) for _, test in folds]
    fit_head(model, features, full)  # the same step objects: fits ``model`` (its feature step is stateless)
    return Trained({
        "cv": {"folds": len(folds), "cells_per_axis": cells_per_axis, "snr_levels_db": _snr_names(snr_levels),
               "noise_draws": noise_draws,
               "macro_f1_per_fold": per_fold, "macro_f1_mean": float(np.mean(per_fold)),
               "macro_f1_std": float(np.std(per_fold)),
               "test_classes_per_fold": [sorted(set(regimes[test])) for _, test in folds]},
        "windows": len(full), "points": int(np.unique(full.points).size),
        "windows_per_class": {c: int(np.sum(regimes == c)) for c in CLASSES},
    }, training_feature_ranges(model, features))


def _snr_names(levels: Sequence[float | None]) -> list[str | float]:
    return ["clean" if s is None else float(s) for s in levels]


# --- the dataset contract ---------------------------------------------------------------------------------------

def dataset_hash(ds) -> str:
    """SHA-256 over a dataset's description, manifest and signal arrays (their values, not their files' bytes)."""
    digest = hashlib.sha256()
    digest.update(json.dumps(ds.description, sort_keys=True, default=str).encode())
    digest.update(ds.manifest.to_csv(index=False).encode())
    for name in ("current_a", "voltage_v"):
        digest.update(name.encode())
        digest.update(np.ascontiguousarray(getattr(ds, name)[...]).tobytes())
    return digest.hexdigest()


def dataset_windows(ds, rows: Sequence[int] | np.ndarray, record_s: float | None = None) -> StoredWindows:
    """The :class:`monitor.window.Window` of each manifest row (positions, or a boolean mask such as
    ``ds.trainable``) of a :class:`sim.dataset.Dataset`, read when asked for; with ``record_s``, each window's
    first ``record_s`` only, read as such (what a monitor that listened that long would have). ValueError for a
    window shorter."""
    rows = np.asarray(rows)
    rows = np.flatnonzero(rows) if rows.dtype == bool else rows.astype(int)
    n_window, n = int(ds.current_a.shape[1]), None
    if record_s is not None and rows.size:
        fs_hz = float(ds.manifest["fs_hz"].iloc[rows[0]])  # the window rate: one per dataset
        n = int(round(record_s * fs_hz))
        if not 2 <= n <= n_window:
            raise ValueError(f"a {record_s:g} s record: the windows are {n_window / fs_hz:g} s long at {fs_hz:g} Hz")
    return StoredWindows(ds, rows, n)


def labelled_from_dataset(path: Path, record_s: float | None = None) -> LabelledWindows:
    """The trainable windows of a dataset (:func:`sim.dataset.open_dataset`) as :class:`LabelledWindows`; with
    ``record_s``, each cut to its first ``record_s`` as it is read (:func:`dataset_windows`)."""
    from sim.dataset import open_dataset

    ds = open_dataset(path)
    rows = np.flatnonzero(ds.trainable)
    m = ds.manifest.iloc[rows]
    periods = m["period"].to_numpy(dtype=float, na_value=np.nan)
    targets = np.array([target(r, None if not np.isfinite(p) else int(p))
                        for r, p in zip(m["regime"], periods, strict=True)], dtype=object)
    operating = {f: m[f].to_numpy(dtype=float, na_value=np.nan) for f in OPERATING_FIELDS if f in m.columns}
    return LabelledWindows(NoisyWindows.of(dataset_windows(ds, rows, record_s)), targets,
                           m["point_id"].astype(str).to_numpy(dtype=object),
                           m["snr_db"].to_numpy(dtype=float, na_value=np.nan), operating, dataset_hash(ds))
