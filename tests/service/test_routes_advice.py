"""The advice routes through the app (TestClient, a migrated SQLite store, the atlas of tests/scripted_atlas.py):
readings posted and validated, the advice, the findings with their webhook deliveries to a real HTTP receiver on
loopback, the prognosis, and /v1/findings as the dashboard reads it."""

from __future__ import annotations

import json
import threading
from datetime import UTC, datetime, timedelta
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from fastapi.testclient import TestClient
from scripted_atlas import write_scripted_atlas

from monitor.feature_ranges import CARD_KEY
from monitor.model_card import read_card, write_card
from monitor.models import DEFAULT_MODEL
from monitor.serving import card_path
from monitor.store import db, history
from service.app import create_app
from service.settings import Settings
from sim import motor as mot
from sim.presets import get_preset

I1_30A = mot.stator_current_for_knob(get_preset("paper").motor, 30.0, 380.0)  # the stator current of I2' = 30 A


@pytest.fixture
def receiver():
    """A webhook receiver on loopback: every POSTed JSON body, in order."""
    got: list[dict] = []

    class Hook(BaseHTTPRequestHandler):
        def do_POST(self):  # noqa: N802 (http.server's name)
            got.append(json.loads(self.rfile.read(int(self.headers["Content-Length"]))))
            self.send_response(204)
            self.end_headers()

        def log_message(self, *args):
            pass

    server = ThreadingHTTPServer(("127.0.0.1", 0), Hook)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{server.server_port}/hook", got
    server.shutdown()
    server.server_close()


def _windows(settings, regime: str, n: int, start: datetime) -> None:
    engine = db.engine_for(settings.store_url)
    with db.sessions(engine).begin() as s:
        history.record(s, "gear-1", [history.Observation(start + timedelta(seconds=60 * i), "can", "classified",
                                                         regime, None, [], "test", current_rms_a=I1_30A,
                                                         voltage_rms_v=380.0) for i in range(n)],
                       history.Retention(None, None))
    engine.dispose()


@pytest.mark.slow
def test_readings_advice_findings_webhooks_and_prognosis(make_settings, tmp_path, receiver):
    url, got = receiver
    settings = make_settings(atlas_path=write_scripted_atlas(tmp_path / "atlas.parquet"), webhook_warning_url=url,
                             prognosis_horizon_h=100.0)
    with TestClient(create_app(settings)) as client:
        assert client.put("/v1/assets/gear-1", json={"preset": "paper"}).status_code == 201
        r = client.get("/v1/assets/gear-1/advice")
        assert r.status_code == 409 and "no stator current" in r.json()["detail"][0]["msg"]
        t0 = datetime(2026, 12, 1, tzinfo=UTC)
        r = client.post("/v1/assets/gear-1/readings", json={
            "time": t0.isoformat(), "stator_current_a": [I1_30A] * 3, "voltage_v": 380, "temperature_rise_c": 50,
            "wear_um": 0})
        assert r.status_code == 201 and r.json()["stator_current_a"] == [I1_30A] * 3
        advice = client.get("/v1/assets/gear-1/advice").json()
        assert advice["status"] == "ok" and advice["expected"]["regime"] == "periodic-1"
        assert advice["window"]["current"]["periodic_current_a"] == [[15.0, 45.0]]
        assert client.get("/v1/assets/gear-1/findings").json() == {"items": []}

        _windows(settings, "chaotic", 3, t0 + timedelta(seconds=60))  # as the CAN monitor writes them
        found = client.get("/v1/assets/gear-1/findings").json()["items"]
        assert [(f["kind"], f["severity"]) for f in found] == [("disagreement", "warning"),  # newest first
                                                                ("regime_change", "warning")]
        assert sorted(g["kind"] for g in got) == ["disagreement", "regime_change"]
        assert all(f["delivered"] == {"url": url, "status": 204} for f in found)
        assert got[0]["time"] == (t0 + timedelta(seconds=180)).isoformat()
        everyone = client.get("/v1/findings").json()["items"]
        assert {f["title"] for f in everyone} == {"warning — regime change", "warning — disagreement"}
        assert len(got) == 2  # a finding is told once

        p = client.get("/v1/assets/gear-1/prognosis").json()
        assert p["running_hours"] == pytest.approx(2 * 60 / 3600) and p["hours_to_threshold"] > 100
        assert p["band_hours"][0] < p["hours_to_threshold"] < p["band_hours"][1]


