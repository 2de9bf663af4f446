"""What the quality gate, the features and the plausibility check share: one spectral analysis of a window's
current and one speed estimate.

Each phase is analysed alone, in dB re its own fundamental, and a level is the mean over the phases of each
phase's level, so that every level has the same expectation with one phase or three (three phases only lower
its variance). Averaging the phases' power spectra first would not: a median or a flatness of a mean of three
noise spectra differs from one spectrum's by about 1 dB.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import scipy.fft

from monitor.kernels import TINY, band_medians_db, channel_rows, park_modulus
from monitor.window import Window
from sim import motor as mot
from sim.spectrum import analytic_envelope, hann_at, hann_bin, hann_power_from_rfft, strongest_line

#: The fundamental is looked for from 0.5 to 1.5 times the asset's nominal supply frequency.
SUPPLY_SEARCH = (0.5, 1.5)

#: The noise band, as fractions of Nyquist: above the mesh lines of interest, below the anti-alias filter's edge
#: (sim.sensor), so its level is the sensor's noise floor.
NOISE_BAND = (0.5, 0.8)

#: Records at least this long (s) are transformed in single precision, their segments too: the transforms are most
#: of a long record's cost, and in double precision a 16 s record cost 1.2 times a 1 s window per second of
#: signal, in single 0.97 times (bench/bench_long_records.py). The rounding moves a noiseless record's per-bin
#: floor from −201 to −194 dB re the fundamental and a 50 dB record's features by under 2e-4 dB. Shorter windows —
#: the 1 s window every shipped model is trained on — keep double precision and their features bit for bit.
SINGLE_PRECISION_FROM_S = 2.0

#: Line voltages v_ab, v_bc, v_ca to phase voltages v_a, v_b, v_c of a three-wire supply (no zero sequence).
LINE_TO_PHASE = np.array([[1.0, 0.0, -1.0], [-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]]).T / 3.0


@dataclass(frozen=True)
class WindowRows:
    """A window's samples as contiguous rows, channels first, and their :func:`monitor.kernels.channel_rows`
    statistics: what the spectrum and the quality gate read, made once. ``current`` has a spare row after the
    phases when there are three (the Park modulus goes there, so that one FFT call takes it along)."""

    current: np.ndarray
    current_stats: np.ndarray
    voltage: np.ndarray | None
    voltage_stats: np.ndarray | None

    @property
    def phases(self) -> np.ndarray:
        """The phase currents' rows (k, n), without the spare row."""
        return self.current[: self.current_stats.shape[0]]

    @property
    def finite(self) -> bool:
        """No NaN or inf in any channel (what a spectrum needs)."""
        return not (self.current_stats[:, 0].any()
                    or (self.voltage_stats is not None and self.voltage_stats[:, 0].any()))


