"""POST /v1/classify and /v1/classify/batch through TestClient: the same answer as the local flow, the errors."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from monitor.serving import answer
from monitor.window import Window
from monitor.wire import encode_binary, encode_json
from service.app import create_app
from service.schemas import Classification
from sim.asset import Asset
from sim.presets import get_preset

BINARY = {"Content-Type": "application/octet-stream"}
JSON = {"Content-Type": "application/json"}


def _local(served, w: Window) -> dict:
    """The in-process answer for the window the wire carries (float32 samples, as the client sends them)."""
    body, params = encode_binary(w, "float32")
    current = np.frombuffer(body, "<f4").reshape(w.n_samples, -1).astype(float)
    window = served.window(current[:, :3], current[:, 3:], w.fs_hz, w.asset)
    return answer(served, window, time.perf_counter())


def _same(a: dict, b: dict) -> None:
    a, b = dict(a), dict(b)
    assert a.pop("latency_ms") > 0 and b.pop("latency_ms") > 0
    assert a == b


def test_binary_body_answers_as_the_local_flow(client, served, window):
    body, params = encode_binary(window, "float32")
    r = client.post("/v1/classify", content=body, params=params, headers=BINARY)
    assert r.status_code == 200, r.text
    got = r.json()
    Classification.model_validate(got)
    _same(got, _local(served, window))
    assert got["status"] in ("classified", "abstained") and got["evidence"]["floor_noise_db"] < -40
    assert got["model"] == served.info


def test_headers_carry_the_shape_as_query_parameters_do(client, window):
    body, params = encode_binary(window, "float32")
    headers = {**BINARY, "X-Epg-Fs-Hz": params["fs_hz"], "X-Epg-Channels": params["channels"],
               "X-Epg-Preset": "paper"}
    a = client.post("/v1/classify", content=body, headers=headers).json()
    b = client.post("/v1/classify", content=body, params=params, headers=BINARY).json()
    assert a["probabilities"] == b["probabilities"] and a["evidence"] == b["evidence"]


def test_json_body_answers_as_the_binary_one(client, window):
    j = client.post("/v1/classify", content=encode_json(window, "float64"), headers=JSON)
    body, params = encode_binary(window, "float64")
    b = client.post("/v1/classify", content=body, params=params, headers=BINARY)
    assert j.status_code == 200, j.text
    _same(j.json(), b.json())


def test_faster_recording_decimated_as_epg_classify_does(client, served, run20k):
    w = Window(run20k.i_abc_a, run20k.v_ll_v, run20k.fs_hz, Asset.from_preset(get_preset("paper")))
    body, params = encode_binary(w)  # float64: a clean simulation's samples
    r = client.post("/v1/classify", content=body, params=params, headers=BINARY)
    assert r.status_code == 200, r.text
    local = answer(served, served.window(run20k.i_abc_a, run20k.v_ll_v, run20k.fs_hz), time.perf_counter())
    _same(r.json(), local)


def test_inline_asset_data_and_its_validation(client, window):
    asset = window.asset.to_dict()
    body = json.loads(encode_json(window, "float32"))
    ok = client.post("/v1/classify", json={**body, "asset": asset})
    assert ok.status_code == 200, ok.text
    bad = client.post("/v1/classify", json={**body, "asset": {**asset, "ring_teeth": 70}})
    assert bad.status_code == 422
    assert "ring_teeth" in bad.text and bad.json()["detail"][0]["loc"][:2] == ["body", "asset"]
    motor = client.post("/v1/classify", json={**body, "asset": {**asset, "motor": {"pole_pairs": 99}}})
    assert motor.status_code == 422 and "MotorParams.pole_pairs" in motor.text
    unknown = client.post("/v1/classify", json={**body, "asset": "no-such-preset"})
    assert unknown.status_code == 422 and unknown.json()["detail"][0]["loc"][:2] == ["body", "asset"]
    _, params = encode_binary(window, "float32")
    q = client.post("/v1/classify", content=b"\0" * 24, params={**params, "preset": "nope", "samples": "1"},
                    headers=BINARY)
    assert q.status_code == 422 and q.json()["detail"][0]["loc"] == ["query", "preset"]


def test_a_window_the_model_cannot_use_is_refused_with_the_reason(client, window):
    short = Window(window.current_a[:1000], window.voltage_v[:1000], window.fs_hz, window.asset)
    body, params = encode_binary(short, "float32")
    r = client.post("/v1/classify", content=body, params=params, headers=BINARY).json()
    assert (r["label"], r["status"]) == ("unknown", "refused")
    assert "too_short" in [x["code"] for x in r["reasons"]] and r["evidence"] == {}


@pytest.mark.parametrize(("params", "body", "loc"), [
    ({"channels": "6"}, b"\0" * 48, ["query", "fs_hz"]),
    ({"fs_hz": "1e4", "channels": "5"}, b"\0" * 40, ["query", "channels"]),
    ({"fs_hz": "1e4", "channels": "3"}, b"\0" * 13, ["body", "body"]),
    ({"fs_hz": "1e4", "channels": "1", "samples": "9"}, b"\0" * 8, ["query", "samples"]),
    ({"fs_hz": "1e4", "channels": "1", "dtype": "int8"}, b"\0" * 8, ["query", "dtype"]),
    ({"fs_hz": "1e4", "channels": "1"}, b"\0" * 4, ["query", "current_a"]),
    ({"fs_hz": "-5", "channels": "1"}, b"\0" * 8, ["query", "fs_hz"]),
    ({"fs_hz": "12345.678", "channels": "1"}, b"\0" * 4000, ["query", "fs_hz"]),
    ({"fs_hz": "1e4", "channels": "1"}, np.array([1.0, np.nan], "<f4").tobytes(), ["query", "current_a"]),
    ({"fs_hz": "1e4", "channels": "4"}, np.array([1, 2, 3, np.inf], "<f4").tobytes() * 2, ["query", "voltage_v"]),
    ({"fs_hz": "abc", "channels": "1"}, b"\0" * 8, ["query", "fs_hz"]),
])
def test_bad_binary_requests_are_422_naming_the_field(client, params, body, loc):
    r = client.post("/v1/classify", content=body, params=params, headers=BINARY)
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"] == loc, r.text


@pytest.mark.parametrize(("body", "loc"), [
    (b'{"current_a": [[1, 2, 3]], "fs_hz": 1e4', ["body"]),
    (b'{"current_a": [[1, 2], [1, 2]], "fs_hz": 1e4}', ["body", "current_a"]),
    (b'{"current_a": [[1, 2, 3]], "voltage_v": [[1, 2, 3], [1, 2, 3], [1, 2]], "fs_hz": 1e4}',
     ["body", "voltage_v[2]"]),
    (b'{"current_a": [[1, 2, 3]], "fs_hz": 0}', ["body", "fs_hz"]),
    (b'{"current_a": [[1, "x", 3]], "fs_hz": 1e4}', ["body", "current_a", 0, 1]),
    (b'{"current_a": [[1, NaN, 3]], "fs_hz": 1e4}', ["body", "current_a"]),
    (b'{"current_a": [[1, 2, 3]], "fs_hz": 1e4, "extra": 1}', ["body", "extra"]),
])
def test_bad_json_requests_are_422_naming_the_field(client, body, loc):
    r = client.post("/v1/classify", content=body, headers=JSON)
    assert r.status_code == 422, r.text
    assert r.json()["detail"][0]["loc"][:len(loc)] == loc, r.text


def test_limits_body_window_media_type(make_settings):
    settings = make_settings(max_body_bytes=4096, max_window_samples=100, max_batch_windows=2)
    from fastapi.testclient import TestClient

    with TestClient(create_app(settings)) as c:
        big = c.post("/v1/classify", content=b"\0" * 8192, params={"fs_hz": 1e4, "channels": 1}, headers=BINARY)
        assert big.status_code == 413 and big.json()["detail"][0]["loc"] == ["body"]
        long = c.post("/v1/classify", content=b"\0" * 4 * 101, params={"fs_hz": 1e4, "channels": 1}, headers=BINARY)
        assert long.status_code == 422 and "too long" in long.text
        form = c.post("/v1/classify", content=b"x=1", headers={"Content-Type": "application/x-www-form-urlencoded"})
        assert form.status_code == 415 and "application/octet-stream" in form.text
        w = {"current_a": [[1.0, 2.0]], "fs_hz": 1e4}
        many = c.post("/v1/classify/batch", json={"windows": [w, w, w]})
        assert many.status_code == 422 and many.json()["detail"][0]["loc"] == ["body", "windows"]


def test_batch_answers_each_window(client, window):
    one = json.loads(encode_json(window, "float32"))
    short = {**one, "current_a": [c[:500] for c in one["current_a"]], "voltage_v": [v[:500] for v in one["voltage_v"]]}
    r = client.post("/v1/classify/batch", json={"windows": [one, short]})
    assert r.status_code == 200, r.text
    a, b = r.json()["results"]
    single = client.post("/v1/classify", json=one).json()
    assert a["probabilities"] == single["probabilities"] and b["status"] == "refused"
    bad = client.post("/v1/classify/batch", json={"windows": [one, {**one, "fs_hz": -1}]})
    assert bad.status_code == 422 and bad.json()["detail"][0]["loc"][:3] == ["body", "windows", 1]


def test_latency_is_the_server_side_time(client, window):
    body, params = encode_binary(window, "float32")
    r = client.post("/v1/classify", content=body, params=params, headers=BINARY).json()
    assert 0 < r["latency_ms"] < 60_000 and math.isfinite(r["latency_ms"])
