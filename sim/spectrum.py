"""Spectra of sampled signals: Hann amplitude spectra, interpolated line estimates, line and floor levels.

One window throughout: the periodic Hann window (docs/model.md §9 quotes its noise floor, ≈ −SNR − 35 dB per bin
for 1 s at 10 kHz). Amplitude spectra are scaled so that a sinusoid of peak amplitude A centred on a bin reads A.
Time runs along the last axis (channels first: reductions over a few channels stay contiguous and fast).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.fft
from scipy.signal import get_window

from sim.jit import jit


@lru_cache(maxsize=16)
def hann(n: int) -> np.ndarray:
    """Periodic Hann window of length n (cached, read-only: windows of one length repeat)."""
    w = get_window("hann", n)
    w.flags.writeable = False
    return w


def hann_spectrum(x: np.ndarray) -> np.ndarray:
    """Complex one-sided Hann spectrum, scaled so a sinusoid of amplitude A on a bin reads |X| = A."""
    x = np.asarray(x, dtype=float)
    return hann_from_rfft(scipy.fft.rfft(x), x.shape[-1])


def hann_from_rfft(raw: np.ndarray, n: int) -> np.ndarray:
    """:func:`hann_spectrum` from the plain rfft of n samples: the periodic Hann window is three cosine terms,
    so its spectrum is (X[k] − (X[k−1] + X[k+1])/2)/2, scaled by 2/Σw = 4/n. One FFT then serves both the
    windowed spectrum and the analytic signal (:func:`analytic_envelope`)."""
    rows = _rows(raw)
    return _hann_rows(rows, n, True, np.ones(rows.shape[0]), rows.shape[1])[0].reshape(np.shape(raw))


def hann_power_from_rfft(raw: np.ndarray, n: int, divisor: np.ndarray | None = None,
                         bins: int | None = None) -> np.ndarray:
    """|:func:`hann_from_rfft`|² in one compiled pass, without the complex spectrum: a window's analysis reads
    the power alone (and a line's phasor, :func:`hann_at`), and writing the complex spectrum out as well costs
    as much again. ``divisor`` (one per row): each row's power divided by it in the same pass (the same bits as
    dividing afterwards, without another pass over the spectrum); ``bins``: the first bins alone (rows of that
    many; a search for the fundamental needs no more)."""
    rows = _rows(raw)
    divisor = np.ones(rows.shape[0]) if divisor is None else np.ascontiguousarray(divisor, dtype=float)
    stop = rows.shape[1] if bins is None else min(max(int(bins), 0), rows.shape[1])
    power = _hann_rows(rows, n, False, divisor, stop)[1]
    return power.reshape(*np.shape(raw)[:-1], stop)


def hann_at(raw: np.ndarray, n: int, k: int) -> list[complex]:
    """:func:`hann_from_rfft` of each row of ``raw`` at one bin k (1 ≤ k ≤ last − 1), the same bits, in Python
    arithmetic on the three bins it needs."""
    scale = 2.0 / n
    return [complex((x.real - 0.5 * (left.real + right.real)) * scale,
                    (x.imag - 0.5 * (left.imag + right.imag)) * scale)
            for left, x, right in np.atleast_2d(raw)[:, k - 1: k + 2].tolist()]


def _rows(raw: np.ndarray) -> np.ndarray:
    """Contiguous complex rows; a single-precision spectrum stays single (its rows are read in double)."""
    raw = np.asarray(raw)
    raw = raw if raw.dtype in (np.complex64, np.complex128) else raw.astype(complex)
    return np.ascontiguousarray(raw.reshape(-1, raw.shape[-1]))


@jit
def _hann_rows(raw: np.ndarray, n: int, spectrum: bool, divisor: np.ndarray,
               stop: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows of rfft bins → their Hann spectra (when ``spectrum``; else an empty array) and powers, each row's
    divided by ``divisor``, bins 0 … stop − 1; beyond the ends the spectrum continues conjugate-symmetric
    (X[−1] = X*[1]; past the last bin X*[m − 2] for even n, X*[m − 1] for odd n)."""
    rows, m = raw.shape
    out = np.empty((rows, stop), dtype=raw.dtype) if spectrum else np.empty((0, 0), dtype=raw.dtype)
    power = np.empty((rows, stop))
    scale = 2.0 / n
    for r in range(rows):
        x = raw[r]
        d = divisor[r]
        first = (x[0] - 0.5 * (np.conj(x[1]) + x[1])) * scale
        if stop > 0:
            power[r, 0] = (first.real * first.real + first.imag * first.imag) / d
        for k in range(1, min(stop, m - 1)):  # in real arithmetic: the same bits for finite bins, a third of the time
            re = (x[k].real - 0.5 * (x[k - 1].real + x[k + 1].real)) * scale
            im = (x[k].imag - 0.5 * (x[k - 1].imag + x[k + 1].imag)) * scale
            power[r, k] = (re * re + im * im) / d
            if spectrum:
                out[r, k] = complex(re, im)
        last = np.conj(x[m - 2] if n % 2 == 0 else x[m - 1])
        end = (x[m - 1] - 0.5 * (x[m - 2] + last)) * scale
        if stop == m:
            power[r, m - 1] = (end.real * end.real + end.imag * end.imag) / d
        if spectrum:
            out[r, 0], out[r, m - 1] = first, end
    return out, power