@dataclass(frozen=True)
class CurrentSpectrum:
    """Hann spectrum of each phase and their mean power re the fundamental; the fundamental's estimate; the
    current's modulus and its spectrum; the window's rows.

    Arrays are channels first: ``phases`` (k, n) the currents, ``rfft`` their plain spectrum (k, n_bins), whose
    Hann spectrum at a bin :func:`sim.spectrum.hann_at` gives. ``power_rel`` (k, n_bins) is |X|²/A² per phase
    (A that phase's fundamental amplitude), so 10 log10 gives dB re the fundamental. ``modulus`` (n,), made on
    demand (the analysis transforms it in place), is the current's modulus over time in A: the Park vector's
    |i_α + j i_β| with three phases (EPVA: the exact amplitude modulation at any modulation frequency), phase
    a's Hilbert envelope alone (the same below f_s; above f_s it shows the upper sideband alone, Bedrosian);
    ``demodulated_power_rel`` (1, n_bins) its power spectrum re its mean ``modulus_mean_a`` (AM index m reads
    20 log10 m).
    ``voltage_phasors`` (3,) the line voltages' Hann spectrum at the fundamental's bin, V peak (None without
    voltage). ``rows`` the window's :class:`WindowRows` (``channel_stats`` the phases' statistics, whose
    variances are their AC powers, all but DC).
    """

    df_hz: float
    rfft: np.ndarray
    power_rel: np.ndarray
    fundamental_hz: float
    fundamental_bin: int
    fundamental_a: np.ndarray
    demodulated_power_rel: np.ndarray
    voltage_phasors: np.ndarray | None
    rows: WindowRows
    modulus_mean_a: float
    #: Levels already computed from this spectrum (the gate's noise floor is the features' too).
    memo: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def phases(self) -> np.ndarray:
        return self.rows.phases

    @cached_property
    def modulus(self) -> np.ndarray:
        """The current's modulus over time, in A (what ``demodulated_power_rel`` analyses, less its mean)."""
        x = self.phases
        if x.shape[0] == 3:
            return park_modulus(x, np.empty(x.shape[1]))
        return analytic_envelope(self.rfft[0], x.shape[1])

    @property
    def channel_stats(self) -> np.ndarray:
        return self.rows.current_stats

    @cached_property
    def fundamental_share(self) -> float:
        """The fundamental's share of the AC power (1 for a pure sinusoid, 8/π² for a square wave, ≈ 0 for noise);
        cached, as the gate and the features both read it."""
        ac = sum(row[2] * row[2] for row in self.channel_stats.tolist())  # a few numbers: Python arithmetic
        return sum(a * a for a in self.fundamental_a.tolist()) / 2 / ac if ac > 0 else 0.0

    @cached_property
    def fundamental_rms_a(self) -> float:
        """The fundamental's RMS current, the phases' mean power (the features' and the speed estimate's)."""
        amplitudes = self.fundamental_a.tolist()  # a few numbers: Python arithmetic
        return math.sqrt(sum(a * a for a in amplitudes) / len(amplitudes) / 2)

    def bins_of(self, f_hz: Iterable[float]) -> np.ndarray:
        """The nearest bins (int64) of a few frequencies, clipped to the spectrum: Python arithmetic, which on a
        handful of values costs a fraction of numpy's calls."""
        df, top = self.df_hz, self.power_rel.shape[1] - 1
        return np.array([min(max(round(float(f) / df), 0), top) for f in f_hz], dtype=np.int64)


def window_rows(window: Window) -> WindowRows:
    """:class:`WindowRows` of a window."""
    k = window.phases.shape[1]
    current, current_stats = channel_rows(window.current_a, 1 if k == 3 else 0)
    voltage, voltage_stats = (None, None) if window.voltage_v is None else channel_rows(window.voltage_v)
    return WindowRows(current, current_stats, voltage, voltage_stats)


def current_spectrum(window: Window, rows: WindowRows) -> CurrentSpectrum:
    """Spectrum of the window's current from its :func:`window_rows` (finite: the quality gate names what is
    not); the fundamental is its strongest line within SUPPLY_SEARCH of the asset's nominal supply frequency (whatever
    else dominates, e.g. in white noise, is not a supply).

    With three phases the Park modulus, less its mean, is transformed in the same FFT call as the phases: the
    FFT runs rows in pairs, so the fourth row adds under a tenth to the three's time, against half of it alone."""
    if not rows.finite:
        raise ValueError("the window has non-finite samples: no spectrum (the quality gate says which)")
    buffer, x = rows.current, rows.phases
    k, n = x.shape
    if k == 3:
        modulus = buffer[3]
        park_modulus(x, modulus)
        mean = float(modulus.mean())
        modulus -= mean
    raw = scipy.fft.rfft(buffer.astype(np.float32) if n >= SINGLE_PRECISION_FROM_S * window.fs_hz else buffer)
    df = window.fs_hz / n
    f_lo, f_hi = (f * window.asset.motor.supply_frequency_hz for f in SUPPLY_SEARCH)
    # The fundamental from the first bins' power alone, then every bin's power re it in one pass (dividing there
    # is the same bits as dividing afterwards, without another pass over the spectrum).
    head = hann_power_from_rfft(raw[:k], n, bins=int(f_hi / df) + 2)
    f_bin, f0, amplitude = strongest_line(head, df, f_lo, f_hi)
    # The voltage's phasors before the pass over every bin, so that the spectrum the features read next is the
    # last thing written (reading the voltage afterwards evicted it: ~0.1 ms a window).
    phasors = None if window.voltage_v is None else hann_bin(window.voltage_v.T, f_bin)
    divisor = np.maximum(amplitude**2, TINY)
    if k == 3:
        power = hann_power_from_rfft(raw, n, np.append(divisor, max(mean**2, TINY)))
        power_rel, demodulated = power[:3], power[3:]
    else:  # phase a alone: its Hilbert envelope, from its spectrum
        power_rel = hann_power_from_rfft(raw, n, divisor)
        envelope = analytic_envelope(raw[0], n)
        mean = float(envelope.mean())
        demodulated = hann_power_from_rfft(scipy.fft.rfft(envelope - mean)[None, :], n, np.array([max(mean**2, TINY)]))
    return CurrentSpectrum(df, raw[:k], power_rel, f0, f_bin, amplitude, demodulated, phasors, rows, mean)


