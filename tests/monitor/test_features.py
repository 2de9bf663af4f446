"""Features: known answers on synthetic motor currents, invariances, SNR scaling, sklearn conventions, and the
lines that tell the regimes apart on simulated windows (docs/model.md §9)."""

import math

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.utils.estimator_checks import (
    check_get_params_invariance,
    check_no_attributes_set_in_init,
    check_parameters_default_constructible,
    check_set_params,
)

from monitor.analysis import current_spectrum, estimate_speed, window_rows
from monitor.features import SUPPLY_FEATURES, CurrentFeatures, line_names

FEATURES = CurrentFeatures()
NAMES = list(FEATURES.get_feature_names_out())
#: AM indices giving sidebands at −70 dB (r = 1/2) and −90 dB (r = 1) re the fundamental: m = 2 × 10^(L/20).
AM = {0.5: 2 * 10 ** (-70 / 20), 1.0: 2 * 10 ** (-90 / 20)}
#: Per-bin white-noise floor of a 1 s, 10 kHz Hann window at SNR S, median: 10 log10(3/n) − S − 1.59 dB.
FLOOR_OFFSET_DB = 10 * math.log10(3 / 10000) + 10 * math.log10(math.log(2))


def features(window) -> dict[str, float]:
    return dict(zip(NAMES, FEATURES.transform([window])[0], strict=True))


@pytest.mark.parametrize("f0_hz", [50.0, 49.83, 50.41])
def test_supply_frequency_and_slip_are_exact_on_the_t_circuit(make_window, f0_hz):
    x = features(make_window(f0_hz=f0_hz, slip=0.031, am=AM))
    assert abs(x["supply_frequency_hz"] - f0_hz) < 1e-4
    assert x["supply_frequency_deviation_hz"] == pytest.approx(f0_hz - 50.0, abs=1e-4)
    assert x["slip"] == pytest.approx(0.031, abs=1e-5)  # P and Q through the circuit
    assert x["speed_rpm"] == pytest.approx(0.969 * 30 * f0_hz, abs=0.02)
    assert x["mesh_frequency_hz"] == pytest.approx(28 * 0.969 * f0_hz / 2, abs=0.01)


def test_speed_from_current_alone_and_from_a_speed_input(make_window):
    by_current = make_window(slip=0.05, with_voltage=False, am=AM)
    spec = current_spectrum(by_current, window_rows(by_current))
    est = estimate_speed(by_current, spec)
    assert est.source == "current" and est.slip == pytest.approx(0.05, abs=1e-4)
    powered = make_window(slip=0.05, am=AM)
    est = estimate_speed(powered, current_spectrum(powered, window_rows(powered)))
    assert est.source == "power" and est.reactance_ratio == pytest.approx(1.0, abs=1e-6)
    assert est.voltage_v == pytest.approx(380.0, rel=1e-6)
    told = make_window(slip=0.05, with_voltage=False, speed_rpm=1400.0)
    x = features(told)
    assert x["speed_rpm"] == 1400.0 and x["slip"] == pytest.approx(1 - 1400 / 1500, abs=1e-6)
    assert x["mesh_frequency_hz"] == pytest.approx(28 * 1400 / 60)


def test_line_levels_read_the_sidebands_and_the_park_modulus_reads_the_modulation(make_window):
    for f0_hz in (50.0, 49.83):  # on and off the bins: the scalloping is undone
        x = features(make_window(f0_hz=f0_hz, am=AM))
        for side in "-+":
            assert x[f"line_fs{side}1/2fm_db"] == pytest.approx(-70.0, abs=0.1)
            assert x[f"line_fs{side}1fm_db"] == pytest.approx(-90.0, abs=0.1)
            assert x[f"line_fs{side}1/3fm_db"] < -130.0  # no line: the fundamental's window leakage at most
        assert x["envelope_1/2fm_db"] == pytest.approx(20 * math.log10(AM[0.5]), abs=0.1)  # −64 dB
        assert x["envelope_1fm_db"] == pytest.approx(20 * math.log10(AM[1.0]), abs=0.1)
        assert x["envelope_1/4fm_db"] < -150.0
    # Phase a alone: the same sidebands; its Hilbert envelope sees the upper sideband alone (Bedrosian).
    one = features(make_window(phases=1, am=AM))
    assert one["line_fs-1/2fm_db"] == pytest.approx(-70.0, abs=0.1)
    assert one["envelope_1/2fm_db"] == pytest.approx(-70.0, abs=0.2)


