"""Spectrum helpers: the Hann spectrum from a plain rfft, Grandke's interpolation, one-bin DFT, envelope."""

import numpy as np
import pytest
from scipy.signal import get_window, hilbert

from sim.spectrum import (
    analytic_envelope,
    dominant_line,
    hann_at,
    hann_bin,
    hann_from_rfft,
    hann_peak,
    hann_power_from_rfft,
    hann_spectrum,
    strongest_line,
)


@pytest.mark.parametrize("n", [1000, 1001])
def test_hann_spectrum_from_the_plain_rfft_equals_the_windowed_one(n):
    x = np.random.default_rng(0).standard_normal((2, n))
    w = get_window("hann", n)
    reference = np.fft.rfft(x * w) * 2 / w.sum()
    np.testing.assert_allclose(hann_from_rfft(np.fft.rfft(x), n), reference, atol=1e-14)
    np.testing.assert_allclose(hann_spectrum(x), reference, atol=1e-14)
    spec, power = hann_from_rfft(np.fft.rfft(x), n), hann_power_from_rfft(np.fft.rfft(x), n)
    np.testing.assert_array_equal(power, spec.real**2 + spec.imag**2)  # numpy's |X|², to the last bit
    raw = np.fft.rfft(x)
    np.testing.assert_array_equal(hann_at(raw, n, 37), spec[:, 37])  # one bin alone: the same bits
    np.testing.assert_array_equal(spec[:, 1:-1], (raw[:, 1:-1] - 0.5 * (raw[:, :-2] + raw[:, 2:])) * (2.0 / n))
    np.testing.assert_allclose(hann_bin(x, 37), reference[:, 37], atol=1e-14)
    np.testing.assert_allclose(analytic_envelope(np.fft.rfft(x), n), np.abs(hilbert(x)), atol=1e-12)


@pytest.mark.parametrize("f_hz", [50.0, 50.25, 50.5, 49.83])
def test_grandke_interpolation_is_exact_for_one_tone(f_hz):
    fs, n = 1000.0, 1000
    x = 3.0 * np.cos(2 * np.pi * f_hz * np.arange(n) / fs + 0.4)
    f_est, amplitude = dominant_line(x, fs)
    assert f_est == pytest.approx(f_hz, abs=1e-5) and amplitude == pytest.approx(3.0, rel=1e-5)
    mag = np.abs(hann_spectrum(x))
    k = int(np.argmax(mag))
    delta, amp = hann_peak(mag, np.array([k, k]))  # an array of peak bins gives one estimate each
    np.testing.assert_allclose(amp, 3.0, rtol=1e-5)
    assert abs(delta[0] - (f_hz - k)) < 1e-5


def test_strongest_line_searches_only_its_band():
    fs, n = 1000.0, 1000
    t = np.arange(n) / fs
    x = np.cos(2 * np.pi * 50 * t) + 5 * np.cos(2 * np.pi * 300 * t)
    power = np.abs(hann_spectrum(x)) ** 2
    assert strongest_line(power, 1.0, 1.0)[1] == pytest.approx(300.0)
    k, f_hz, amplitude = strongest_line(power, 1.0, 25.0, 75.0)
    assert (k, f_hz) == (50, pytest.approx(50.0)) and amplitude == pytest.approx(1.0, rel=1e-9)


def test_strongest_line_of_several_channels_is_numpys_argmax_of_their_sum():
    power = np.random.default_rng(3).exponential(1.0, (3, 200))
    k, f_hz, amplitude = strongest_line(power, 0.5, 10.0, 60.0)
    assert k == 20 + int(np.argmax(power[:, 20:121].sum(axis=0)))
    delta, reference = hann_peak(np.sqrt(power), k)
    assert f_hz == (k + np.mean(delta)) * 0.5
    np.testing.assert_array_equal(amplitude, reference)
    power[1, 70] = np.nan  # numpy's argmax stops at the first NaN
    assert strongest_line(power, 0.5, 10.0, 60.0)[0] == 70
    with pytest.raises(ValueError, match="no bin"):
        strongest_line(power, 0.5, 99.5)