@dataclass(frozen=True)
class SegmentSpectra:
    """A long record's segments of ``segment_samples``, half-overlapping (Welch's segmentation): their Hann power
    spectra as rows, ``power_rel`` (k × segments, bins) each phase's re the record's fundamental amplitude and
    ``demodulated_power_rel`` (segments, bins) the modulus's re its mean, as :class:`CurrentSpectrum`'s.

    The floors and the spectral shape are read per row and averaged over the rows (:func:`median_levels_db`,
    :func:`monitor.kernels.entropy_flatness`): the average of the segments' levels, which has a segment-long
    window's expectation and about 1/segments of its variance. Averaging the power spectra first (Welch's
    estimate) steadies them as well, but moves what a median or a flatness reads (a median of χ²₂ stands
    1.6 dB under the mean, of χ²₆₂ 0.1 dB; white noise's flatness goes from −2.5 dB to ≈ 0), which a model
    trained on segment-long windows would read as another plant."""

    df_hz: float
    power_rel: np.ndarray
    demodulated_power_rel: np.ndarray
    segments: int
    segment_samples: int


def segment_spectra(spectrum: CurrentSpectrum, fs_hz: float, segment_s: float) -> SegmentSpectra | None:
    """The :class:`SegmentSpectra` of a record of at least two segments of ``segment_s``; None for a shorter
    one, which is analysed as one window (its coherent spectrum serves the floors too, as for every window
    before long records). Memoised in the spectrum (the features and the noise floors read it)."""
    key = ("segment_spectra", fs_hz, segment_s)
    if key not in spectrum.memo:
        spectrum.memo[key] = _segment_spectra(spectrum, fs_hz, segment_s)
    return spectrum.memo[key]


def _segment_spectra(spectrum: CurrentSpectrum, fs_hz: float, segment_s: float) -> SegmentSpectra | None:
    x = spectrum.phases
    k, n = x.shape
    m = int(round(segment_s * fs_hz))
    if m < 2 or n < 2 * m:
        return None
    hop = m // 2
    count = (n - m) // hop + 1
    mean = spectrum.modulus_mean_a
    if k == 3:  # the window's rows already hold the Park modulus less its mean after the phases
        rows = spectrum.rows.current
    else:
        rows = np.empty((k + 1, n))
        rows[:k] = x
        np.subtract(spectrum.modulus, mean, out=rows[k])
    segments = np.lib.stride_tricks.sliding_window_view(rows, m, axis=1)[:, : (count - 1) * hop + 1: hop]
    raw = scipy.fft.rfft(segments.astype(np.float32), axis=-1)  # (k + 1, count, bins); a long record's: single
    divisor = np.repeat(np.append(np.maximum(spectrum.fundamental_a**2, TINY), max(mean**2, TINY)), count)
    power = hann_power_from_rfft(raw, m, divisor).reshape((k + 1) * count, -1)
    return SegmentSpectra(fs_hz / m, power[: k * count], power[k * count:], count, m)


def median_levels_db(power: np.ndarray, df_hz: float, bands_hz: np.ndarray, *, skip_hz: float = 0.0,
                     skip_width_hz: float = 0.0) -> np.ndarray:
    """Median level (dB) of a power spectrum (bins on the last axis) in each band (lo, hi) of ``bands_hz``
    (k, 2), less the bins within ``skip_width_hz`` of ``skip_hz`` (the fundamental's window leakage), averaged
    over the phases (rows): floors, robust to the few lines in a band; NaN for a band holding no bin. (The
    median commutes with the logarithm: only one per row.)"""
    power = np.ascontiguousarray(np.atleast_2d(power), dtype=float)
    # Nearest bins in Python arithmetic (a few bands; round() rounds half to even, as np.rint); a band with a
    # non-finite edge holds no bin.
    edges = [(round(lo / df_hz), round(hi / df_hz)) if math.isfinite(lo) and math.isfinite(hi) else (1, 0)
             for lo, hi in np.reshape(bands_hz, (-1, 2)).tolist()]
    return band_medians_db(power, np.array([e[0] for e in edges], dtype=np.int64),
                           np.array([e[1] for e in edges], dtype=np.int64), df_hz, skip_hz, skip_width_hz)