def test_bad_readings_and_unknown_assets_are_refused(make_settings, tmp_path):
    settings = make_settings(atlas_path=write_scripted_atlas(tmp_path / "atlas.parquet"))
    with TestClient(create_app(settings)) as client:
        client.put("/v1/assets/gear-1", json={"preset": "paper"})
        for body, what in (({}, "at least one"), ({"stator_current_a": [1.0, 2.0]}, "one value or three"),
                           ({"stator_current_a": -1}, "must be in"), ({"voltage_v": 0}, "greater than 0"),
                           ({"wear_um": 5, "flux": 1}, "Extra inputs")):
            r = client.post("/v1/assets/gear-1/readings", json=body)
            assert r.status_code == 422 and what in json.dumps(r.json()), (body, r.json())
        for path in ("/v1/assets/nope/advice", "/v1/assets/nope/findings", "/v1/assets/nope/prognosis"):
            assert client.get(path).status_code == 404
        assert client.post("/v1/assets/nope/readings", json={"wear_um": 1}).status_code == 404
        client.post("/v1/assets/gear-1/readings", json={"stator_current_a": 12})
        r = client.get("/v1/assets/gear-1/advice")
        assert r.status_code == 409 and "temperature" in r.json()["detail"][0]["msg"]


def test_without_an_atlas_the_advice_is_unavailable(make_settings, tmp_path):
    with TestClient(create_app(make_settings(atlas_path=tmp_path / "none.parquet"))) as client:
        client.put("/v1/assets/gear-1", json={"preset": "paper"})
        r = client.get("/v1/assets/gear-1/advice")
        assert r.status_code == 503 and "atlas" in r.json()["detail"][0]["msg"]
        assert client.get("/v1/assets/gear-1/findings").status_code == 200


def _json_window(window, **extra) -> dict:
    return {"current_a": window.current_a.T.tolist(), "voltage_v": window.voltage_v.T.tolist(),
            "fs_hz": window.fs_hz, **extra}


def test_windows_beyond_the_training_features_are_answered_stored_and_found(make_settings, tmp_path, window):
    """The shipped card: a window of the paper's baseline is inside, no finding. A model whose card's ranges leave
    three of the window's features out: each answer names them, the history stores them, and three such windows
    are an outside_envelope warning naming them."""
    with TestClient(create_app(make_settings(atlas_path=write_scripted_atlas(tmp_path / "atlas.parquet")))) as c:
        assert c.put("/v1/assets/gear-1", json={"preset": "paper"}).status_code == 201
        plain = [c.post("/v1/classify", json=_json_window(window, asset_id="gear-1")).json() for _ in range(3)]
        findings = c.get("/v1/assets/gear-1/findings").json()["items"]
    evidence = plain[0]["evidence"]
    assert plain[0]["outside_training_range"] == {}  # a window of the paper's baseline at 50 dB: inside
    assert not [f for f in findings if f["kind"] == "outside_envelope"]

    models = tmp_path / "models"
    models.mkdir()
    (models / "ranged.skops").write_bytes(DEFAULT_MODEL.read_bytes())
    narrow = ("thd_db", "floor_noise_db", "spectral_entropy")
    ranges = {k: ([v - 1.0, v + 1.0] if k not in narrow else [v + 1.0, v + 2.0]) if v is not None else None
              for k, v in evidence.items()}
    card = read_card(card_path(DEFAULT_MODEL))
    write_card({**card, CARD_KEY: {"percentiles": [0.5, 99.5], "windows": 1, "ranges": ranges}},
               card_path(models / "ranged.skops"))
    settings = Settings(data_dir=tmp_path / "store2", atlas_path=tmp_path / "atlas.parquet", model_dir=models,
                        model_name="ranged")
    engine = db.engine_for(settings.store_url)
    db.upgrade(engine)  # a store of its own: the first one's active model is the shipped one
    engine.dispose()
    with TestClient(create_app(settings)) as c:
        assert c.put("/v1/assets/gear-2", json={"preset": "paper"}).status_code == 201
        got = [c.post("/v1/classify", json=_json_window(window, asset_id="gear-2")).json() for _ in range(3)]
        rows = c.get("/v1/assets/gear-2/history").json()["items"]
        found = [f for f in c.get("/v1/assets/gear-2/findings").json()["items"] if f["kind"] == "outside_envelope"]
    assert set(got[0]["outside_training_range"]) == set(narrow)
    assert got[0]["outside_training_range"]["thd_db"] == [evidence["thd_db"], evidence["thd_db"] + 1.0,
                                                          evidence["thd_db"] + 2.0]
    assert [r["outside_training_range"] for r in rows] == [got[0]["outside_training_range"]] * 3
    assert [f["severity"] for f in found] == ["warning"] and set(found[0]["evidence"]["features"]) == set(narrow)
