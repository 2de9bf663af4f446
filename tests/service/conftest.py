"""The service's fixtures: a simulated window, the app through TestClient, a real ``epg serve`` on loopback."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest
from fastapi.testclient import TestClient

from monitor.models import DEFAULT_MODEL
from monitor.serving import ServedModel, load_served
from monitor.window import Window
from service.app import create_app
from service.settings import Settings
from sim.asset import Asset
from sim.params import OperatingPoint
from sim.sensor import SensorModel
from sim.simulate import SolverOptions, simulate

ROOT = Path(__file__).resolve().parents[2]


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


@pytest.fixture(scope="module")
def client() -> Iterator[TestClient]:
    with TestClient(create_app(Settings())) as c:
        yield c


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python3 -m epg serve`` in a subprocess on a free loopback port, ready when /v2/health/ready says so."""

    def __init__(self, workers: int = 1, timeout_s: float = 120.0):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        self.log = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would stall the server
        self.proc = subprocess.Popen([sys.executable, "-m", "epg", "serve", "--port", str(self.port), "--workers",
                                      str(workers)], cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(f"epg serve exited {self.proc.returncode}: {self.log.read()}")
            try:
                if httpx.get(f"{self.url}/v2/health/ready", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.3)
        self.stop()
        raise RuntimeError(f"epg serve not ready within {timeout_s} s")

    def stop(self) -> int:
        self.proc.terminate()
        try:
            return self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()


@pytest.fixture(scope="session")
def server() -> Iterator[Server]:
    s = Server(workers=1)
    yield s
    s.stop()