def median_level_db(power: np.ndarray, df_hz: float, lo_hz: float, hi_hz: float, *, skip_hz: float = 0.0,
                    skip_width_hz: float = 0.0) -> float:
    """:func:`median_levels_db` of one band."""
    return float(median_levels_db(power, df_hz, np.array([lo_hz, hi_hz]), skip_hz=skip_hz,
                                  skip_width_hz=skip_width_hz)[0])


def noise_floor_db(spectrum: CurrentSpectrum, fs_hz: float, band: tuple[float, float] = NOISE_BAND) -> float:
    """Median per-bin level (dB re the fundamental) in the noise band, where the motor puts nothing: for white
    noise at SNR S over 0 to fs/2 and n samples, 10 log10(3/n) − S − 1.6 dB (Hann; −1.6 dB median of χ²₂)."""
    key = ("noise_floor_db", fs_hz, *band)
    if key not in spectrum.memo:
        spectrum.memo[key] = median_level_db(spectrum.power_rel, spectrum.df_hz, band[0] * fs_hz / 2,
                                             band[1] * fs_hz / 2)
    return spectrum.memo[key]


@dataclass(frozen=True)
class SpeedEstimate:
    """Slip and shaft speed, and where they came from: ``speed_input``, ``power`` (the measured impedance,
    P and Q, through the T-circuit) or ``current`` (the current magnitude through the T-circuit at rated voltage).
    ``voltage_v`` is the line RMS voltage of the fundamental, measured or (without voltage) the rated one;
    ``reactance_ratio`` (``power`` only, else NaN) is 1 when the measured impedance fits the asset's circuit."""

    slip: float
    speed_rpm: float
    source: str
    voltage_v: float
    reactance_ratio: float = math.nan


def estimate_speed(window: Window, spectrum: CurrentSpectrum) -> SpeedEstimate:
    """Slip and speed, from the best source the window has (speed input, then voltage, then current alone)."""
    # The circuit at the measured frequency, to the mHz: steady mains then reuse the cached breakdown slip.
    motor = mot.at_frequency(window.asset.motor, round(spectrum.fundamental_hz, 3))
    sync_rpm = 60.0 * spectrum.fundamental_hz / motor.pole_pairs
    if spectrum.voltage_phasors is None:
        phase_v, voltage = None, motor.rated_voltage_v
    else:
        # Three complex numbers: plain Python arithmetic from here on (numpy's per-call cost dominates).
        phase_v = (spectrum.voltage_phasors @ LINE_TO_PHASE).tolist()
        voltage = sum(abs(v) for v in phase_v) / 3 * math.sqrt(1.5)  # peak phase → RMS line
    if window.speed_rpm is not None:
        return SpeedEstimate(1.0 - window.speed_rpm / sync_rpm, window.speed_rpm, "speed_input", voltage)
    if phase_v is not None:
        current = hann_at(spectrum.rfft, spectrum.phases.shape[1], spectrum.fundamental_bin)
        power = sum(v * i.conjugate() for v, i in zip(phase_v, current, strict=False))  # phase a alone: one term
        impedance = power / max(sum(abs(i) ** 2 for i in current), TINY)
        slip, ratio = mot.slip_from_impedance(motor, impedance, voltage)  # a saturating motor needs the voltage
        return SpeedEstimate(slip, (1.0 - slip) * sync_rpm, "power", voltage, ratio)
    try:
        slip = mot.slip_for_stator_current(motor, spectrum.fundamental_rms_a, voltage)
    except mot.UnreachableError as exc:  # below no-load or beyond breakdown: the nearest end of the branch
        slip = mot.slip_for_stator_current(motor, exc.limit, voltage)
    return SpeedEstimate(slip, (1.0 - slip) * sync_rpm, "current", voltage)
