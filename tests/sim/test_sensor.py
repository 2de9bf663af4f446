"""The sensor model: SNR as asked, ADC step and rails, anti-alias decimation, gain/offset, determinism."""

import dataclasses
import json

import numpy as np
import pytest

from sim.params import ParameterError
from sim.sensor import SensorModel, SensorStream, decimate, edge_samples
from sim.spectrum import dominant_line, hann, hann_spectrum

FS_IN = 20000.0
PHASES = np.array([0.0, -2 * np.pi / 3, 2 * np.pi / 3])


def three_phase(f_hz: float = 50.3, amplitude: float = 17.0, duration_s: float = 2.0, fs_hz: float = FS_IN,
                extra: tuple[float, float] | None = None) -> np.ndarray:
    """Balanced three-phase sinusoid (n, 3), off-bin by default; ``extra`` adds a (frequency, amplitude) tone."""
    t = np.arange(int(duration_s * fs_hz))[:, None] / fs_hz
    x = amplitude * np.cos(2 * np.pi * f_hz * t + PHASES)
    if extra is not None:
        x = x + extra[1] * np.cos(2 * np.pi * extra[0] * t)
    return x


def measured_snr_db(x: np.ndarray, fs_hz: float) -> np.ndarray:
    """SNR per channel from the window alone: the fundamental's power (interpolated Hann peak) over the noise
    power in 0 to fs/2 from the mean Hann bin (white noise of variance σ² gives E|X|² = 4σ² Σw²/(Σw)² in this
    amplitude scaling), the ±300 bins round the line (its window leakage) left out."""
    f_hz, amplitude = dominant_line(x.T, fs_hz)
    power = np.abs(hann_spectrum(x.T)) ** 2
    k = int(round(f_hz * x.shape[0] / fs_hz))
    mask = np.ones(power.shape[1], bool)
    mask[max(k - 300, 0): k + 301] = False
    mask[0] = mask[-1] = False
    w = hann(x.shape[0])
    sigma2 = np.mean(power[:, mask], axis=1) * w.sum() ** 2 / (4 * np.sum(w**2))
    return 10 * np.log10(amplitude**2 / 2 / sigma2)


@pytest.mark.parametrize("snr_db", [20.0, 40.0, 70.0, 100.0])
def test_measured_snr_of_a_window_matches_the_requested_one(snr_db):
    x = three_phase()
    sensor = SensorModel(current_snr_db=snr_db, voltage_snr_db=snr_db + 10)
    for seed in range(3):
        w = sensor.windows(x, 20 * x, FS_IN, np.random.default_rng(seed))[0]
        assert np.all(np.abs(measured_snr_db(w.current_a, w.fs_hz) - snr_db) < 0.5)
        assert np.all(np.abs(measured_snr_db(w.voltage_v, w.fs_hz) - (snr_db + 10)) < 0.5)


def test_quantisation_step_and_rails():
    sensor = SensorModel(adc_bits=12, current_range_a=20.0, voltage_range_v=1000.0)
    step = 2 * 20.0 / 4096
    assert sensor.quantisation_step(20.0) == step
    x = three_phase(amplitude=25.0)  # beyond the ±20 A range: clipped at the rails
    w = sensor.windows(x, 20 * x, FS_IN, np.random.default_rng(1))[0]
    codes = w.current_a / step
    np.testing.assert_array_equal(codes, np.round(codes))
    assert np.min(np.diff(np.unique(w.current_a))) == pytest.approx(step, rel=1e-12)
    assert w.current_a.max() == pytest.approx(2047 * step) and w.current_a.min() == pytest.approx(-2048 * step)
    # Unclipped samples are within half a step of the unquantised window with the same draws.
    exact = dataclasses.replace(sensor, adc_bits=None).replay(x, 20 * x, FS_IN, w.draws).current_a
    inside = np.abs(exact) < 19.9
    assert inside.mean() > 0.5
    assert np.max(np.abs(w.current_a - exact)[inside]) <= step / 2 * (1 + 1e-9)
    assert np.max(np.abs(w.voltage_v / (2000.0 / 4096) - np.round(w.voltage_v / (2000.0 / 4096)))) < 1e-9


@pytest.mark.parametrize("fs_in_hz", [20000.0, 25000.0, 50000.0])
def test_decimation_keeps_the_line_and_rejects_out_of_band_tones(fs_in_hz):
    fs_out = 10000.0
    edge = edge_samples(fs_in_hz, fs_out)
    sl = slice(edge, edge + 10000)
    line = decimate(three_phase(f_hz=50.0, fs_hz=fs_in_hz), fs_in_hz, fs_out)[sl]
    _, amplitude = dominant_line(line.T, fs_out)
    np.testing.assert_allclose(amplitude, 17.0, rtol=1e-4)  # 0.001 dB
    passband = decimate(three_phase(f_hz=3900.0, fs_hz=fs_in_hz), fs_in_hz, fs_out)[sl]
    np.testing.assert_allclose(dominant_line(passband.T, fs_out)[1], 17.0, rtol=1e-3)
    for tone_hz in (5100.0, 7000.0, fs_in_hz / 2 - 100.0):  # just past the output Nyquist rate, and far out
        out = decimate(three_phase(f_hz=tone_hz, amplitude=1.0, fs_hz=fs_in_hz), fs_in_hz, fs_out)[sl]
        level_db = 20 * np.log10(np.max(np.abs(hann_spectrum(out.T))))
        assert level_db <= -60.0, (tone_hz, level_db)


