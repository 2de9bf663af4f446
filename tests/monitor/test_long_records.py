"""Long records in the feature step (issue 23): a 1 s window answers as before long records, bit for bit; a line's
margin over the noise grows as 10·log10(T) with the record's length T, and the floors keep their level."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_default_model import answers, committed_windows

from monitor.classifier import classifier_step, feature_step, load_model
from monitor.features import CurrentFeatures, line_margin_name
from monitor.model_card import read_card
from monitor.models import DEFAULT_MODEL
from monitor.window import Window
from sim.asset import Asset

#: Feature rows and answers of the committed windows (and of 50 dB copies, noise seed 23) made by the feature step
#: before long records (d778b5f).
BEFORE = Path(__file__).parent / "data" / "default_model_features.json"
FS_HZ = 10_000.0


@pytest.fixture(scope="module")
def shipped():
    card = read_card(DEFAULT_MODEL.with_suffix(".card.json"))
    return load_model(DEFAULT_MODEL), Asset.from_dict(card["asset"])


def _with_noise(windows: dict[str, Window], snr_db: float, seed: int) -> dict[str, Window]:
    rng = np.random.default_rng(seed)
    out = dict(windows)
    for name, w in windows.items():
        rms = np.sqrt(np.mean(w.current_a**2))
        noise = rms * 10 ** (-snr_db / 20) * rng.standard_normal(w.current_a.shape)
        out[f"{name}_{snr_db:g}db"] = Window(w.current_a + noise, w.voltage_v, w.fs_hz, w.asset)
    return out


def test_a_one_second_window_answers_bit_for_bit_as_before(shipped):
    """Its feature row is d778b5f's, and the shipped model's answer is the one it gives on that row (BEFORE's
    stored answers are those of the model shipped at d778b5f, fb381e2298a7; a retrained model answers anew, so the
    row, not the answer, is what must not move). The row is d778b5f's bit for bit on the machine that recorded it;
    on another CPU numpy's SIMD kernels (AVX-512 against AVX2: its transcendental functions and reductions) may
    round the same code's result in the last place or two, so the row is compared to 1e-12 relative: a change of
    path (the long-record transform, segments, another window) moves features by far more."""
    model, asset = shipped
    windows = _with_noise(committed_windows(asset), 50.0, 23)
    before = json.loads(BEFORE.read_text())
    got = answers(model, windows)
    assert set(got) == set(before)
    clf = classifier_step(model)
    for name, w in windows.items():
        analysis = feature_step(model).analyse(w)
        np.testing.assert_allclose(analysis.features, before[name]["features"], rtol=1e-12, atol=0, err_msg=name)
        row = np.array(before[name]["features"])[None, :]
        proba = clf.predict_proba(row)
        assert got[name]["label"] == str(clf.labels(proba)[0]), name
        assert got[name]["probabilities"] == dict(zip(map(str, clf.classes_), proba[0].tolist(), strict=True)), name
        n, prob = (v[0] for v in clf.predict_period(row))
        assert got[name]["period_classifier"] == {"n": int(n), "probability": float(prob)}, name


def _sideband_record(asset: Asset, duration_s: float, line_db: float, snr_db: float, seed: int) -> Window:
    """Phase a alone: the supply fundamental, one line at f_s + f_mesh ``line_db`` re it, white noise at
    ``snr_db`` over 0 … fs/2; the speed given (so f_mesh is known exactly)."""
    speed_rpm = 0.97 * asset.synchronous_speed_rpm
    f_s, f_m = asset.motor.supply_frequency_hz, asset.mesh_frequency_hz(speed_rpm)
    t = np.arange(int(round(duration_s * FS_HZ))) / FS_HZ
    amplitude = 30.0 * math.sqrt(2)
    rng = np.random.default_rng(seed)
    x = amplitude * (np.sin(2 * np.pi * f_s * t) + 10 ** (line_db / 20) * np.sin(2 * np.pi * (f_s + f_m) * t + 1.0))
    x += amplitude / math.sqrt(2) * 10 ** (-snr_db / 20) * rng.standard_normal(t.size)
    return Window(x, None, FS_HZ, asset, speed_rpm=speed_rpm)


def line_margins_db(asset: Asset, durations_s: tuple[float, ...], seeds: range) -> dict[float, np.ndarray]:
    """Per record length, one row per noise seed: the f_s + f_mesh line's level (−80 dB re the fundamental), its
    margin over the noise floor (SNR 55 dB: a 1 s window's per-bin noise floor at −91.8 dB) and the floor's
    margin (white noise alone: ≈ 0)."""
    features = CurrentFeatures()
    names = list(features.get_feature_names_out())
    columns = [names.index(n) for n in ("line_fs+1fm_db", line_margin_name(1.0), "floor_band_margin_db")]
    return {d: features.transform([_sideband_record(asset, d, -80.0, 55.0, s) for s in seeds])[:, columns]
            for d in durations_s}


def test_a_long_record_in_single_precision_reads_as_in_double(shipped, monkeypatch):
    """A record of SINGLE_PRECISION_FROM_S or more is transformed in single precision: at 55 dB its features are
    double precision's within 1e-3 (dB, or the feature's unit), and a 1 s window's transform stays double."""
    import monitor.analysis as analysis

    _, asset = shipped
    record = _sideband_record(asset, 4.0, -80.0, 55.0, 3)
    single = CurrentFeatures().transform([record])[0]
    assert analysis.current_spectrum(record, analysis.window_rows(record)).rfft.dtype == np.complex64
    one = _sideband_record(asset, 1.0, -80.0, 55.0, 3)
    assert analysis.current_spectrum(one, analysis.window_rows(one)).rfft.dtype == np.complex128
    monkeypatch.setattr(analysis, "SINGLE_PRECISION_FROM_S", math.inf)
    double = CurrentFeatures().transform([record])[0]
    np.testing.assert_allclose(single, double, rtol=0, atol=1e-3)
    assert not np.array_equal(single, double)  # the single-precision path did run


