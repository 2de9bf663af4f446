"""A worker pays its first-call costs at start-up: after the app's lifespan has started, a binary and a JSON
window are classified without numba compiling or loading any kernel (a fresh worker's first answer took ~1.2 s
before, every later one a few ms)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from live_server import ROOT

# A fresh interpreter: in this one the other tests have long loaded every kernel.
SCRIPT = r"""
import json, sys
import numpy as np
import numba.core.registry
from fastapi.testclient import TestClient
from monitor.models import DEFAULT_MODEL
from monitor.serving import load_served
from monitor.store import db
from monitor.window import Window
from monitor.wire import BINARY_TYPE, JSON_TYPE, encode_binary, encode_json
from service.app import create_app
from service.settings import Settings

def kernels():
    # every numba dispatcher of the loaded modules -> the signatures it holds (compiled, or loaded from the cache)
    return {f"{name}.{attr}": sorted(map(str, f.signatures)) for name, module in list(sys.modules.items())
            for attr, f in list(vars(module).items()) if isinstance(f, numba.core.registry.CPUDispatcher)}

settings = Settings(data_dir=sys.argv[1], access_log=False)
engine = db.engine_for(settings.store_url)
db.upgrade(engine)
engine.dispose()
with np.load(sys.argv[2]) as f:
    window = Window(f["damping_0.16_wear_15um_current"] * float(f["current_lsb_a"]),
                    f["damping_0.16_wear_15um_voltage"] * float(f["voltage_lsb_v"]), float(f["fs_hz"]),
                    load_served(DEFAULT_MODEL).asset)
body, params = encode_binary(window)
with TestClient(create_app(settings)) as client:
    before = kernels()
    statuses = [client.post("/v1/classify", params=params, content=body, headers={"Content-Type": BINARY_TYPE}),
                client.post("/v1/classify", content=encode_json(window), headers={"Content-Type": JSON_TYPE})]
    after = kernels()
print(json.dumps({"statuses": [r.status_code for r in statuses], "before": before, "after": after}))
"""


@pytest.mark.slow
def test_a_workers_first_requests_load_no_kernel(tmp_path):
    out = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "store"),
                          str(ROOT / "tests/monitor/data/default_model_windows.npz")],
                         cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout.splitlines()[-1])
    assert result["statuses"] == [200, 200]
    assert sum(map(len, result["before"].values())) > 10, "the start-up loaded no kernel"
    grown = {k: v for k, v in result["after"].items() if v != result["before"].get(k, [])}
    assert grown == {}, f"kernels loaded by the first requests, not at start-up: {sorted(grown)}"