def analytic_envelope(raw: np.ndarray, n: int) -> np.ndarray:
    """|analytic signal| (Hilbert envelope) from the plain rfft of n samples.

    Bedrosian: it is the amplitude modulation only for modulation frequencies below the carrier's; above, the
    lower sideband folds to positive frequency and the envelope shows the upper sideband alone.
    """
    half = raw * 2.0
    half[..., 0] *= 0.5
    if n % 2 == 0:
        half[..., -1] *= 0.5
    return np.abs(scipy.fft.ifft(half, n=n))


@lru_cache(maxsize=16)
def _bin_kernel(n: int, k: int) -> np.ndarray:
    """Real and imaginary parts (2, n) of the Hann-weighted DFT row of bin k (real: no complex copy of x)."""
    row = hann(n) * np.exp(-2j * np.pi * k * np.arange(n) / n) * (2.0 / hann(n).sum())
    kernel = np.stack([row.real, row.imag])
    kernel.flags.writeable = False
    return kernel


def hann_bin(x: np.ndarray, k: int) -> np.ndarray:
    """:func:`hann_spectrum` at bin ``k`` alone (one dot product per channel instead of a whole FFT)."""
    x = np.asarray(x, dtype=float)
    parts = x @ _bin_kernel(x.shape[-1], int(k)).T
    return parts[..., 0] + 1j * parts[..., 1]