@pytest.mark.parametrize("f0_hz", [50.0, 49.83])
def test_features_do_not_depend_on_the_supply_phase_at_the_window_start(make_window, f0_hz):
    """The same stationary current, windows started at other supply phases: the same features. Noise-free, so
    what is compared is the signal's; levels under −130 dB and the spectral shape (entropy, flatness) of a
    noise-free window, and the odd harmonics' share of a harmonic power at −120 dB, are the off-bin fundamental's
    window leakage, which does depend on its phase; so are the margins over the noise floor and the incommensurate
    line's prominence over the envelope floor (a noise-free window's floor is that leakage)."""
    base = FEATURES.transform([make_window(f0_hz=f0_hz, am=AM)])[0]
    levels = [i for i, n in enumerate(NAMES) if n.endswith("_db") and base[i] > -130 and "spectral" not in n
              and "margin" not in n and "prominence" not in n]
    others = [i for i, n in enumerate(NAMES) if not n.endswith("_db") and n.split("_")[0] not in ("spectral", "odd")]
    assert len(levels) >= 6 and len(others) == 7
    for t0_s in (0.0011, 0.0057, 0.0123):
        shifted = FEATURES.transform([make_window(f0_hz=f0_hz, am=AM, t0_s=t0_s)])[0]
        np.testing.assert_allclose(shifted[levels], base[levels], atol=0.01)
        np.testing.assert_allclose(shifted[others], base[others], rtol=1e-4, atol=1e-5)


@pytest.mark.parametrize("phases", [3, 1])
def test_floors_track_the_snr_and_lines_stand_until_buried(make_window, phases):
    """Each feature is defined for one phase alone: the same expectation with three (less spread)."""
    shape = []
    for snr_db in (30.0, 40.0, 60.0, 80.0):
        expected = FLOOR_OFFSET_DB - snr_db
        x = features(make_window(am=AM, snr_db=snr_db, phases=phases, seed=int(snr_db)))
        assert x["floor_noise_db"] == pytest.approx(expected, abs=0.5)
        assert x["floor_band_db"] == pytest.approx(expected, abs=1.0)
        assert x["floor_mesh_db"] == pytest.approx(expected, abs=1.0)
        line = x["line_fs+1/2fm_db"]
        if snr_db >= 60:
            assert line == pytest.approx(-70.0, abs=1.0)
        assert line > expected  # the peak search never reads below the floor
        shape.append((x["spectral_entropy"], x["spectral_flatness_db"]))
    entropy, flatness = np.array(shape).T
    assert np.all(np.diff(entropy) < 0) and np.all(np.diff(flatness) < 0)  # lines stand out as noise falls
    # Nearly white at 30 dB: entropy 1 − (1 − γ)/ln N ≈ 0.94 for N ≈ 1700 exponential bins, flatness −γ (−2.5 dB).
    assert entropy[0] > 0.92 and flatness[0] == pytest.approx(-2.5, abs=0.5)
    clean = features(make_window(am=AM, phases=phases))
    assert clean["spectral_entropy"] < 0.3 and clean["spectral_flatness_db"] < -60


def test_supply_shape_features_tell_a_motor_from_a_square_wave(make_window, asset):
    from monitor.window import Window

    motor = features(make_window(am=AM))
    t = np.arange(10000)[:, None] / 1e4
    square = np.sign(np.cos(2 * np.pi * 50 * t + np.array([0, -2 * np.pi / 3, 2 * np.pi / 3])))
    sq = features(Window(16.0 * square, None, 1e4, asset))
    assert motor["fundamental_power_share"] == pytest.approx(1.0, abs=1e-4) and motor["thd_db"] < -100
    assert sq["fundamental_power_share"] == pytest.approx(8 / np.pi**2, abs=0.01)
    assert sq["thd_db"] == pytest.approx(10 * np.log10(sum(1 / k**2 for k in range(3, 16, 2))), abs=0.3)
    assert sq["odd_harmonic_share"] > 0.99
    assert sq["current_rms_a"] == pytest.approx(16.0 * 4 / np.pi / math.sqrt(2), rel=1e-3)


