"""Hot-swap against a real ``epg serve --workers 2``: a client loop classifies while a second model is activated
and rolled back; no request fails, every answer names one of the two versions, and each switch reaches every
answer within 1 s (connections are not reused, so the requests spread over both workers)."""

from __future__ import annotations

import threading
import time

import httpx
import pytest
from live_server import Server
from model_variants import variant

from monitor.wire import BINARY_TYPE, encode_binary

pytestmark = [pytest.mark.slow, pytest.mark.system]
KEY = {"X-API-Key": "hot-swap"}
CLIENTS = 3
SWITCH_S = 1.0


def _classify_loop(url: str, body: bytes, params: dict, stop: threading.Event, out: list) -> None:
    with httpx.Client(base_url=url, timeout=60.0, limits=httpx.Limits(max_keepalive_connections=0)) as client:
        while not stop.is_set():
            sent = time.monotonic()
            try:
                r = client.post("/v1/classify", content=body, params=params, headers={"Content-Type": BINARY_TYPE})
                version = r.json()["model"]["version"] if r.status_code == 200 else None
                out.append((sent, time.monotonic(), r.status_code, version))
            except httpx.HTTPError as exc:
                out.append((sent, time.monotonic(), repr(exc), None))


def _switch(client: httpx.Client, path: str) -> tuple[float, str]:
    r = client.post(path, headers=KEY)
    assert r.status_code == 200, r.text
    return time.monotonic(), r.json()["active"]


def test_activate_and_roll_back_under_load(window, tmp_path):
    server = Server(workers=2, timeout_s=600, env={"EPG_API_KEY": KEY["X-API-Key"]})
    try:
        client = httpx.Client(base_url=server.url, timeout=60.0)
        old = client.get("/v1/models").json()["active"]
        path = variant(tmp_path)
        with open(path, "rb") as f, open(path.with_suffix(".card.json"), "rb") as g:
            r = client.post("/v1/models", files={"model": f, "card": g}, headers=KEY)
        assert r.status_code == 201, r.text
        new = r.json()["id"]
        body, params = encode_binary(window)
        stop, answers = threading.Event(), []
        loops = [threading.Thread(target=_classify_loop, args=(server.url, body, params, stop, answers))
                 for _ in range(CLIENTS)]
        for t in loops:
            t.start()
        time.sleep(3.0)
        activated, active = _switch(client, f"/v1/models/{new}/activate")
        assert active == new
        time.sleep(4.0)
        rolled_back, active = _switch(client, "/v1/models/rollback")
        assert active == old
        time.sleep(4.0)
        stop.set()
        for t in loops:
            t.join(timeout=120)
    finally:
        server.stop()
    failed = [a for a in answers if a[2] != 200]
    versions = {a[3] for a in answers}
    # the latest request sent after a switch that still got the version before it: the switch's lag
    lag_new = max((a[0] - activated for a in answers if activated < a[0] < rolled_back and a[3] == old), default=0)
    lag_old = max((a[0] - rolled_back for a in answers if a[0] > rolled_back and a[3] == new), default=0)
    print(f"hot-swap: {len(answers)} requests over {CLIENTS} clients, {len(failed)} failed; versions "
          f"{sorted(versions)}; old version answered up to {lag_new:.2f} s after the activation, the rolled-back "
          f"one up to {lag_old:.2f} s after the rollback")
    assert not failed, failed[:5]
    assert versions == {old, new}
    assert lag_new <= SWITCH_S and lag_old <= SWITCH_S
    assert any(a[3] == new for a in answers if a[0] > activated + SWITCH_S and a[1] < rolled_back)
