"""The regime classifier: gate and plausibility flow through, unknown, determinism, model files, grouped CV."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import skops.io as sio
from labelled import damping_sweep, labelled_windows, write_dataset
from lightgbm import LGBMClassifier
from sklearn.base import BaseEstimator, TransformerMixin
from sklearn.ensemble import HistGradientBoostingClassifier

from epg.cli import main
from monitor.classifier import (
    CLASSES,
    TRUSTED_TYPES,
    UNKNOWN,
    RegimeClassifier,
    WindowFeatures,
    classifier_step,
    classify_window,
    feature_step,
    load_model,
    make_model,
    model_hash,
    reported_period,
    save_model,
    split_targets,
    target,
)
from monitor.evaluate import _period_scores
from monitor.model_card import model_card, write_card
from monitor.training import (
    NoisyWindows,
    StoredWindows,
    cells,
    dataset_windows,
    grouped_folds,
    labelled_from_dataset,
    level_weights,
    macro_f1,
    training_set,
    with_noise,
)
from monitor.window import Window
from sim.dataset import open_dataset
from sim.params import OperatingPoint

#: Two points per regime (what label_run calls them on short records, paper preset): chaos and period-2 in the
#: damping sweep at 15 µm wear, quasi-periodic at ζ 0.115 (15 and 12 µm), period-1 at high load.
POINTS = [*damping_sweep([0.05, 0.08]), *damping_sweep([0.115]), *damping_sweep([0.115], wear_um=12.0),
          *damping_sweep([0.15, 0.19]), OperatingPoint(current_a=42.0), OperatingPoint(current_a=46.0)]


def small_model(seed: int = 0):
    """The default estimator (LightGBM) sized for a handful of windows."""
    return make_model(LGBMClassifier(n_estimators=30, num_leaves=7, min_child_samples=1, deterministic=True,
                                     force_row_wise=True, n_jobs=1, verbose=-1), seed=seed)


@pytest.fixture(scope="module")
def labelled():
    return labelled_windows(POINTS, windows_per_point=2)


@pytest.fixture(scope="module")
def held_out(labelled):
    """(train indices, test indices): the last window of each point held out."""
    test = np.array([i for i in range(len(labelled)) if i % 2 == 1])
    return np.setdiff1d(np.arange(len(labelled)), test), test


@pytest.fixture(scope="module")
def fitted(labelled, held_out):
    train, _ = held_out
    data = labelled.subset(train)
    return small_model().fit(data.windows, data.targets)


@pytest.fixture(scope="module")
def model_file(fitted, labelled, tmp_path_factory):
    path = tmp_path_factory.mktemp("model") / "m.skops"
    save_model(fitted, path)
    w = labelled.windows[0]
    write_card(model_card(fitted, asset=w.asset, fs_hz=w.fs_hz, window_s=w.duration_s, dataset="in-memory",
                          dataset_hash="", metrics={}, seed=0), path.with_suffix(".card.json"))
    return path


def test_targets_round_trip():
    regimes, periods = split_targets([target("periodic", 2), target("chaotic"), target("periodic", None)])
    assert list(regimes) == ["periodic", "chaotic", "periodic"] and list(periods) == [2, 0, 0]


def test_labelled_set_has_every_class(labelled):
    assert set(labelled.regimes) == set(CLASSES)


def test_classifies_held_out_simulated_windows(fitted, labelled, held_out):
    """Held-out windows (another start in each labelled run): never a wrong class; a tiny model may abstain on
    a chaotic window, whose features vary from window to window, but must classify most of them."""
    _, test = held_out
    preds = {int(i): classify_window(fitted, labelled.windows[i]) for i in test}
    regimes = split_targets(labelled.targets)[0]
    wrong = [i for i, p in preds.items() if p.status == "classified" and p.label != regimes[i]]
    assert not wrong
    assert sum(p.status == "classified" for p in preds.values()) >= len(test) - 2
    chaotic = [p for i, p in preds.items() if regimes[i] == "chaotic" and p.status == "classified"]
    assert chaotic, "no held-out chaotic window classified"
    p = chaotic[0]
    assert p.label == "chaotic" and p.quality.ok and p.plausibility.ok
    assert set(p.probabilities) == {*CLASSES, UNKNOWN} and p.probabilities[UNKNOWN] == 0.0
    assert sum(p.probabilities.values()) == pytest.approx(1.0)
    assert p.period is None


def test_quality_refusal_flows_through(fitted, labelled):
    w = labelled.windows[0]
    short = Window(w.current_a[:2000], w.voltage_v[:2000], w.fs_hz, w.asset)
    p = classify_window(fitted, short)
    assert (p.label, p.status) == (UNKNOWN, "refused")
    assert "too_short" in p.quality.codes and "too_short" in [r.code for r in p.reasons]
    assert p.probabilities[UNKNOWN] == 1.0 and p.period is None


def implausible_windows(asset) -> dict[str, Window]:
    fs, n = 10000.0, 10000
    t = np.arange(n)[:, None] / fs
    shifts = np.array([0.0, -2 * np.pi / 3, 2 * np.pi / 3])
    rng = np.random.default_rng(3)
    return {
        "white_noise": Window(20 * rng.standard_normal((n, 3)), None, fs, asset),
        "dc": Window(np.full((n, 3), 15.0), None, fs, asset),
        "square_wave": Window(20 * np.sign(np.sin(2 * np.pi * 50 * t + shifts)), None, fs, asset),
        "wrong_supply_frequency": Window(20 * np.sin(2 * np.pi * 60 * t + shifts), None, fs, asset),
    }


@pytest.mark.parametrize("kind", ["white_noise", "dc", "square_wave", "wrong_supply_frequency"])
def test_implausible_windows_are_unknown(fitted, asset, kind):
    p = classify_window(fitted, implausible_windows(asset)[kind])
    assert p.label == UNKNOWN and p.status in ("refused", "implausible") and p.reasons
    assert p.probabilities[UNKNOWN] == 1.0
    assert fitted.predict([implausible_windows(asset)[kind]])[0] == UNKNOWN


def test_gated_rows_are_unknown_and_low_confidence_abstains():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((40, 3))
    y = np.where(X[:, 0] > 0, "chaotic", "periodic:1")
    clf = RegimeClassifier(HistGradientBoostingClassifier(max_iter=5), min_probability=0.5).fit(X, y)
    rows = np.vstack([np.full(3, np.nan), X[:2]])
    assert list(clf.predict_proba(rows)[0]) == [0.0, 0.0, 1.0]
    assert clf.predict(rows)[0] == UNKNOWN and clf.predict(rows)[1] != UNKNOWN
    assert clf.set_params(min_probability=1.01).predict(rows[1:2])[0] == UNKNOWN
    assert list(clf.predict_period(rows)[0]) == [0, 1, 1]


def test_incommensurate_line_feature(make_window):
    fe = WindowFeatures()
    names = list(fe.get_feature_names_out())
    prominence = names.index("envelope_incommensurate_prominence_db")
    at_rational = fe.transform([make_window(am={0.5: 1e-3}, snr_db=80.0)])[0, prominence]
    at_irrational = fe.transform([make_window(am={0.41: 1e-3}, snr_db=80.0)])[0, prominence]
    assert at_rational < 20 and at_irrational > at_rational + 30


def test_same_data_and_seed_give_the_same_model(labelled, held_out, fitted):
    train, test = held_out
    data = labelled.subset(train)
    again = small_model().fit(data.windows, data.targets)
    windows = [labelled.windows[i] for i in test]
    assert model_hash(again) == model_hash(fitted)
    assert np.array_equal(again.predict_proba(windows), fitted.predict_proba(windows))
    other = small_model()
    classifier_step(other).set_params(min_probability=0.6)
    other.fit(data.windows, data.targets)
    assert model_hash(other) != model_hash(fitted)


def test_lightgbm_answers_through_its_booster_with_its_own_probabilities(fitted, labelled):
    clf = classifier_step(fitted)
    X = feature_step(fitted).transform(labelled.windows)
    usable = ~np.all(np.isnan(X), axis=1)
    assert usable.sum() >= 10
    np.testing.assert_array_equal(clf.predict_proba(X)[usable, :-1], clf.estimator_.predict_proba(X[usable]))


def test_model_file_round_trip(model_file, fitted, labelled):
    assert set(sio.get_untrusted_types(file=model_file)) <= set(TRUSTED_TYPES)
    loaded = load_model(model_file)
    assert model_hash(loaded) == model_hash(fitted)
    assert np.array_equal(loaded.predict_proba(labelled.windows[:4]), fitted.predict_proba(labelled.windows[:4]))


class Sneaky(TransformerMixin, BaseEstimator):
    def fit(self, X, y=None):
        return self

    def transform(self, X):
        return X


def test_untrusted_type_is_refused(fitted, tmp_path):
    path = tmp_path / "sneaky.skops"
    sio.dump({"model": fitted, "extra": Sneaky()}, path)
    with pytest.raises(sio.exceptions.UntrustedTypesFoundException):
        load_model(path)


def test_cells_are_runs_of_consecutive_values():
    ids = cells({"damping_ratio": np.array([8, 1, 2, 3, 4, 5, 6, 7.0]), "wear_um": np.full(8, 15.0)}, 4)
    assert list(ids) == [3, 0, 0, 1, 1, 2, 2, 3]


def test_grouped_folds_never_split_a_point(labelled):
    folds = grouped_folds(labelled, n_folds=3, cells_per_axis=4)
    seen = {}
    for k, (train, test) in enumerate(folds):
        assert not set(labelled.points[train]) & set(labelled.points[test])
        for p in labelled.points[test]:
            assert seen.setdefault(p, k) == k
    assert set(seen) == set(labelled.points)


def test_classify_cli_run_folder(model_file, sim_runs, tmp_path, capsys):
    """A simulated run folder (20 kHz, decimated to the model's 10 kHz) at a point the labeller calls chaotic:
    classified chaotic, as its JSON says."""
    run = sim_runs["chaotic"]
    folder = tmp_path / "run"
    folder.mkdir()
    np.savez(folder / "signals.npz", i_abc_a=run.i_abc_a, v_ll_v=run.v_ll_v, fs_hz=run.fs_hz)
    assert main(["classify", "--model", str(model_file), str(folder), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert (out["label"], out["status"]) == ("chaotic", "classified") and out["quality"]["ok"], out
    assert set(out["probabilities"]) == {*CLASSES, UNKNOWN} and out["period"] is None
    # epg simulate's meta.json says the record was not stationary: the answer stands, with a warning
    (folder / "meta.json").write_text(json.dumps({"stationarity": {"stationary": False, "block_verdict": "settling"}}))
    assert main(["classify", "--model", str(model_file), str(folder), "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["label"] == "chaotic"
    assert "not stationary (block verdict settling)" in captured.err


def test_classify_cli_npy_with_fs(model_file, labelled, tmp_path, capsys):
    w = labelled.windows[0]
    path = tmp_path / "w.npy"
    np.save(path, np.hstack([w.current_a, w.voltage_v]))
    assert main(["classify", "--model", str(model_file), str(path), "--fs", "10000"]) == 0
    text = capsys.readouterr().out
    assert "label: chaotic" in text and "quality: ok" in text and "period: none" in text


@pytest.mark.parametrize("case", ["missing", "wrong_shape", "no_fs", "bad_wav", "bad_suffix", "no_model"])
def test_classify_cli_bad_input(case, model_file, tmp_path, capsys):
    path = tmp_path / {"wrong_shape": "w.npy", "no_fs": "w.npy", "bad_wav": "w.wav", "bad_suffix": "w.txt"}.get(
        case, "missing.npy")
    if case in ("wrong_shape", "no_fs"):
        np.save(path, np.zeros((10000, 2 if case == "wrong_shape" else 3)))
    elif case in ("bad_wav", "bad_suffix"):
        path.write_bytes(b"not a recording")
    model = tmp_path / "none.skops" if case == "no_model" else model_file
    args = ["classify", "--model", str(model), str(path)] + (["--fs", "10000"] if case == "wrong_shape" else [])
    assert main(args) == 2
    assert "error" in capsys.readouterr().err


def test_score_refuses_a_dataset_of_another_window(model_file, labelled, tmp_path, capsys):
    ds = write_dataset(tmp_path / "ds", labelled)
    model = tmp_path / "m.skops"
    shutil.copy(model_file, model)
    card = json.loads(model_file.with_suffix(".card.json").read_text())
    model.with_suffix(".card.json").write_text(json.dumps({**card, "sample_rate_hz": 20000.0}))
    assert main(["score", "--dataset", str(ds), "--model", str(model)]) == 2
    assert "the model takes 1 s at 20000 Hz" in capsys.readouterr().err
    assert main(["score", "--dataset", str(tmp_path / "nothing"), "--model", str(model_file)]) == 2
    capsys.readouterr()
    for record_s, why in (("2", "a 2 s record: the windows are 1 s long"), ("0.5", "the model takes 1 s")):
        assert main(["score", "--dataset", str(ds), "--model", str(model_file), "--record-s", record_s]) == 2
        assert why in capsys.readouterr().err


def test_dataset_reader(labelled, tmp_path):
    back = labelled_from_dataset(write_dataset(tmp_path / "ds", labelled))
    assert list(back.targets) == list(labelled.targets) and list(back.points) == list(labelled.points)
    assert np.allclose(back.windows[3].current_a, labelled.windows[3].current_a, rtol=1e-6)
    assert back.windows[3].asset == labelled.windows[3].asset and len(back.source_hash) == 64
    ds = open_dataset(tmp_path / "ds")
    by_mask = dataset_windows(ds, ds.trainable)
    assert len(by_mask) == len(labelled.windows) and len(dataset_windows(ds, [0, 2])) == 2
    np.testing.assert_array_equal(dataset_windows(ds, [2])[0].voltage_v, by_mask[2].voltage_v)
    assert main(["train", "--dataset", str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 2


def test_dataset_reader_reads_the_first_seconds_asked_for(labelled, tmp_path):
    """``record_s`` reads each window's first samples only, the same values as the whole window's; a record longer
    than the windows, or under two samples, is refused with the windows' length; windows are read when asked for
    (nothing held: a StoredWindows in a NoisyWindows)."""
    path = write_dataset(tmp_path / "ds", labelled)
    whole, short = labelled_from_dataset(path), labelled_from_dataset(path, 0.25)
    assert isinstance(short.windows, NoisyWindows) and isinstance(short.windows.source, StoredWindows)
    assert short.windows[3].n_samples == 2500 and short.windows[3].duration_s == 0.25
    np.testing.assert_array_equal(short.windows[3].current_a, whole.windows[3].current_a[:2500])
    np.testing.assert_array_equal(short.windows[3].voltage_v, whole.windows[3].voltage_v[:2500])
    for record_s in (1.5, 0.0001, -1.0):
        with pytest.raises(ValueError, match="the windows are 1 s long at 10000 Hz"):
            labelled_from_dataset(path, record_s)


def test_noisy_copies_are_made_when_read_and_are_the_eager_ones(labelled):
    """A noisy level's windows are made as they are read, each the same samples every time and the same as
    :func:`with_noise` of its clean window with its seed; subsets and chains of them stay lazy and keep each
    window's seed (the cross-validation reads a training set's windows in several passes)."""
    full = training_set(labelled, (None, 60.0), seed=5, noise_draws=2)
    n = len(labelled.at_snr(None))
    assert isinstance(full.windows, NoisyWindows)
    again = full.windows[n + 1]
    np.testing.assert_array_equal(again.phases, full.windows[n + 1].phases)
    np.testing.assert_array_equal(again.phases, with_noise(labelled.windows[1], 60.0, (5, 1, 60000)).phases)
    part = full.subset(np.array([0, n + 1, 2 * n + 1]))
    assert isinstance(part.windows, NoisyWindows) and len(part) == 3
    np.testing.assert_array_equal(part.windows[0].phases, labelled.windows[0].phases)
    np.testing.assert_array_equal(part.windows[1].phases, again.phases)
    np.testing.assert_array_equal(part.windows[2].phases, full.windows[2 * n + 1].phases)
    np.testing.assert_array_equal(part.windows[1:][0].phases, again.phases)
    with pytest.raises(ValueError, match="clean windows only"):
        full.windows.with_noise(50.0, [None] * len(full))


@pytest.mark.slow
def test_train_evaluate_classify_commands(labelled, tmp_path, capsys):
    ds = write_dataset(tmp_path / "ds", labelled)
    models = tmp_path / "models"
    assert main(["train", "--dataset", str(ds), "--out", str(models), "--folds", "2"]) == 0
    card = json.loads((models / "default.card.json").read_text())
    assert card["classes"] == [*CLASSES, UNKNOWN] and card["sample_rate_hz"] == 10000.0
    assert len(card["metrics"]["cv"]["macro_f1_per_fold"]) == 2 and "never validated" in card["validity"][0]
    assert card["model_hash"] == model_hash(load_model(models / "default.skops"))
    ranges = card["feature_ranges"]  # over the training windows (clean, 70 and 50 dB in three draws each)
    assert list(ranges["ranges"]) == card["features"] and ranges["percentiles"] == [0.5, 99.5]
    assert 0 < ranges["windows"] <= card["metrics"]["windows"]
    assert all(lo <= hi for lo, hi in filter(None, ranges["ranges"].values()))
    # an older card without them gets the same ranges from its dataset: by its hash, or (a regenerated dataset
    # whose description differs) by the model fitted again on it being the card's; another dataset is refused
    card_file = models / "default.card.json"
    older = {k: v for k, v in card.items() if k != "feature_ranges"}
    card_file.write_text(json.dumps(older))

    def added(*flags: str) -> dict | None:
        command = ["feature-ranges", "--model", str(models / "default.skops"), "--dataset", str(ds), *flags]
        return json.loads(card_file.read_text())["feature_ranges"] if main(command) == 0 else None

    def core(r: dict) -> dict:
        return {k: r[k] for k in ("percentiles", "windows", "ranges")}

    got = added()
    assert core(got) == ranges and got["verified"] == "dataset_hash"
    card_file.write_text(json.dumps({**older, "dataset_hash": "0" * 64}))
    assert added() is None and "--refit" in capsys.readouterr().err
    got = added("--refit")
    assert core(got) == ranges and got["verified"] == "model_hash"
    card_file.write_text(json.dumps({**older, "dataset_hash": "0" * 64, "model_hash": "1" * 64}))
    assert added("--refit") is None and "not the windows the model was trained on" in capsys.readouterr().err
    got = added("--refit", "--unverified")
    assert core(got) == ranges and got["verified"] is None and got["note"].startswith("unverified: ")
    card_file.write_text(json.dumps(card))
    assert main(["evaluate", "--dataset", str(ds), "--model", str(models / "default.skops"), "--bootstrap", "20"]) == 0
    report = json.loads((models / "evaluation" / "evaluation.json").read_text())
    assert set(report["snr"]) == {"clean", "70 dB", "50 dB", "30 dB"}
    assert report["snr"]["30 dB"]["usable"] == 0  # the gate refuses: the floor is above -70 dB
    clean = report["snr"]["clean"]
    coverage = [a["coverage"] for a in clean["abstention"]]
    assert len(coverage) == 5 and coverage == sorted(coverage, reverse=True)  # a higher threshold covers less
    assert clean["abstention"][0]["macro_f1"] == pytest.approx(clean["classifier"]["macro_f1"])  # 0.5: the model's
    errors = clean["chaos_floor"]["errors"]
    assert (len(errors) == 0) == (clean["classifier"]["chaotic_vs_regular_f1"] == 1.0)
    assert all(e["true"] != e["predicted"] and "chaotic" in (e["true"], e["predicted"]) for e in errors)
    period = clean["period"]  # the held-out periods reported for the windows classified periodic
    assert period["correct"] <= period["reported"] <= period["windows"]
    assert sum(count for *_, count in period["pairs"]) == period["windows"]
    assert (models / "evaluation" / "reliability.png").stat().st_size > 0
    assert "| clean |" in capsys.readouterr().out
    # score: the fitted model as it is, here on its own training windows (in-sample, so nothing is refitted)
    assert main(["score", "--dataset", str(ds), "--model", str(models / "default.skops"), "--bootstrap", "20"]) == 0
    scored = json.loads((models / "score-ds" / "score.json").read_text())["snr"]
    n = len(labelled.at_snr(None))
    assert scored["clean"]["windows"] == n and scored["50 dB"]["windows"] == 3 * n and scored["30 dB"]["usable"] == 0
    clean_pred = load_model(models / "default.skops").predict(labelled.at_snr(None).windows)
    assert scored["clean"]["classifier"]["macro_f1"] == pytest.approx(macro_f1(labelled.at_snr(None).regimes,
                                                                               clean_pred))
    assert sum(map(sum, scored["clean"]["classifier"]["confusion"])) == n


def test_period_scores_count_the_reported_and_the_right_periods():
    regime = np.array(["periodic", "periodic", "periodic", "periodic", "chaotic", "periodic"], dtype=object)
    period = np.array([1, 2, 2, 0, 0, 4])  # 0: no known period
    predicted = np.array(["periodic"] * 5 + ["quasi_periodic"], dtype=object)
    reported = np.array([1, 0, 4, 1, 2, 4])  # 0: none reported
    assert _period_scores(regime, period, predicted, reported) == {
        "windows": 3, "reported": 2, "correct": 1, "pairs": [[1, 1, 1], [2, 0, 1], [2, 4, 1]]}


def test_training_set_draws_each_noisy_level_anew(labelled):
    """Clean windows once; each noisy level ``noise_draws`` times, each draw its own realisation (the first the
    same as ``at_snr``'s), reproducible from the seed; a draw count under 1 is refused."""
    full = training_set(labelled, (None, 60.0), seed=5, noise_draws=2)
    n = len(labelled.at_snr(None))
    assert len(full) == 3 * n and np.isnan(full.snr_db[:n]).all() and np.all(full.snr_db[n:] == 60.0)
    first, second = full.windows[n], full.windows[2 * n]
    np.testing.assert_array_equal(first.phases, labelled.at_snr(60.0, 5).windows[0].phases)
    assert not np.array_equal(first.phases, second.phases)
    np.testing.assert_array_equal(second.phases, labelled.at_snr(60.0, 5, draw=1).windows[0].phases)
    assert list(full.points[n:2 * n]) == list(full.points[2 * n:])
    with pytest.raises(ValueError, match="noise_draws"):
        training_set(labelled, (50.0,), noise_draws=0)


def test_each_snr_level_weighs_the_same():
    snr = np.array([np.nan] * 4 + [70.0] * 12 + [50.0] * 8)
    w = level_weights(snr)
    totals = [w[np.isnan(snr)].sum(), w[snr == 70.0].sum(), w[snr == 50.0].sum()]
    np.testing.assert_allclose(totals, 8.0)  # 24 rows over 3 levels
    assert w.sum() == pytest.approx(snr.size)


def test_bad_sample_weight_is_refused():
    X = np.random.default_rng(0).normal(size=(6, 3))
    y = ["chaotic", "periodic:1", "quasi_periodic"] * 2
    for bad in (np.ones(5), np.array([1, 1, 1, 1, 1, -1.0]), np.array([1, 1, 1, 1, 1, np.nan])):
        with pytest.raises(ValueError, match="sample_weight"):
            RegimeClassifier().fit(X, y, sample_weight=bad)


def test_a_period_is_reported_only_where_its_line_stands_above_the_noise():
    """n = 2 from a confident period classifier: reported when the stronger f_s ± f_mesh/2 line stands
    PERIOD_MARGIN_DB above the noise floor (its margin feature: over the noise of the transform the line was read
    in), else None with the reason; n = 1 needs no line."""
    step = WindowFeatures()
    names = list(step.get_feature_names_out())
    rng = np.random.default_rng(0)
    X = rng.standard_normal((80, len(names)))
    clf = RegimeClassifier(HistGradientBoostingClassifier(max_iter=20)).fit(
        X, np.where(X[:, 0] > 0, "periodic:2", "periodic:1"))
    row = X[np.argmax(X[:, 0])].copy()
    below, above = (names.index(n) for n in ("line_fs-1/2fm_db", "line_fs+1/2fm_db"))
    margin = names.index("line_1/2fm_margin_db")
    row[names.index("floor_noise_db")], row[below], row[above], row[margin] = -100.0, -95.0, -89.0, 11.0
    assert reported_period(clf, step, row, row[None, :]) == (2, ())
    row[above], row[margin] = -91.0, 9.0
    period, (why,) = reported_period(clf, step, row, row[None, :])
    assert period is None and why.code == "period_undetectable" and "f_mesh/2" in why.message
    one = X[np.argmin(X[:, 0])]
    assert reported_period(clf, step, one, one[None, :]) == (1, ())