def test_sklearn_conventions_and_a_pipeline(make_window):
    est = CurrentFeatures(search_hz=3.0)
    check_no_attributes_set_in_init("CurrentFeatures", est)
    check_parameters_default_constructible("CurrentFeatures", CurrentFeatures())
    check_get_params_invariance("CurrentFeatures", est)
    check_set_params("CurrentFeatures", est)
    assert clone(est).get_params() == est.get_params()
    windows = [make_window(am=AM, snr_db=60, seed=s) for s in range(4)] + [make_window(snr_db=60, seed=9 + s)
                                                                           for s in range(4)]
    y = [1] * 4 + [0] * 4
    model = make_pipeline(CurrentFeatures(), StandardScaler(), LogisticRegression()).fit(windows, y)
    assert model.predict(windows).shape == (8,)
    out = CurrentFeatures().transform(windows)  # stateless: no fit needed
    assert out.shape == (8, len(NAMES)) and np.all(np.isfinite(out))
    assert len(set(NAMES)) == len(NAMES)
    with pytest.raises(ValueError, match="line_ratios"):
        CurrentFeatures(line_ratios=()).fit(windows)  # checked in fit, not in __init__
    with pytest.raises(ValueError, match="noise_band"):
        CurrentFeatures(noise_band=(0.5, 1.5)).transform(windows)
    with pytest.raises(TypeError, match="X\\[0\\] is a ndarray"):
        CurrentFeatures().transform([np.zeros((100, 3))])


def test_simulated_windows_show_the_lines_of_their_regime(sim_windows):
    """docs/model.md §9 with in-phase planets: f_s ± f_mesh ≈ −95 dB in every regime, period-2 adds f_s ± f_mesh/2
    ≈ −75 dB, chaos a broadband floor ≈ −72 dB (20–400 Hz)."""
    x = {name: features(w) for name, (w, _) in sim_windows.items()}
    for name, (_, run) in sim_windows.items():
        speed = float(np.mean(run.speed_motor_rpm))
        assert x[name]["speed_rpm"] == pytest.approx(speed, abs=1.0), name  # P/Q through the T-circuit
        assert -105 < x[name]["line_fs+1fm_db"] < -88, name
    p2, chaos = x["period_2"], x["chaotic"]
    assert -80 < p2["line_fs-1/2fm_db"] < -68 and -80 < p2["line_fs+1/2fm_db"] < -68
    assert p2["floor_band_db"] < -115
    assert -82 < chaos["floor_band_db"] < -64
    assert chaos["floor_band_db"] > p2["floor_band_db"] + 30
    assert chaos["spectral_entropy"] > p2["spectral_entropy"]


def test_octave_margins_place_a_broadband_floor_in_its_octave(make_window):
    """Noise over 86–179 Hz (the 125 Hz octave, 88–177 Hz, and a bin or two beyond), 10 dB over the white noise per bin:
    its octave's margin reads 10 log10 11 ≈ 10.4 dB, the other octaves' ≈ 0, and the 20–400 Hz median far less.
    Tolerances: a median over 89 bins × 3 phases of χ²₂ powers scatters by ≈ 0.4 dB (1.44/√267), and by less in
    the wider octaves."""
    window = make_window(am=AM, snr_db=50.0, seed=3)
    n = window.n_samples
    rng = np.random.default_rng(4)
    spectrum = np.fft.rfft(rng.standard_normal((n, 3)), axis=0)
    f = np.fft.rfftfreq(n, 1 / window.fs_hz)
    spectrum[(f < 86) | (f > 179)] = 0
    band = np.fft.irfft(spectrum, n, axis=0)
    white = np.std(window.phases - make_window(am=AM).phases, axis=0)  # the white noise's σ per phase
    band *= white * math.sqrt(10 * 93 / (window.fs_hz / 2)) / np.std(band, axis=0)  # 10× its power per Hz
    x = features(type(window)(window.phases + band, window.voltage_v, window.fs_hz, window.asset))
    assert x["octave_125hz_margin_db"] == pytest.approx(10 * math.log10(11), abs=1.5)
    for fc in (250, 500, 1000):
        assert abs(x[f"octave_{fc}hz_margin_db"]) < 1.0
    assert x["floor_band_margin_db"] < 4.0


def test_an_octave_above_the_usable_band_is_nan(make_window):
    x = features(make_window(am=AM, snr_db=50.0, fs_hz=2000.0))  # noise band from 500 Hz: no 1000 Hz octave
    assert math.isnan(x["octave_1000hz_margin_db"]) and math.isfinite(x["octave_500hz_margin_db"])


def test_every_row_begins_with_the_supply_features():
    """What monitor.plausibility reads where it reads it, whatever the parameters; line_names names the lines."""
    for fe in (FEATURES, CurrentFeatures(line_ratios=(0.5, 0.2), octave_centres_hz=(), max_harmonic=5)):
        names = list(fe.get_feature_names_out())
        assert names[: len(SUPPLY_FEATURES)] == list(SUPPLY_FEATURES)
    assert line_names(0.5) == ("line_fs-1/2fm_db", "line_fs+1/2fm_db")
    assert set(line_names(0.2)) <= set(CurrentFeatures(line_ratios=(0.2,)).get_feature_names_out())
