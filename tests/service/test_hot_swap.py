"""Hot-swap against a real ``epg serve --workers 2``: a client loop classifies while a second model is activated
and rolled back; no request fails, every answer names one of the two versions, and each switch reaches every
request that arrives 1 s after it (connections are not reused, so the requests spread over both workers). A
request's arrival is its answer's receipt less the latency the answer reports (counted from its arrival)."""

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
                received = time.monotonic()
                a = r.json() if r.status_code == 200 else None
                # when the server took the request up: its answer's latency counts from the request's arrival
                arrived = received - a["latency_ms"] / 1e3 if a else received
                out.append((sent, arrived, r.status_code, a["model"]["version"] if a else None))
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
    # the latest request that reached a worker after a switch and still got the version before it: the lag
    # (by the client's send time too, which adds the connection's set-up and queueing on a loaded machine)
    def lag(at: float, until: float, stale: str, when: int) -> float:
        return max((a[when] - at for a in answers if at < a[when] < until and a[3] == stale), default=0.0)

    lag_new, lag_old = lag(activated, rolled_back, old, 1), lag(rolled_back, float("inf"), new, 1)
    print(f"hot-swap: {len(answers)} requests over {CLIENTS} clients, {len(failed)} failed; versions "
          f"{sorted(versions)}; the old version answered requests arriving up to {lag_new:.2f} s after the "
          f"activation (sent up to {lag(activated, rolled_back, old, 0):.2f} s after), the rolled-back one up to "
          f"{lag_old:.2f} s after the rollback (sent {lag(rolled_back, float('inf'), new, 0):.2f} s)")
    assert not failed, failed[:5]
    assert versions == {old, new}
    assert lag_new <= SWITCH_S and lag_old <= SWITCH_S
    assert any(a[3] == new for a in answers if a[1] > activated + SWITCH_S and a[1] < rolled_back)
