"""The image as a user runs it (system test): ``.ci/podman.sh`` builds it (``.ci/run`` starts that in the
background); here it runs under podman with its port published on loopback, turns healthy through its own
HEALTHCHECK (``podman healthcheck run``), classifies a committed window over REST with the regime the shipped
model gives it in-process, refuses bad windows with a 4xx and the reason, and stops on SIGTERM.

Outside CI, without a build (``bash .ci/podman.sh``), the tests skip with the reason; with
``EPG_REQUIRE_SYSTEM=1`` that is a failure (tests/conftest.py)."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
STATE = Path(os.environ.get("EPG_PODMAN_STATE", ROOT / ".ci/out/podman"))
#: how long to wait for a build under way (a cold one, base image included, took ~10 min here)
BUILD_TIMEOUT_S = float(os.environ.get("EPG_PODMAN_BUILD_TIMEOUT_S", 2400))
HEALTHY_TIMEOUT_S = 180.0
#: the shipped model's committed windows (16-bit ADC codes) and its answers on them (tests/monitor/data)
WINDOWS = ROOT / "tests/monitor/data/default_model_windows.npz"
EXPECTED = ROOT / "tests/monitor/data/default_model_expected.json"
CLASSIFIED = "damping_0.16_wear_15um"  # a window the model classifies (the other one it abstains on)
NUMBA_CACHE_DIR = "/var/cache/epg/numba"  # docker/Dockerfile's
#: a digest of the project's packages as installed under ROOT_DIR (default: this interpreter's site-packages)
PACKAGES_DIGEST = """
import hashlib, pathlib, sys, sysconfig
root = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else sysconfig.get_paths()["purelib"])
h = hashlib.sha256()
for package in ("epg", "service", "monitor", "sim"):
    for f in sorted((root / package).rglob("*")):
        if f.is_file() and "__pycache__" not in f.parts:
            h.update(f.relative_to(root).as_posix().encode())
            h.update(f.read_bytes())
print(h.hexdigest())
"""

pytestmark = [pytest.mark.system, pytest.mark.slow]


def podman(*args: str, timeout: float = 120, check: bool = True) -> subprocess.CompletedProcess:
    env = {**os.environ, "CONTAINERS_CONF": str(ROOT / "docker/containers.conf")}
    return subprocess.run(["podman", *args], capture_output=True, text=True, timeout=timeout, check=check, env=env)


def _alive(pid_file: Path) -> bool:
    try:
        os.kill(int(pid_file.read_text()), 0)
    except (OSError, ValueError):
        return False
    return True


def built_image() -> str:
    """The image .ci/podman.sh built, once its status file says so; waits while its build runs."""
    status, pid = STATE / "status", STATE / "pid"
    deadline = time.monotonic() + BUILD_TIMEOUT_S
    while not status.exists():
        if not pid.exists() or not _alive(pid):
            pytest.skip(f"no image build: run `bash .ci/podman.sh` (status file {status} absent, no build running)")
        if time.monotonic() > deadline:
            pytest.fail(f"the image build did not finish in {BUILD_TIMEOUT_S:.0f} s (log: {STATE / 'build.log'})")
        time.sleep(5)
    word, _, rest = status.read_text().strip().partition(" ")
    if word != "ok":
        log = (STATE / "build.log").read_text(errors="replace")[-4000:]
        pytest.fail(f"the image build failed ({rest}); the end of {STATE / 'build.log'}:\n{log}")
    return rest


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def image() -> str:
    if shutil.which("podman") is None:
        pytest.skip("podman is not installed")
    return built_image()


@pytest.fixture(scope="module")
def container(image: str) -> Iterator[tuple[str, str]]:
    """(name, base URL) of the image running detached, once its healthcheck passes; removed afterwards."""
    name, port = f"epg-test-{os.getpid()}", free_port()
    podman("run", "-d", "--name", name, "-p", f"127.0.0.1:{port}:8000", image)
    try:
        deadline = time.monotonic() + HEALTHY_TIMEOUT_S
        while podman("healthcheck", "run", name, check=False).returncode != 0:
            state = podman("inspect", "--format", "{{.State.Status}}", name).stdout.strip()
            if state != "running" or time.monotonic() > deadline:
                logs = podman("logs", name, check=False)
                pytest.fail(f"container {state}, not healthy in {HEALTHY_TIMEOUT_S:.0f} s:\n{logs.stdout}{logs.stderr}")
            time.sleep(1)
        yield name, f"http://127.0.0.1:{port}"
    finally:
        podman("rm", "--force", "--time", "5", name, check=False)


def compiled_kernels(name: str) -> list[str]:
    """numba's cached machine code in the container (one .nbc file per compiled signature)."""
    found = podman("exec", name, "find", NUMBA_CACHE_DIR, "-name", "*.nbc").stdout.split()
    return sorted(found)