def test_same_seed_same_window_and_draws_replay_it():
    x = three_phase()
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=60.0, gain_error_std=0.01, current_offset_std_a=0.05,
                         voltage_offset_std_v=0.5, adc_bits=16)
    a = sensor.windows(x, 20 * x, FS_IN, np.random.default_rng(7), count=2)
    b = sensor.windows(x, 20 * x, FS_IN, np.random.default_rng(7), count=2)
    c = sensor.windows(x, 20 * x, FS_IN, np.random.default_rng(8), count=2)
    for wa, wb in zip(a, b, strict=True):
        np.testing.assert_array_equal(wa.current_a, wb.current_a)
        np.testing.assert_array_equal(wa.voltage_v, wb.voltage_v)
        assert wa.draws == wb.draws
    assert a[0].draws != a[1].draws and a[0].draws != c[0].draws
    assert not np.array_equal(a[0].current_a, c[0].current_a)
    draws = json.loads(json.dumps(a[1].draws))  # what a manifest stores is enough
    again = sensor.replay(x, 20 * x, FS_IN, draws)
    np.testing.assert_array_equal(again.current_a, a[1].current_a)
    np.testing.assert_array_equal(again.voltage_v, a[1].voltage_v)


def test_gain_and_offset_are_applied_per_channel_as_drawn():
    x = three_phase()
    noisy = SensorModel(gain_error_std=0.02, current_offset_std_a=0.1, voltage_offset_std_v=1.0)
    w = noisy.windows(x, 20 * x, FS_IN, np.random.default_rng(3))[0]
    clean = SensorModel().replay(x, 20 * x, FS_IN, w.draws | {"current_gain": [1.0] * 3, "voltage_gain": [1.0] * 3,
                                                              "current_offset_a": [0.0] * 3,
                                                              "voltage_offset_v": [0.0] * 3})
    d = w.draws
    np.testing.assert_allclose(w.current_a, clean.current_a * d["current_gain"] + d["current_offset_a"], atol=1e-12)
    np.testing.assert_allclose(w.voltage_v, clean.voltage_v * d["voltage_gain"] + d["voltage_offset_v"], atol=1e-9)
    assert len(set(d["current_gain"])) == 3 and all(abs(g - 1) < 0.1 for g in d["current_gain"])


def test_window_starts_are_random_and_inside_the_filter_edges():
    x = three_phase(f_hz=50.0, duration_s=1.5)
    sensor = SensorModel()
    edge = edge_samples(FS_IN, sensor.fs_hz)
    windows = sensor.windows(x, None, FS_IN, np.random.default_rng(0), count=64)
    starts = np.array([w.draws["start_sample"] for w in windows])
    assert starts.min() >= edge and starts.max() <= 15000 - edge - 10000
    phase = 2 * np.pi * 50.0 * starts / sensor.fs_hz  # supply phase at each window's start
    assert abs(np.mean(np.exp(1j * phase))) < 0.35  # spread round the circle, not one phase
    assert all(w.voltage_v is None and w.current_a.shape == (10000, 3) for w in windows)


def test_errors_name_what_is_wrong():
    x = three_phase(duration_s=1.0)
    with pytest.raises(ValueError, match="record too short"):
        SensorModel().windows(x, None, FS_IN, np.random.default_rng(0))
    with pytest.raises(ValueError, match=r"current_a must have shape \(n, 3\)"):
        SensorModel().windows(x[:, 0], None, FS_IN, np.random.default_rng(0))
    with pytest.raises(ValueError, match="cannot decimate"):
        SensorModel().windows(three_phase(fs_hz=8000.0), None, 8000.0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="sampled together"):
        SensorModel(window_s=0.5).windows(x, x[:-100], FS_IN, np.random.default_rng(0))
    with pytest.raises(ParameterError, match="adc_bits"):
        SensorModel(adc_bits=1)
    with pytest.raises(ParameterError, match="current_snr_db"):
        SensorModel(current_snr_db=float("nan"))


def test_stream_decimates_across_chunks_as_the_whole_record_does():
    """SensorStream, fed uneven chunks, gives each output sample exactly what decimating the whole record gives
    it (the filter's support held back across chunk boundaries), after a pre-roll of ``edge_in`` input samples;
    noise, gain and ADC then follow the window path's rules (codes on the ADC grid)."""
    x = three_phase(duration_s=1.0, extra=(730.0, 0.5))
    v = 30 * x
    clean = SensorModel()
    stream = SensorStream(clean, FS_IN, np.random.default_rng(0))
    out = [stream.push(x[a:a + n], v[a:a + n]) for a, n in zip(range(0, 20000, 3001), [3001] * 7, strict=False)]
    i = np.concatenate([o[0] for o in out])
    ref = decimate(np.hstack([x, v]), FS_IN, clean.fs_hz)
    assert stream.edge_in == 2 * stream.edge_out and i.shape[0] == (20000 - 1 - 2 * stream.edge_in) // 2 + 1
    np.testing.assert_array_equal(i, ref[stream.edge_out:stream.edge_out + i.shape[0], :3])
    np.testing.assert_array_equal(np.concatenate([o[1] for o in out]),
                                  ref[stream.edge_out:stream.edge_out + i.shape[0], 3:])
    noisy = SensorModel(current_snr_db=60.0, adc_bits=16)
    s2 = SensorStream(noisy, FS_IN, np.random.default_rng(0))
    pure = three_phase(duration_s=1.0)
    j = np.concatenate([s2.push(pure[a:a + 5000], 30 * pure[a:a + 5000])[0] for a in range(0, 20000, 5000)])
    step = noisy.quantisation_step(noisy.current_range_a)
    np.testing.assert_allclose(j / step, np.round(j / step), atol=1e-9)
    assert 57 < measured_snr_db(j, noisy.fs_hz).mean() < 63
    with pytest.raises(ParameterError, match="integer factor"):
        SensorStream(SensorModel(fs_hz=10000.0), 15000.0, np.random.default_rng(0))
