"""Stator-current features of one window (issue 6): a scikit-learn transformer from windows to a feature matrix.

MCSA practice (ISO 20958; Kia, Henao & Capolino 2015): the gear's mesh vibration modulates the motor torque,
which puts sidebands at f_s ± r·f_mesh into the stator current (f_mesh = Z_s × shaft speed, carrier fixed, sun
on the motor shaft); a period-n response adds r = k/n, chaos a broadband floor (docs/model.md §9). So the features:

- supply: fundamental frequency (interpolated Hann peak) and its deviation from the asset's nominal one, the
  fundamental RMS current, its share of the AC power, THD and the odd harmonics' share of it — what tells a
  motor current from white noise, DC, a square wave or another supply (:mod:`monitor.plausibility`);
- speed: slip, shaft speed and mesh frequency (:func:`monitor.analysis.estimate_speed`);
- lines: peak levels in dB re the fundamental at f_s − r·f_mesh (folded if negative) and f_s + r·f_mesh, and in
  the demodulated spectrum at r·f_mesh (dB re the mean modulus: the Park vector's with three phases, phase a's
  Hilbert envelope alone — see :class:`monitor.analysis.CurrentSpectrum`), r in ``line_ratios``;
- floors: median levels (dB re fundamental) over ``floor_band_hz``, around f_s + f_mesh (± ``mesh_band_orders``
  × f_mesh) and in the noise band (fractions ``noise_band`` of Nyquist, where the motor puts nothing), and the
  envelope's over ``floor_band_hz``; bins within ``exclude_hz`` of the fundamental are left out (window leakage);
- shape: spectral entropy (normalised to 0–1) and flatness (dB) from ``floor_band_hz[0]`` to
  f_s + 2.25 f_mesh, the same bins left out;
- octave floors: the same median in each octave band (fc/√2, fc·√2) of ``octave_centres_hz`` (IEC 61260's
  base-2 octaves from 125 Hz: the 63 Hz band lies mostly in the fundamental's excluded leakage), cut at the
  noise band — where in frequency a broadband floor stands, which one wide band averages away: a chaotic
  floor concentrated in one octave stands clear of the noise there while the 20–400 Hz median shows a
  fraction of it;
- margins over the sensor's noise floor (the noise band's level, current and envelope alike): each floor's and
  each line's (the stronger side) level minus it. A floor's median over hundreds of bins is known to ~0.3 dB, so
  a broadband excess a few dB *under* the per-bin noise still shows as a margin of ~1 dB; and a margin does
  not move with the SNR as the levels themselves do, so one threshold serves every SNR;
- incommensurate: the strongest envelope line that is neither a multiple of f_mesh/n (n ≤ ``max_denominator``)
  nor of f_s, in dB re the mean modulus, and its prominence over the envelope's median floor — a
  quasi-periodic orbit's second frequency, which no f_mesh/n line catches.

A record longer than two segments of ``segment_s`` (the training windows' length, 1 s; issue 23) is read two
ways: its lines (line levels, the envelope's lines, the incommensurate line, the supply's harmonics and the speed)
from the whole record's transform, whose per-bin noise falls as 1/T, so a line's margin over that transform's
noise floor grows by 10·log10(T / 1 s); its floors, spectral shape and the noise floor they are read against from
its half-overlapping segments (:func:`monitor.analysis.segment_spectra`), each segment's level averaged, so they
keep a 1 s window's expectation with about 1/segments of its variance (a floor is not lifted over the noise by a
longer record, only steadied). A 1 s window's features are what they were before long records, bit for bit.

All are magnitudes, so they do not depend on the supply phase at the window's start; every feature is defined
for phase a alone, three phases only lower its variance (:mod:`monitor.analysis`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from fractions import Fraction
from functools import lru_cache

import numpy as np
from sklearn.base import BaseEstimator, TransformerMixin

from monitor.analysis import (
    NOISE_BAND,
    TINY,
    CurrentSpectrum,
    SpeedEstimate,
    current_spectrum,
    estimate_speed,
    median_levels_db,
    noise_floor_db,
    segment_spectra,
    window_rows,
)
from monitor.kernels import entropy_flatness, incommensurate_line, line_levels_db, peak_powers
from monitor.window import Window

DEFAULT_LINE_RATIOS = (0.25, 1 / 3, 0.5, 2 / 3, 1.0, 2.0)
DEFAULT_OCTAVE_CENTRES_HZ = (125.0, 250.0, 500.0, 1000.0)
#: Lines and bands stay below this fraction of Nyquist (the anti-alias filter's flat passband, sim.sensor).
USABLE_NYQUIST_FRACTION = 0.8

SUPPLY_FEATURES = ("supply_frequency_hz", "supply_frequency_deviation_hz", "current_rms_a",
                   "fundamental_power_share", "thd_db", "odd_harmonic_share")
SPEED_FEATURES = ("slip", "speed_rpm", "mesh_frequency_hz")
FLOOR_FEATURES = ("floor_band_db", "floor_mesh_db", "floor_noise_db", "envelope_floor_db", "envelope_noise_db")
SHAPE_FEATURES = ("spectral_entropy", "spectral_flatness_db")
FLOOR_MARGIN_FEATURES = ("floor_band_margin_db", "floor_mesh_margin_db", "envelope_floor_margin_db")
INCOMMENSURATE_FEATURES = ("envelope_incommensurate_db", "envelope_incommensurate_prominence_db")


class WindowTransformerMixin:
    """For transformers of :class:`monitor.window.Window` sequences: nothing to fit, and the input is a list of
    windows, not a 2-D array (scikit-learn's estimator checks read these tags)."""

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.requires_fit = False
        tags.input_tags.two_d_array = False
        return tags


class CurrentFeatures(WindowTransformerMixin, TransformerMixin, BaseEstimator):
    """Windows (a sequence of :class:`monitor.window.Window`) → features (n_windows, n_features); stateless.

    Parameters: ``line_ratios`` r of the lines f_s ± r·f_mesh and r·f_mesh (envelope); ``search_hz`` the
    half-width searched for a line's peak (at least 2 bins: the speed estimate's uncertainty); ``exclude_hz``
    around the fundamental; ``floor_band_hz`` (lo, hi); ``mesh_band_orders`` half-width of the band around
    f_s + f_mesh in orders of f_mesh; ``noise_band`` (lo, hi) as fractions of Nyquist; ``max_harmonic`` for THD;
    ``max_denominator`` the largest n of the f_mesh/n lines the incommensurate line must stay clear of;
    ``octave_centres_hz`` the centres of the octave bands whose floors' margins are features; ``segment_s`` the
    segment of a long record's floors (:func:`monitor.analysis.segment_spectra`: the floors, the spectral
    shape and the noise floor they are read against), the training windows' length.
    """

    def __init__(self, line_ratios: Sequence[float] = DEFAULT_LINE_RATIOS, search_hz: float = 2.0,
                 exclude_hz: float = 25.0, floor_band_hz: tuple[float, float] = (20.0, 400.0),
                 mesh_band_orders: float = 0.25, noise_band: tuple[float, float] = NOISE_BAND,
                 max_harmonic: int = 15, max_denominator: int = 4,
                 octave_centres_hz: Sequence[float] = DEFAULT_OCTAVE_CENTRES_HZ, segment_s: float = 1.0):
        self.line_ratios = line_ratios
        self.search_hz = search_hz
        self.exclude_hz = exclude_hz
        self.floor_band_hz = floor_band_hz
        self.mesh_band_orders = mesh_band_orders
        self.noise_band = noise_band
        self.max_harmonic = max_harmonic
        self.max_denominator = max_denominator
        self.octave_centres_hz = octave_centres_hz
        self.segment_s = segment_s

    def fit(self, X: Sequence[Window], y: object = None) -> CurrentFeatures:
        """Nothing to learn; checks the parameters (sklearn validates in fit, not in ``__init__``)."""
        self._check_params()
        return self

    def transform(self, X: Sequence[Window]) -> np.ndarray:
        self._check_params()
        out = np.empty((len(X), len(self.get_feature_names_out())))
        for i, w in enumerate(X):  # one window at a time: X may make its windows when read
            if not isinstance(w, Window):
                raise TypeError(f"X[{i}] is a {type(w).__name__}; CurrentFeatures takes monitor.window.Window objects")
            spec = current_spectrum(w, window_rows(w))
            out[i] = self.window_features(w, spec, estimate_speed(w, spec))
        return out

    def get_feature_names_out(self, input_features: object = None) -> np.ndarray:
        return _names(tuple(self.line_ratios), tuple(self.octave_centres_hz))

    def window_features(self, window: Window, spec: CurrentSpectrum, speed: SpeedEstimate) -> np.ndarray:
        """The feature vector of one window from its spectrum and speed estimate (the pass that makes them:
        :meth:`transform`, or with the quality gate :meth:`monitor.classifier.WindowFeatures.analyse`); it begins
        with the :data:`SUPPLY_FEATURES` whatever the parameters (:mod:`monitor.plausibility` reads them there)."""
        f0, df = spec.fundamental_hz, spec.df_hz
        fm = window.asset.mesh_frequency_hz(speed.speed_rpm)
        f_top = USABLE_NYQUIST_FRACTION * window.fs_hz / 2
        half = max(2, math.ceil(self.search_hz / df))
        ratios = [float(x) for x in self.line_ratios]  # a few numbers: Python arithmetic (numpy's calls cost more)
        lines = _line_db(spec.power_rel, spec.bins_of([abs(f0 - x * fm) for x in ratios]
                                                      + [f0 + x * fm for x in ratios]), half)
        env_power = spec.demodulated_power_rel
        env_lines = _line_db(env_power, spec.bins_of([x * fm for x in ratios]), half)

        lo, hi = self.floor_band_hz
        skip = {"skip_hz": f0, "skip_width_hz": self.exclude_hz}
        mesh_band = (f0 + fm * (1 - self.mesh_band_orders), f0 + fm * (1 + self.mesh_band_orders))
        line_noise, noise = self.noise_floors_db(window, spec)
        noise_band = tuple(x * window.fs_hz / 2 for x in self.noise_band)
        segments = segment_spectra(spec, window.fs_hz, self.segment_s)
        floor_df, floor_power, floor_env = ((df, spec.power_rel, env_power) if segments is None else
                                            (segments.df_hz, segments.power_rel, segments.demodulated_power_rel))
        env_floor, env_noise = median_levels_db(floor_env, floor_df, [(lo, hi), noise_band])
        octaves = _octave_bands(self.octave_centres_hz, min(f_top, noise_band[0]))
        current_floors = median_levels_db(floor_power, floor_df, [(lo, hi), mesh_band, *octaves], **skip)
        shape_lo, shape_hi = (round(x / floor_df) for x in (lo, min(f0 + 2.25 * fm, f_top)))
        entropy, flatness = entropy_flatness(floor_power, int(shape_lo), int(shape_hi), floor_df, f0, self.exclude_hz)
        supply = [f0, f0 - window.asset.motor.supply_frequency_hz, spec.fundamental_rms_a, spec.fundamental_share,
                  *_harmonics(spec, f_top, self.max_harmonic)]
        # The row from Python numbers: a few dozen, which numpy's per-call cost would make dearer than the kernels.
        n_r = len(ratios)
        lines, env_lines, current_floors = lines.tolist(), env_lines.tolist(), current_floors.tolist()
        floors = [*current_floors[:2], noise, float(env_floor), float(env_noise)]
        margins = [floors[0] - noise, floors[1] - noise, floors[3] - floors[4],
                   *(_nan_max(a, b) - line_noise for a, b in zip(lines[:n_r], lines[n_r:], strict=True)),
                   *(x - noise for x in current_floors[2:])]
        incommensurate = _incommensurate_line(env_power[0], df, fm, f0, lo, half * df, min(2.25 * fm, f_top),
                                              self.max_denominator)
        return np.array([*supply, speed.slip, speed.speed_rpm, fm, *lines, *env_lines, *floors, entropy, flatness,
                         *margins, *incommensurate], dtype=float)

    def noise_floors_db(self, window: Window, spec: CurrentSpectrum) -> tuple[float, float]:
        """(the lines' noise floor, the floors'), median per-bin levels in the noise band in dB re the fundamental:
        the whole record's transform's, whose per-bin noise falls as 1/T, and a long record's segments'
        (:func:`monitor.analysis.segment_spectra`), whose stays a segment-long window's; the same one for a
        window shorter than two segments."""
        line_noise = noise_floor_db(spec, window.fs_hz, tuple(self.noise_band))
        segments = segment_spectra(spec, window.fs_hz, self.segment_s)
        if segments is None:
            return line_noise, line_noise
        band = tuple(x * window.fs_hz / 2 for x in self.noise_band)
        return line_noise, float(median_levels_db(segments.power_rel, segments.df_hz, [band])[0])

    def _check_params(self) -> None:
        ratios = np.asarray(self.line_ratios, dtype=float)
        if ratios.ndim != 1 or ratios.size == 0 or not np.all(np.isfinite(ratios) & (ratios > 0)):
            raise ValueError(f"line_ratios must be a non-empty sequence of positive numbers, got {self.line_ratios!r}")
        if not (isinstance(self.segment_s, int | float) and math.isfinite(self.segment_s) and self.segment_s > 0):
            raise ValueError(f"segment_s must be a finite number > 0, got {self.segment_s!r}")
        for name in ("search_hz", "exclude_hz", "mesh_band_orders"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        lo, hi = self.floor_band_hz
        if not 0 <= lo < hi:
            raise ValueError(f"floor_band_hz must be (lo, hi) with 0 <= lo < hi, got {self.floor_band_hz!r}")
        lo, hi = self.noise_band
        if not 0 <= lo < hi <= 1:
            raise ValueError(f"noise_band must be (lo, hi) fractions of Nyquist, 0 <= lo < hi <= 1, got "
                             f"{self.noise_band!r}")
        if not (isinstance(self.max_harmonic, int) and self.max_harmonic >= 2):
            raise ValueError(f"max_harmonic must be an integer >= 2, got {self.max_harmonic!r}")
        if not (isinstance(self.max_denominator, int) and self.max_denominator >= 1):
            raise ValueError(f"max_denominator must be an integer >= 1, got {self.max_denominator!r}")
        centres = np.asarray(self.octave_centres_hz, dtype=float)
        if centres.ndim != 1 or not np.all(np.isfinite(centres) & (centres > 0)):
            raise ValueError(f"octave_centres_hz must be a sequence of positive numbers, got "
                             f"{self.octave_centres_hz!r}")


@lru_cache(maxsize=32)
def _names(line_ratios: tuple[float, ...], octave_centres_hz: tuple[float, ...]) -> np.ndarray:
    r = [_ratio_name(x) for x in line_ratios]
    pairs = [line_names(x) for x in line_ratios]
    lines = [below for below, _ in pairs] + [above for _, above in pairs]
    names = np.array([*SUPPLY_FEATURES, *SPEED_FEATURES, *lines, *(f"envelope_{x}fm_db" for x in r),
                      *FLOOR_FEATURES, *SHAPE_FEATURES, *FLOOR_MARGIN_FEATURES,
                      *(line_margin_name(x) for x in line_ratios),
                      *(f"octave_{c:g}hz_margin_db" for c in octave_centres_hz),
                      *INCOMMENSURATE_FEATURES], dtype=object)
    names.flags.writeable = False
    return names


@lru_cache(maxsize=64)
def line_names(ratio: float) -> tuple[str, str]:
    """The features' names of the current's lines at f_s − r·f_mesh and f_s + r·f_mesh, r = ``ratio``; cached, as
    serving names a period's line every periodic window."""
    r = _ratio_name(ratio)
    return f"line_fs-{r}fm_db", f"line_fs+{r}fm_db"


@lru_cache(maxsize=64)
def line_margin_name(ratio: float) -> str:
    """The feature's name of the f_s ± r·f_mesh line's (the stronger side's) margin over the noise floor."""
    return f"line_{_ratio_name(ratio)}fm_margin_db"


_LINE_NAME = re.compile(r"line_fs([+-])(\d+(?:/\d+)?)fm_db")


def line_of_name(name: str) -> tuple[int, float] | None:
    """The line a :func:`line_names` feature measures, as (side −1 or +1, r) for f_s ± r·f_mesh; None for any other
    feature (the asset history places an answer's lines on its spectrum by their names)."""
    m = _LINE_NAME.fullmatch(name)
    return None if m is None else (1 if m[1] == "+" else -1, float(Fraction(m[2])))


@lru_cache(maxsize=64)
def _ratio_name(r: float) -> str:
    """r as a fraction's text ("1/3"); cached, as serving names a period's line every window (Fraction is slow)."""
    q = Fraction(r).limit_denominator(100)
    return str(q.numerator) if q.denominator == 1 else f"{q.numerator}/{q.denominator}"


def _incommensurate_line(env_power: np.ndarray, df_hz: float, fm_hz: float, f0_hz: float, f_lo_hz: float,
                         half_hz: float, f_hi_hz: float, max_denominator: int) -> tuple[float, float]:
    """(level, prominence) in dB of the strongest envelope bin from ``f_lo_hz`` to ``f_hi_hz`` that lies further
    than the line search half-width plus 4 bins (the Hann main lobe and first side lobes) from every
    k f_mesh/n (n ≤ max_denominator) and k f_s; prominence over the median of the band."""
    lo, hi = int(math.ceil(f_lo_hz / df_hz)), int(f_hi_hz / df_hz)
    if hi <= lo:
        return -300.0, 0.0
    bases = np.array([fm_hz / n for n in range(1, max_denominator + 1)] + [f0_hz])
    return incommensurate_line(np.ascontiguousarray(env_power), lo, hi, df_hz, bases, half_hz + 4 * df_hz)


def _nan_max(a: float, b: float) -> float:
    """The larger of two levels, NaN if either is (as np.maximum)."""
    return a if a != a or a >= b else b


def _octave_bands(centres_hz: Sequence[float], top_hz: float) -> list[tuple[float, float]]:
    """Octave bands (fc/√2, fc·√2) in Hz, cut at ``top_hz``; a band starting above it is left empty (its floor
    NaN: a sample rate too low for it)."""
    return [(c / math.sqrt(2), min(c * math.sqrt(2), top_hz)) for c in centres_hz]


def _line_db(power_rel: np.ndarray, bins: np.ndarray, half: int) -> np.ndarray:
    """Level (dB re the fundamental) of the line peaking within ±half bins of each bin, scalloping undone; each
    phase's peak and level, averaged over the phases."""
    return line_levels_db(np.ascontiguousarray(np.atleast_2d(power_rel)), np.asarray(bins, dtype=np.int64), half)


def _harmonics(spec: CurrentSpectrum, f_top: float, max_harmonic: int) -> tuple[float, float]:
    """(THD in dB, share of the odd harmonics in the harmonic power) from harmonics 2 … max_harmonic below f_top,
    harmonic powers averaged over the phases."""
    h = [k for k in range(2, max_harmonic + 1) if k * spec.fundamental_hz <= f_top]
    if not h:
        return math.nan, math.nan
    p = peak_powers(spec.power_rel, spec.bins_of([k * spec.fundamental_hz for k in h]), 1).tolist()
    total = sum(p)
    thd_db = 10 * math.log10(max(total, TINY))
    return thd_db, sum(v for k, v in zip(h, p, strict=True) if k % 2 == 1) / total if total > 0 else 0.0
