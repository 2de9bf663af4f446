"""Windows for the monitor tests: synthetic motor currents with known content, and simulated runs (shared)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from synthetic import PAPER, motor_signals

from monitor.window import Window
from sim.asset import Asset
from sim.params import OperatingPoint
from sim.sensor import SensorModel
from sim.simulate import SolverOptions, simulate

#: Simulated points (docs/model.md §9 with the in-phase preset), named by what sim.labels.label_run calls them.
SIM_POINTS = {
    "chaotic": OperatingPoint(damping_ratio=0.02, wear_um=15.0),
    "period_2": OperatingPoint(damping_ratio=0.16, wear_um=15.0),
    "default": OperatingPoint(),
}


@pytest.fixture(scope="session")
def asset() -> Asset:
    return Asset.from_preset(PAPER)


@pytest.fixture(scope="session")
def make_window(asset: Asset) -> Callable[..., Window]:
    """Window of :func:`motor_signals` with white noise at ``snr_db`` on the current (seeded), ``phases`` 3 or 1."""

    def make(*, snr_db: float | None = None, seed: int = 0, phases: int = 3, with_voltage: bool = True,
             speed_rpm: float | None = None, **signal) -> Window:
        current, voltage, _ = motor_signals(**signal)
        if snr_db is not None:
            sigma = np.std(current, axis=0) * 10 ** (-snr_db / 20)
            current = current + sigma * np.random.default_rng(seed).standard_normal(current.shape)
        fs = signal.get("fs_hz", 10000.0)
        return Window(current if phases == 3 else current[:, 0], voltage if with_voltage else None, fs, asset,
                      speed_rpm)

    return make


@pytest.fixture(scope="session")
def sim_runs():
    """Simulated runs at 20 kHz, 1.2 s after a 0.5 s transient (shared by every monitor test module)."""
    return {name: simulate("paper", op, duration_s=1.2, transient_s=0.5,
                           options=SolverOptions(sample_rate_hz=20000.0)) for name, op in SIM_POINTS.items()}


@pytest.fixture(scope="session")
def sim_windows(sim_runs, asset):
    """One 1 s, 10 kHz window per simulated run through a clean sensor (seed 0): name → (Window, run)."""
    sensor = SensorModel()
    out = {}
    for name, run in sim_runs.items():
        sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
        out[name] = (Window(sw.current_a, sw.voltage_v, sw.fs_hz, asset), run)
    return out