def committed_window(name: str) -> dict:
    """A committed window as the JSON body of POST /v1/classify: one array per channel, in A and V."""
    with np.load(WINDOWS) as f:
        current = f[f"{name}_current"] * float(f["current_lsb_a"])
        voltage = f[f"{name}_voltage"] * float(f["voltage_lsb_v"])
        return {"current_a": current.T.tolist(), "voltage_v": voltage.T.tolist(), "fs_hz": float(f["fs_hz"])}


def test_the_image_keeps_its_healthcheck_and_runs_as_a_user(image, container):
    name, _ = container
    assert "/v2/health/ready" in podman("image", "inspect", "--format", "{{json .Config.Healthcheck}}", image).stdout
    uid = podman("exec", name, "id", "-u").stdout.strip()
    assert uid != "0"
    assert podman("exec", name, "test", "-w", NUMBA_CACHE_DIR, check=False).returncode == 0


def test_the_image_holds_this_checkouts_code(container):
    name, _ = container
    here = subprocess.run([sys.executable, "-c", PACKAGES_DIGEST, str(ROOT)], capture_output=True, text=True,
                          check=True).stdout
    there = podman("exec", name, "python3", "-c", PACKAGES_DIGEST).stdout
    assert there == here, "the image was built from other code: rebuild it (bash .ci/podman.sh)"


def test_a_committed_window_gets_the_shipped_models_regime_without_compiling(container):
    name, url = container
    expected = json.loads(EXPECTED.read_text())["windows"][CLASSIFIED]
    before = compiled_kernels(name)
    assert before, "the image holds no compiled kernels: the build's warm-up did not run"
    r = httpx.post(f"{url}/v1/classify", json=committed_window(CLASSIFIED), timeout=120)
    assert r.status_code == 200, r.text
    answer = r.json()
    assert (answer["label"], answer["status"]) == (expected["label"], expected["status"])
    assert answer["probabilities"] == pytest.approx(expected["probabilities"], abs=1e-9)
    assert answer["model"]["hash"] == json.loads(EXPECTED.read_text())["model_hash"]
    assert compiled_kernels(name) == before  # the build's warm cache served it: no kernel compiled now


def test_bad_windows_are_refused_with_a_4xx_and_the_reason(container):
    _, url = container
    r = httpx.post(f"{url}/v1/classify", json={"current_a": [[1.0, 2.0, 3.0]], "fs_hz": -1}, timeout=30)
    assert r.status_code == 422
    assert r.json()["detail"][0]["loc"] == ["body", "fs_hz"]
    body = np.array([[1.0, np.nan, 3.0]] * 8000, dtype="<f4").tobytes()
    r = httpx.post(f"{url}/v1/classify", params={"fs_hz": 10000, "channels": 3}, content=body,
                   headers={"Content-Type": "application/octet-stream"}, timeout=30)
    assert 400 <= r.status_code < 500, r.text
    assert "finite" in r.text.lower() or "nan" in r.text.lower(), r.text


def test_the_container_stops_cleanly_on_sigterm(container):
    name, _ = container
    podman("stop", "--time", "30", name, timeout=60)
    assert podman("inspect", "--format", "{{.State.ExitCode}}", name).stdout.strip() == "0"