def spectrum_db(x: np.ndarray, fs_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided Hann-window amplitude spectrum in dB re its largest line (the supply fundamental for i_a)."""
    x = np.asarray(x, dtype=float)
    mag = np.abs(hann_spectrum(x))
    ref = mag.max() if mag.size and mag.max() > 0 else 1.0
    return np.fft.rfftfreq(x.size, 1 / fs_hz), 20 * np.log10(np.maximum(mag / ref, 1e-300))


def hann_peak(mag: np.ndarray, k: int | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(offset in bins, amplitude) of a line whose Hann magnitude (bins on the last axis) peaks at bin ``k``:
    an int, an array of bins for every row, or an array with mag's number of dimensions (a bin per row);
    :func:`grandke` on each."""
    mag = np.asarray(mag, dtype=float)
    k = np.clip(k, 1, mag.shape[-1] - 2)
    if np.ndim(k) == mag.ndim > 1:
        peak, left, right = (np.take_along_axis(mag, k + d, axis=-1) for d in (0, -1, 1))
    else:
        peak, left, right = mag[..., k], mag[..., k - 1], mag[..., k + 1]
    peak, left, right = np.broadcast_arrays(peak, left, right)
    delta, amplitude = _grandke_all(peak.ravel(), left.ravel(), right.ravel())
    return delta.reshape(peak.shape), amplitude.reshape(peak.shape)


@jit
def grandke(peak: float, left: float, right: float) -> tuple[float, float]:
    """(offset δ in bins, amplitude) of one tone from its Hann magnitudes at the peak bin and its neighbours.

    Grandke's two-bin ratio, exact for one tone in a Hann window: with α the larger neighbour over the peak,
    δ = ±(2α − 1)/(α + 1) and A = |X_k| π δ (1 − δ²)/sin(π δ) (the scalloping loss, up to 1.4 dB, undone).
    """
    if not peak > 0.0:
        return 0.0, peak
    alpha = max(left, right) / peak
    delta = min(max((2.0 * alpha - 1.0) / (alpha + 1.0), 0.0), 0.5)
    if right < left:
        delta = -delta
    if delta == 0.0:
        return 0.0, peak
    return delta, peak * math.pi * delta * (1.0 - delta * delta) / math.sin(math.pi * delta)


@jit
def _grandke_all(peak: np.ndarray, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    delta, amplitude = np.empty(peak.size), np.empty(peak.size)
    for i in range(peak.size):
        delta[i], amplitude[i] = grandke(peak[i], left[i], right[i])
    return delta, amplitude


def strongest_line(power: np.ndarray, df_hz: float, f_min_hz: float,
                   f_max_hz: float = math.inf) -> tuple[int, float, np.ndarray]:
    """(bin, frequency, amplitude per channel) of the strongest line from ``f_min_hz`` to ``f_max_hz`` in Hann
    power spectra |X|² (channels, bins) or (bins,). The channels (phases of one supply) share the line: the peak
    of their sum."""
    power = np.asarray(power, dtype=float)
    n_bins = power.shape[-1]
    k_min = max(math.ceil(f_min_hz / df_hz), 1)
    k_max = max(min(int(f_max_hz / df_hz) if math.isfinite(f_max_hz) else n_bins, n_bins - 2), k_min)
    if k_max > n_bins - 2:
        raise ValueError(f"no bin with both neighbours from {f_min_hz:g} Hz in a spectrum of {n_bins} bins")
    k, delta, amplitude = _strongest_bin(np.ascontiguousarray(np.atleast_2d(power)), k_min, k_max)
    return k, (k + delta) * df_hz, amplitude if power.ndim > 1 else amplitude[0]


@jit
def _strongest_bin(power: np.ndarray, k_min: int, k_max: int) -> tuple[int, float, np.ndarray]:
    """The first bin k_min … k_max where the rows' summed power peaks (where numpy's argmax would stop: the
    first maximum, or the first NaN), the rows' mean :func:`grandke` offset there (summed in order, as numpy's
    mean of fewer than 8) and each row's amplitude."""
    k, best = k_min, -np.inf
    for j in range(k_min, k_max + 1):
        total = power[0, j]
        for r in range(1, power.shape[0]):
            total += power[r, j]
        if total != total:
            k = j
            break
        if total > best:
            k, best = j, total
    delta, amplitude = 0.0, np.empty(power.shape[0])
    for r in range(power.shape[0]):
        d, amplitude[r] = grandke(math.sqrt(power[r, k]), math.sqrt(power[r, k - 1]), math.sqrt(power[r, k + 1]))
        delta = d if r == 0 else delta + d
    return k, delta / power.shape[0], amplitude


def dominant_line(x: np.ndarray, fs_hz: float, *, f_min_hz: float = 1.0) -> tuple[float, np.ndarray]:
    """(frequency, amplitude per channel) of the strongest line above ``f_min_hz`` in x, shape (n,) or (k, n)."""
    x = np.asarray(x, dtype=float)
    spec = hann_spectrum(x)
    _, f_hz, amplitude = strongest_line(spec.real**2 + spec.imag**2, fs_hz / x.shape[-1], f_min_hz)
    return f_hz, amplitude


def line_level_db(f_hz: np.ndarray, db: np.ndarray, f_line_hz: float, *, neighbourhood_hz: float = 5.0,
                  search_bins: int = 2) -> tuple[float, float]:
    """(level, prominence) of the line nearest ``f_line_hz``: its peak within ±``search_bins`` bins in dB, and
    how far that stands above the median of the ±``neighbourhood_hz`` band around it (the line's bins excluded).
    """
    df = f_hz[1] - f_hz[0]
    i = int(np.argmin(np.abs(f_hz - f_line_hz)))
    level = float(np.max(db[max(i - search_bins, 0): i + search_bins + 1]))
    dist = np.abs(f_hz - f_hz[i])
    band = (dist <= neighbourhood_hz) & (dist > (search_bins + 0.5) * df)
    return level, level - float(np.median(db[band]))
