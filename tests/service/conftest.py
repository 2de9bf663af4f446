"""The service's fixtures: a simulated window, the app through TestClient, a real ``epg serve`` on loopback."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
from fastapi.testclient import TestClient
from live_server import Server

from monitor.models import DEFAULT_MODEL
from monitor.serving import ServedModel, load_served
from monitor.store import db
from monitor.window import Window
from service.app import create_app
from service.settings import Settings
from sim.asset import Asset
from sim.params import OperatingPoint
from sim.sensor import SensorModel
from sim.simulate import SolverOptions, simulate


@pytest.fixture(scope="session")
def served() -> ServedModel:
    return load_served(DEFAULT_MODEL)


@pytest.fixture(scope="session")
def run20k():
    """A chaotic point (MODEL.md 9, in-phase preset) simulated at 20 kHz, 1.2 s after a 0.5 s transient."""
    return simulate("paper", OperatingPoint(damping_ratio=0.02, wear_um=15.0), duration_s=1.2, transient_s=0.5,
                    options=SolverOptions(sample_rate_hz=20000.0))


@pytest.fixture(scope="session")
def window(run20k) -> Window:
    """One 1 s, 10 kHz window of it through the sensor model at 50 dB, 16-bit ADC (three currents, voltages)."""
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0, adc_bits=16)
    sw = sensor.windows(run20k.i_abc_a, run20k.v_ll_v, run20k.fs_hz, np.random.default_rng(0))[0]
    return Window(sw.current_a, sw.voltage_v, sw.fs_hz, Asset.from_preset(run20k.model.preset))


def _migrated(data_dir, **overrides) -> Settings:
    settings = Settings(data_dir=data_dir, **overrides)
    engine = db.engine_for(settings.store_url)
    db.upgrade(engine)
    engine.dispose()
    return settings


@pytest.fixture
def make_settings(tmp_path):
    """``make_settings(**overrides)``: Settings over a new store, migrated as ``epg serve`` would before starting."""
    return lambda **overrides: _migrated(tmp_path / "store", **overrides)


@pytest.fixture(scope="module")
def client(tmp_path_factory) -> Iterator[TestClient]:
    with TestClient(create_app(_migrated(tmp_path_factory.mktemp("store")))) as c:
        yield c


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    s = Server(workers=1)
    yield s
    s.stop()