def test_a_three_phase_records_segments_read_its_modulus(shipped):
    """With three phases the segments take the window's rows as they are, the Park modulus less its mean after the
    phases: each segment's modulus spectrum is that of the modulus computed afresh (to single precision)."""
    import scipy.fft

    from monitor.analysis import current_spectrum, segment_spectra, window_rows
    from sim.spectrum import hann_power_from_rfft

    _, asset = shipped
    t = np.arange(40_000) / FS_HZ
    rng = np.random.default_rng(4)
    am = 1 + 0.01 * np.sin(2 * np.pi * 7.3 * t)
    current = np.stack([30 * am * np.sin(2 * np.pi * 50 * t - k * 2 * np.pi / 3) for k in range(3)], axis=1)
    window = Window(current + 0.01 * rng.standard_normal(current.shape), None, FS_HZ, asset)
    spec = current_spectrum(window, window_rows(window))
    seg = segment_spectra(spec, FS_HZ, 1.0)
    modulus = spec.modulus
    mean = float(modulus.mean())
    for j in (0, 3):
        piece = (modulus - mean)[j * 5000: j * 5000 + 10_000].astype(np.float32)
        expected = hann_power_from_rfft(scipy.fft.rfft(piece)[None, :], 10_000, np.array([mean**2]))[0]
        np.testing.assert_allclose(seg.demodulated_power_rel[j], expected, rtol=1e-4, atol=1e-12)


@pytest.mark.slow
def test_a_lines_margin_grows_as_10_log10_of_the_records_length(shipped):
    _, asset = shipped
    margins = {d: np.median(m, axis=0) for d, m in line_margins_db(asset, (1.0, 4.0, 16.0), range(16)).items()}
    spread = {d: np.std(m[:, 2]) for d, m in line_margins_db(asset, (1.0, 16.0), range(16)).items()}
    for d in (4.0, 16.0):
        gain = 10 * math.log10(d)
        # The noise floor under the line (level − margin) falls as 1/T; the line's level stays.
        assert (margins[1.0][0] - margins[1.0][1]) - (margins[d][0] - margins[d][1]) == pytest.approx(gain, abs=0.3)
        assert margins[d][1] - margins[1.0][1] == pytest.approx(gain, abs=1.5), d
        assert margins[d][0] == pytest.approx(-80.0, abs=1.0)
    # White noise alone under the line: the floor's margin stays ~0 at every length, and steadies.
    assert all(abs(m[2]) < 0.5 for m in margins.values())
    assert spread[16.0] < 0.5 * spread[1.0]


if __name__ == "__main__":
    asset = Asset.from_dict(read_card(DEFAULT_MODEL.with_suffix(".card.json"))["asset"])
    margins = line_margins_db(asset, (1.0, 2.0, 4.0, 8.0, 16.0), range(16))
    base = np.median(margins[1.0], axis=0)
    print("| T (s) | 10·log10(T) | line level (dB re f_s) | noise floor under it (dB) | line margin (dB) "
          "| gain over 1 s (dB) | floor margin (dB), std over seeds |")
    print("|---|---|---|---|---|---|---|")
    for d, m in margins.items():
        level, margin, floor = np.median(m, axis=0)
        print(f"| {d:g} | {10 * math.log10(d):.2f} | {level:.2f} | {level - margin:.2f} | {margin:.2f} | "
              f"{margin - base[1]:.2f} | {floor:.3f}, {np.std(m[:, 2]):.3f} |")


def test_classify_reads_a_long_recording_and_says_how_much_it_used(shipped, tmp_path, capsys):
    from epg.cli import main

    _, asset = shipped
    path = tmp_path / "long.npy"
    np.save(path, _sideband_record(asset, 6.0, -60.0, 70.0, 0).current_a)
    assert main(["classify", str(path), "--fs", "10000", "--json"]) == 0  # the model's window by default
    answer = json.loads(capsys.readouterr().out)
    assert (answer["record_s"], answer["recording_s"]) == (1.0, 6.0)
    assert main(["classify", str(path), "--fs", "10000", "--json", "--record-s", "all"]) == 0
    assert json.loads(capsys.readouterr().out)["record_s"] == 6.0
    assert main(["classify", str(path), "--fs", "10000", "--record-s", "4"]) == 0
    assert "record: 4 s used of the recording's 6 s" in capsys.readouterr().out
    assert main(["classify", str(path), "--fs", "10000", "--record-s", "0.5"]) == 2
    assert "at least its window, 1 s" in capsys.readouterr().err
    assert main(["classify", str(path), "--fs", "10000", "--record-s", "long"]) == 2
    assert "give seconds or 'all'" in capsys.readouterr().err
