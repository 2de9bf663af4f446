"""Plausibility: what must become `unknown` (white noise, DC, a square wave, another supply) is named; motor
windows, simulated or synthetic, with and without voltage, clean or at 50 dB, pass."""

import dataclasses

import numpy as np
import pytest
from synthetic import PHASE_SHIFTS, motor_signals

from monitor.analysis import current_spectrum, estimate_speed, window_rows
from monitor.features import CurrentFeatures
from monitor.plausibility import PLAUSIBILITY_CODES, plausibility
from monitor.window import Window
from sim.sensor import SensorModel

T = np.arange(10000)[:, None] / 1e4
FEATURES = CurrentFeatures()


def check(window):
    """The plausibility verdict after the analysis that feeds it (spectrum, speed, features), with no quality
    gate before it: the windows here are what the gate may refuse first."""
    spec = current_spectrum(window, window_rows(window))
    speed = estimate_speed(window, spec)
    return plausibility(window, speed, FEATURES.window_features(window, spec, speed))


def unlike(asset):
    """The four windows no motor-gear system of the asset gives."""
    current, voltage, _ = motor_signals(f0_hz=60.0)
    return {
        "white noise": Window(10.0 * np.random.default_rng(0).standard_normal((10000, 3)), None, 1e4, asset),
        "DC": Window(np.full((10000, 3), 5.0), None, 1e4, asset),
        "square wave": Window(16.0 * np.sign(np.cos(2 * np.pi * 50 * T + PHASE_SHIFTS)), None, 1e4, asset),
        "60 Hz supply": Window(current, voltage, 1e4, asset),
    }


@pytest.mark.parametrize(("name", "expected"), [
    ("white noise", {"not_sinusoidal", "harmonic_distortion", "supply_frequency_off"}),
    ("DC", {"not_sinusoidal", "current_out_of_range"}),
    ("square wave", {"not_sinusoidal", "harmonic_distortion"}),
    ("60 Hz supply", {"supply_frequency_off"}),
])
def test_windows_unlike_a_motor_are_named(asset, name, expected):
    verdict = check(unlike(asset)[name])
    assert not verdict.ok
    assert expected <= set(verdict.codes) <= set(PLAUSIBILITY_CODES), verdict.to_dict()


def test_simulated_and_synthetic_motor_windows_are_plausible(sim_runs, make_window, asset):
    for run in sim_runs.values():
        for snr_db in (None, 50.0):
            sensor = SensorModel(current_snr_db=snr_db, voltage_snr_db=snr_db, adc_bits=16)
            sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(2))[0]
            for voltage in (sw.voltage_v, None):
                for current in (sw.current_a, sw.current_a[:, 0]):
                    verdict = check(Window(current, voltage, sw.fs_hz, asset))
                    assert verdict.ok, verdict.to_dict()
    for slip in (0.001, 0.05, 0.2):
        assert check(make_window(slip=slip, snr_db=60)).ok


def test_current_and_circuit_out_of_the_assets_range(make_window):
    w = make_window(slip=0.04)
    over = check(dataclasses.replace(w, current_a=8 * w.current_a))  # far beyond breakdown
    assert "current_out_of_range" in over.codes and "circuit_mismatch" in over.codes
    swapped = check(dataclasses.replace(w, voltage_v=-w.voltage_v))  # generating, by the wiring
    assert swapped.codes == ("circuit_mismatch",)
