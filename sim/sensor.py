"""Sensor model: what an ammeter and a voltmeter on a CAN bus deliver from a simulated run (issue 5).

The chain, per channel: anti-alias filter and decimation from the simulation rate to the window rate, a window
cut at a random start (so the supply phase at the window's start is random), additive white noise at a given
SNR, gain and offset error, and an ADC (quantisation and clipping at its rails). Everything random is drawn
first into a JSON-friendly dict (:meth:`SensorModel.draw`); :meth:`SensorModel.apply` is deterministic given
that dict, so a window is reproducible from its seed or from its recorded draws alone.

SNR is the fundamental's power over the noise power in 0 to fs/2 of the window rate, per channel: white noise
of variance (A²/2)·10^(−SNR/10), A the channel's fundamental amplitude in the clean window. Noise is added
after the anti-alias filter (it models the sensor and ADC electronics, white up to the window's Nyquist) and
before the gain error, so the gain error does not change the SNR.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np
from scipy.signal import firwin, kaiserord, resample_poly

from sim.params import ParameterError
from sim.spectrum import dominant_line

#: The anti-alias filter passes 0 to PASSBAND_FRACTION × the output Nyquist rate flat and attenuates by
#: STOPBAND_ATTENUATION_DB from the output Nyquist rate on, so nothing aliases below PASSBAND_FRACTION × Nyquist.
PASSBAND_FRACTION = 0.8
STOPBAND_ATTENUATION_DB = 100.0


@dataclass(frozen=True)
class SensorWindow:
    """One measured window: three-phase currents and line voltages (v_ab, v_bc, v_ca), and its draws."""

    current_a: np.ndarray
    voltage_v: np.ndarray | None
    fs_hz: float
    draws: dict


@dataclass(frozen=True)
class SensorModel:
    """Measurement chain between simulator and window; ``None`` switches a stage off.

    ``current_snr_db``/``voltage_snr_db``: fundamental over broadband noise power (dB); ``gain_error_std``:
    relative standard deviation of each channel's gain (1 + g); ``*_offset_std_*``: standard deviation of each
    channel's offset; ``adc_bits`` with the ADC's full-scale ranges ±``current_range_a`` and ±``voltage_range_v``.
    """

    fs_hz: float = 10000.0
    window_s: float = 1.0
    current_snr_db: float | None = None
    voltage_snr_db: float | None = None
    gain_error_std: float = 0.0
    current_offset_std_a: float = 0.0
    voltage_offset_std_v: float = 0.0
    adc_bits: int | None = None
    current_range_a: float = 100.0
    voltage_range_v: float = 1000.0

    def __post_init__(self) -> None:
        checks = {
            "fs_hz": 100.0 <= self.fs_hz <= 1e6,
            "window_s": 0.0 < self.window_s <= 3600.0,
            "current_snr_db": self.current_snr_db is None or -20.0 <= self.current_snr_db <= 200.0,
            "voltage_snr_db": self.voltage_snr_db is None or -20.0 <= self.voltage_snr_db <= 200.0,
            "gain_error_std": 0.0 <= self.gain_error_std <= 0.5,
            "current_offset_std_a": 0.0 <= self.current_offset_std_a <= 1e3,
            "voltage_offset_std_v": 0.0 <= self.voltage_offset_std_v <= 1e4,
            "adc_bits": self.adc_bits is None or (isinstance(self.adc_bits, int) and 2 <= self.adc_bits <= 32),
            "current_range_a": 0.0 < self.current_range_a <= 1e5,
            "voltage_range_v": 0.0 < self.voltage_range_v <= 1e6,
        }
        for name, ok in checks.items():
            if not ok:
                raise ParameterError(f"SensorModel.{name} = {getattr(self, name)!r} is outside its allowed range")

    @property
    def window_samples(self) -> int:
        return int(round(self.window_s * self.fs_hz))

    def quantisation_step(self, full_scale: float) -> float | None:
        """ADC step for a ±``full_scale`` range (None without an ADC)."""
        return None if self.adc_bits is None else 2 * full_scale / 2**self.adc_bits

    def windows(self, current_a: np.ndarray, voltage_v: np.ndarray | None, fs_hz: float,
                rng: np.random.Generator, count: int = 1) -> list[SensorWindow]:
        """``count`` windows of a record sampled at ``fs_hz``, each at its own random start."""
        cur, vol = self.decimate(current_a, voltage_v, fs_hz)
        return [self._window(cur, vol, self.draw(rng, cur.shape[0], fs_hz)) for _ in range(count)]

    def replay(self, current_a: np.ndarray, voltage_v: np.ndarray | None, fs_hz: float,
               draws: dict) -> SensorWindow:
        """The window that ``draws`` (from :meth:`draw`, e.g. read back from a manifest) describe."""
        cur, vol = self.decimate(current_a, voltage_v, fs_hz)
        return self._window(cur, vol, draws)

    def decimate(self, current_a: np.ndarray, voltage_v: np.ndarray | None,
                 fs_hz: float) -> tuple[np.ndarray, np.ndarray | None]:
        """Anti-alias filter and resample whole records to the window rate."""
        current_a = _three_phase(current_a, "current_a")
        if voltage_v is not None and np.shape(voltage_v) != current_a.shape:
            raise ValueError(f"voltage_v has shape {np.shape(voltage_v)}, current_a {current_a.shape}: "
                             "they must be sampled together")
        cur = decimate(current_a, fs_hz, self.fs_hz)
        vol = None if voltage_v is None else decimate(_three_phase(voltage_v, "voltage_v"), fs_hz, self.fs_hz)
        return cur, vol

    def draw(self, rng: np.random.Generator, n_decimated: int, fs_in_hz: float) -> dict:
        """Every random choice for one window, JSON-friendly: start sample, noise seed, gains and offsets."""
        edge = edge_samples(fs_in_hz, self.fs_hz)
        last = n_decimated - edge - self.window_samples
        if last < edge:
            raise ValueError(
                f"record too short: {n_decimated} samples at {self.fs_hz:g} Hz after decimation, need "
                f"{self.window_samples} for a {self.window_s:g} s window plus {edge} at each end (filter edges)")
        start = int(rng.integers(edge, last + 1))
        return {"start_sample": start, "start_s": start / self.fs_hz, **self.channel_draws(rng)}

    def channel_draws(self, rng: np.random.Generator) -> dict:
        """The draws of a window that are not its start (also a stream's, :class:`SensorStream`): noise seed,
        each channel's gain and offset."""
        return {
            "noise_seed": int(rng.integers(0, 2**63 - 1)),
            "current_gain": (1 + self.gain_error_std * rng.standard_normal(3)).tolist(),
            "current_offset_a": (self.current_offset_std_a * rng.standard_normal(3)).tolist(),
            "voltage_gain": (1 + self.gain_error_std * rng.standard_normal(3)).tolist(),
            "voltage_offset_v": (self.voltage_offset_std_v * rng.standard_normal(3)).tolist(),
        }

    def _window(self, cur: np.ndarray, vol: np.ndarray | None, draws: dict) -> SensorWindow:
        sl = slice(draws["start_sample"], draws["start_sample"] + self.window_samples)
        i, v = self.measure(cur[sl], None if vol is None else vol[sl], draws,
                            np.random.default_rng(draws["noise_seed"]))
        return SensorWindow(i, v, self.fs_hz, draws)

    def measure(self, cur: np.ndarray, vol: np.ndarray | None, draws: dict,
                noise: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
        """Noise, gain and offset, ADC on samples already at the window rate (a window, or a stream's chunk)."""
        i = self._channel(cur, self.current_snr_db, draws["current_gain"], draws["current_offset_a"],
                          self.current_range_a, noise)
        v = None if vol is None else self._channel(vol, self.voltage_snr_db, draws["voltage_gain"],
                                                   draws["voltage_offset_v"], self.voltage_range_v, noise)
        return i, v

    def _channel(self, x: np.ndarray, snr_db: float | None, gain: list[float], offset: list[float],
                 full_scale: float, noise: np.random.Generator) -> np.ndarray:
        """Noise at the SNR, then gain and offset, then the ADC. The noise is drawn even when off, so that the
        voltage's noise stream is the same whether or not the current is noisy."""
        white = noise.standard_normal(x.shape)
        if snr_db is not None:
            _, amplitude = dominant_line(x.T, self.fs_hz)
            x = x + white * (amplitude / math.sqrt(2) * 10 ** (-snr_db / 20))
        y = x * np.asarray(gain) + np.asarray(offset)
        step = self.quantisation_step(full_scale)
        if step is None:
            return y
        top = 2 ** (self.adc_bits - 1)
        return np.clip(np.round(y / step), -top, top - 1) * step


def _three_phase(x: np.ndarray, name: str) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {x.shape}")
    return x


def _ratio(fs_in_hz: float, fs_out_hz: float) -> Fraction:
    ratio = Fraction(fs_out_hz / fs_in_hz).limit_denominator(1000)
    if ratio > 1 or not math.isclose(float(ratio), fs_out_hz / fs_in_hz, rel_tol=1e-12):
        raise ValueError(f"cannot decimate {fs_in_hz:g} Hz to {fs_out_hz:g} Hz: need a rational ratio up/down "
                         "<= 1 with down <= 1000 (simulate at a rate at or above the window rate)")
    return ratio


@lru_cache(maxsize=8)
def anti_alias_filter(up: int, down: int) -> np.ndarray:
    """Kaiser-window FIR lowpass at the upsampled rate (unit DC gain): flat to PASSBAND_FRACTION of the output
    Nyquist rate, STOPBAND_ATTENUATION_DB down from the output Nyquist rate on."""
    nyquist_out = 0.5 / down  # in cycles per upsampled sample
    f_pass, f_stop = PASSBAND_FRACTION * nyquist_out, nyquist_out
    numtaps, beta = kaiserord(STOPBAND_ATTENUATION_DB, (f_stop - f_pass) * 2)
    h = firwin(numtaps | 1, (f_pass + f_stop) / 2, window=("kaiser", beta), fs=1.0)
    h.flags.writeable = False
    return h


def edge_samples(fs_in_hz: float, fs_out_hz: float) -> int:
    """Output samples at each end of a decimated record that the filter's start-up transient reaches."""
    ratio = _ratio(fs_in_hz, fs_out_hz)
    if ratio == 1:
        return 0
    return math.ceil(anti_alias_filter(ratio.numerator, ratio.denominator).size / 2 / ratio.denominator) + 1


def decimate(x: np.ndarray, fs_in_hz: float, fs_out_hz: float) -> np.ndarray:
    """Resample along axis 0 from ``fs_in_hz`` to ``fs_out_hz`` through :func:`anti_alias_filter` (zero phase)."""
    ratio = _ratio(fs_in_hz, fs_out_hz)
    if ratio == 1:
        return np.array(x, dtype=float)
    up, down = ratio.numerator, ratio.denominator
    return resample_poly(x, up, down, axis=0, window=np.array(anti_alias_filter(up, down)))


class SensorStream:
    """The sensor model on a continuous record that comes in chunks at the simulation rate (a running scenario):
    measured samples out at the window rate, each output sample what decimating the whole record would give it —
    the anti-alias filter runs across chunk boundaries, holding back :attr:`edge_in` input samples for the
    filter's support — then noise at the SNR (re each chunk's fundamental), gain and offset, and the ADC.

    The first :attr:`edge_in` input samples only feed the filter: they precede the stream's sample 0 (a
    pre-roll). Integer decimation factors only (20 kHz to 10 kHz)."""

    def __init__(self, sensor: SensorModel, fs_in_hz: float, rng: np.random.Generator) -> None:
        ratio = _ratio(fs_in_hz, sensor.fs_hz)
        if ratio.numerator != 1:
            raise ParameterError(f"a sensor stream decimates by an integer factor: {fs_in_hz:g} Hz to "
                                 f"{sensor.fs_hz:g} Hz is not one")
        self.sensor, self.fs_in_hz, self.factor = sensor, fs_in_hz, ratio.denominator
        self.edge_out = edge_samples(fs_in_hz, sensor.fs_hz)
        self.edge_in = self.edge_out * self.factor
        self.draws = sensor.channel_draws(rng)
        self._noise = np.random.default_rng(self.draws["noise_seed"])
        self._held = np.zeros((0, 6))

    def push(self, current_a: np.ndarray, voltage_v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Measured currents and voltages (m, 3) that the samples so far complete (m may be 0)."""
        x = np.concatenate([self._held, np.hstack([_three_phase(current_a, "current_a"),
                                                   _three_phase(voltage_v, "voltage_v")])])
        q, e = self.factor, self.edge_in
        m = (x.shape[0] - 1 - 2 * e) // q + 1 if x.shape[0] > 2 * e else 0
        if m <= 0:
            self._held = x
            return np.zeros((0, 3)), np.zeros((0, 3))
        support = x[:e + q * (m - 1) + e + 1]
        y = decimate(support, self.fs_in_hz, self.sensor.fs_hz)[self.edge_out:self.edge_out + m]
        self._held = x[q * m:]
        i, v = self.sensor.measure(y[:, :3], y[:, 3:], self.draws, self._noise)
        return i, v
