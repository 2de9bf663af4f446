"""The data-quality gate: every reason, and no refusal of good windows (synthetic, simulated, quantised)."""

import dataclasses
import itertools

import numpy as np
import pytest
from synthetic import motor_signals

from monitor.analysis import window_rows
from monitor.classifier import WindowFeatures
from monitor.quality import REASON_CODES, QualityLimits, assess
from monitor.window import Window
from sim.sensor import SensorModel


def gate(window, **limits):
    """The gate's verdict as the window's analysis gives it (rows, then the spectrum, then the gate)."""
    return WindowFeatures(quality_limits=QualityLimits(**limits)).analyse(window).quality


def codes(window, **limits) -> tuple[str, ...]:
    verdict = gate(window, **limits)
    assert verdict.ok == (not verdict.codes) and set(verdict.codes) <= set(REASON_CODES)
    assert all(r.message for r in verdict.reasons)
    return verdict.codes


def test_good_windows_pass(make_window, sim_windows, sim_runs, asset):
    assert codes(make_window(snr_db=60)) == ()
    assert codes(make_window(snr_db=60, phases=1, with_voltage=False)) == ()
    for w, _ in sim_windows.values():
        assert codes(w) == ()
    # An ADC's steps hold the top value for a few samples at every peak (more so noise-free): not clipping.
    run = sim_runs["default"]
    for bits, snr_db, seed in itertools.product((12, 16), (None, 60.0), range(3)):
        adc = SensorModel(adc_bits=bits, current_range_a=50.0, voltage_range_v=800.0, current_snr_db=snr_db)
        sw = adc.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(seed))[0]
        assert codes(Window(sw.current_a, sw.voltage_v, sw.fs_hz, asset)) == (), (bits, snr_db, seed)
    assert gate(make_window()).to_dict() == {"ok": True, "reasons": []}


def test_the_spectral_checks_need_the_spectrum(make_window):
    w = make_window()
    with pytest.raises(ValueError, match="spectrum"):
        assess(w, window_rows(w), None)


def test_non_finite_is_reported_alone(make_window):
    w = make_window()
    current = w.current_a.copy()
    current[100, 1] = np.nan
    voltage = w.voltage_v.copy()
    voltage[5:7, 0] = np.inf
    verdict = gate(dataclasses.replace(w, current_a=current, voltage_v=voltage))
    assert verdict.codes == ("non_finite", "non_finite")
    assert "1 current samples" in verdict.reasons[0].message and "2 voltage samples" in verdict.reasons[1].message


def test_too_short(make_window):
    assert codes(make_window(duration_s=0.3)) == ("too_short",)
    assert codes(make_window(duration_s=0.6), min_supply_periods=40) == ("too_short",)
    assert codes(make_window(duration_s=0.6)) == ()


def test_sample_rate_too_low_for_the_mesh_lines(make_window):
    # f_s + 2 f_mesh at synchronous speed = 50 + 2 × 700 Hz: needs 3625 Hz at 80 % of Nyquist.
    verdict = gate(make_window(fs_hz=3000.0))
    assert verdict.codes == ("sample_rate_too_low",) and "3625 Hz" in verdict.reasons[0].message
    assert codes(make_window(fs_hz=4000.0)) == ()


def test_clipped_flat_tops(make_window, sim_runs, asset):
    w = make_window(snr_db=60)
    rail = 0.9 * np.max(np.abs(w.current_a))
    assert codes(dataclasses.replace(w, current_a=np.clip(w.current_a, -rail, rail))) == ("clipped",)
    volts = 0.95 * np.max(w.voltage_v)
    assert codes(dataclasses.replace(w, voltage_v=np.clip(w.voltage_v, -volts, volts))) == ("clipped",)
    # A 16-bit ADC whose ±16 A range the 11.9 A RMS (16.8 A peak) current just exceeds.
    run = sim_runs["default"]
    sw = SensorModel(adc_bits=16, current_range_a=16.0).windows(run.i_abc_a, None, run.fs_hz,
                                                                 np.random.default_rng(0))[0]
    assert codes(Window(sw.current_a, None, sw.fs_hz, asset)) == ("clipped",)


def test_dc_only_and_dead_channels(make_window, asset):
    assert codes(Window(np.full((10000, 3), 3.0), None, 1e4, asset)) == ("dc_only",)
    assert codes(Window(np.zeros(10000), None, 1e4, asset)) == ("dc_only",)
    w = make_window()
    assert codes(dataclasses.replace(w, voltage_v=np.zeros_like(w.voltage_v))) == ("dc_only",)


def test_no_fundamental_and_wrong_supply_frequency(asset):
    noise = np.random.default_rng(0).standard_normal((10000, 3))
    assert codes(Window(noise, None, 1e4, asset)) == ("no_fundamental",)
    current, voltage, _ = motor_signals(f0_hz=60.0)
    verdict = gate(Window(current, voltage, 1e4, asset))
    assert verdict.codes == ("wrong_supply_frequency",) and "60.00 Hz" in verdict.reasons[0].message
    current, voltage, _ = motor_signals(f0_hz=51.0)  # within 5 %
    assert codes(Window(current, voltage, 1e4, asset)) == ()


@pytest.mark.parametrize(("snr_db", "expected"), [(25.0, ("too_noisy",)), (32.0, ("too_noisy",)), (40.0, ())])
def test_too_noisy_to_decide(make_window, snr_db, expected):
    # Floor ≈ −SNR − 36.8 dB per bin against the default limit of −70 dB: refused below about 33 dB.
    assert codes(make_window(snr_db=snr_db)) == expected
    assert codes(make_window(snr_db=snr_db), max_noise_floor_db=-50.0) == ()
