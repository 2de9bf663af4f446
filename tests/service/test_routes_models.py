"""The registry's and the jobs' routes through the app (TestClient over a store of its own): upload or a
server-side file, never activating; activate, rollback, archive with their refusals; malicious uploads refused
with the registry unchanged; jobs queued only when their commands would take them; the admin key."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from model_variants import pickled, untrusted, variant

from monitor.model_card import read_card
from monitor.models import DEFAULT_MODEL
from monitor.serving import card_version
from monitor.store import db
from service.app import create_app
from service.settings import Settings

KEY = {"X-API-Key": "registry"}
#: The shipped model's version (its hash's first 12 digits): the active model of a fresh store.
SHIPPED_VERSION = card_version(read_card(DEFAULT_MODEL.with_suffix(".card.json")))


@pytest.fixture(scope="module")
def app_client(tmp_path_factory):
    settings = Settings(data_dir=tmp_path_factory.mktemp("store"), api_key=KEY["X-API-Key"])
    engine = db.engine_for(settings.store_url)
    db.upgrade(engine)
    engine.dispose()
    with TestClient(create_app(settings)) as c:
        c.data_dir = settings.data_dir
        yield c


def _upload(c, path, headers=KEY):
    with open(path, "rb") as f, open(path.with_suffix(".card.json"), "rb") as g:
        return c.post("/v1/models", files={"model": (path.name, f), "card": ("card.json", g)}, headers=headers)


def _snapshot(c):
    listing = c.get("/v1/models", params={"archived": True}).json()
    return listing, sorted(p.name for p in (c.data_dir / "models").iterdir())


def test_the_shipped_model_is_active_at_first_start(app_client, served):
    listing = app_client.get("/v1/models").json()
    [model] = listing["models"]
    assert listing["active"] == model["id"] and model["active"] and model["name"] == "default"
    assert [a["reason"] for a in listing["activations"]] == ["default"]
    detail = app_client.get(f"/v1/models/{model['id']}").json()
    assert detail["card"]["model_hash"] == served.hash and detail["scores"] == {}


def test_register_activate_rollback_archive(app_client, tmp_path, window):
    c = app_client
    default = c.get("/v1/models").json()["active"]
    r = _upload(c, variant(tmp_path))
    assert r.status_code == 201 and r.headers["location"] == f"/v1/models/{r.json()['id']}"
    new = r.json()["id"]
    assert not r.json()["active"] and c.get("/v1/models").json()["active"] == default  # never activates
    r = c.post("/v1/models", data={"path": f"models/{r.json()['sha256']}.skops"}, headers=KEY)
    assert (r.status_code, r.json()["id"]) == (200, new)  # the same file, server-side: the same model
    r = c.post(f"/v1/models/{new}/activate", headers=KEY)
    assert r.json() | {"activated_at": None} == {"active": new, "previous": default, "activated_at": None,
                                                 "reason": "activate"}
    c.app.state.models._sync()  # the watcher's step, at once (its period is tested against a real server)
    from monitor.wire import JSON_TYPE, encode_json

    answer = c.post("/v1/classify", content=encode_json(window), headers={"Content-Type": JSON_TYPE}).json()
    assert answer["model"]["version"] == new
    r = c.delete(f"/v1/models/{new}", headers=KEY)
    assert r.status_code == 409 and "the active model" in r.json()["detail"][0]["msg"]
    assert c.post("/v1/models/rollback", headers=KEY).json()["active"] == default
    assert c.delete(f"/v1/models/{new}", headers=KEY).json()["state"] == "archived"
    assert [m["id"] for m in c.get("/v1/models").json()["models"]] == [default]
    r = c.post(f"/v1/models/{new}/activate", headers=KEY)
    assert r.status_code == 409 and "archived" in r.json()["detail"][0]["msg"]
    r = c.post("/v1/models/rollback", headers=KEY)
    assert r.status_code == 409
    assert c.get("/v1/models/0123456789ab").status_code == 404
    assert c.post("/v1/models/0123456789ab/activate", headers=KEY).status_code == 404


def test_a_hot_swapped_model_is_warmed_up_before_it_is_served(app_client, tmp_path, monkeypatch):
    """The watcher's load of a newly active version classifies the warm-up windows with it before the swap, so
    its first request does not pay its first-call costs; a cached (preloaded) version was warmed when loaded."""
    from monitor.serving import ServedModel

    c = app_client
    default = c.get("/v1/models").json()["active"]
    new = _upload(c, variant(tmp_path, 0.7, name="warm")).json()["id"]
    warmed, slot = [], c.app.state.models
    real = ServedModel.warm_up

    def recording(self):
        warmed.append((self.version, slot.active().version))  # (warmed, served while it warms)
        real(self)

    monkeypatch.setattr(ServedModel, "warm_up", recording)
    slot._loaded.pop(new, None)  # loaded from the store here, not from the preload's cache
    assert c.post(f"/v1/models/{new}/activate", headers=KEY).status_code == 200
    try:
        slot._sync()
        # warmed while another version was still served: before the swap
        assert any(v == new and served != new for v, served in warmed) and slot.active().version == new
    finally:
        assert c.post("/v1/models/rollback", headers=KEY).json()["active"] == default
        slot._sync()


def test_the_served_name_follows_activation(app_client, tmp_path, window):
    """/v2/models/default (EPG_MODEL_NAME) answers with whichever model is active, its metadata naming the
    version; the registry name resolves too; the old version by number is a 404 saying which one is served."""
    c = app_client
    default = c.get("/v1/models").json()["active"]
    new = _upload(c, variant(tmp_path, 0.6, name="candidate")).json()["id"]
    assert c.post(f"/v1/models/{new}/activate", headers=KEY).status_code == 200
    c.app.state.models._sync()
    try:
        for name in ("default", "candidate"):
            meta = c.get(f"/v2/models/{name}").json()
            assert meta["name"] == name and meta["versions"] == [new], meta
            assert c.get(f"/v2/models/{name}/ready").json() == {"name": name, "ready": True}
            assert c.get(f"/v2/models/{name}/versions/{new}").status_code == 200
            body = {"inputs": [{"name": "current_a", "shape": list(window.current_a.shape), "datatype": "FP64",
                                "data": window.current_a.ravel().tolist()},
                               {"name": "fs_hz", "shape": [1], "datatype": "FP64", "data": [window.fs_hz]}]}
            r = c.post(f"/v2/models/{name}/infer", json=body)
            assert r.status_code == 200 and r.json()["model_name"] == name and r.json()["model_version"] == new
        r = c.get(f"/v2/models/default/versions/{default}")
        assert r.status_code == 404 and f"version {new!r}" in r.json()["error"] and "candidate" in r.json()["error"]
    finally:
        assert c.post("/v1/models/rollback", headers=KEY).json()["active"] == default
        c.app.state.models._sync()
    assert c.get("/v2/models/default").json()["versions"] == [default]
    assert c.get("/v2/models/candidate").status_code == 404  # the registry name of a model no longer active


@pytest.mark.parametrize("make, reason", [(untrusted, "Untrusted types"), (pickled, "cannot load")])
def test_a_malicious_upload_is_refused_and_changes_nothing(app_client, tmp_path, make, reason):
    before = _snapshot(app_client)
    r = _upload(app_client, make(tmp_path))
    assert r.status_code == 422 and reason in r.json()["detail"][0]["msg"]
    assert _snapshot(app_client) == before


@pytest.mark.parametrize("form, loc, message", [
    ({"path": "../../etc/passwd"}, "path", "not a file inside the data folder"),
    ({}, "model", "give either an uploaded model file or a server-side path"),
    ({"path": "epg.sqlite"}, "card", "no card"),
])
def test_bad_registrations_are_refused(app_client, form, loc, message):
    r = app_client.post("/v1/models", data=form, headers=KEY)
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", loc], r.json()
    assert message in r.json()["detail"][0]["msg"]


def test_admin_routes_need_the_key(app_client):
    for method, path in (("post", "/v1/models"), ("post", "/v1/models/rollback"), ("post", "/v1/jobs"),
                         ("delete", "/v1/jobs/x"), ("delete", "/v1/models/x"), ("post", "/v1/models/x/activate")):
        assert getattr(app_client, method)(path).status_code == 401
        assert getattr(app_client, method)(path, headers={"X-API-Key": "wrong"}).status_code == 403


SMALL = {"points": 2, "window": 0.05, "section_points": 100, "lyapunov_returns": 0, "snr_db": "clean"}


def test_a_job_is_queued_with_202_and_location_and_cancelled(app_client):
    c = app_client
    r = c.post("/v1/jobs", json={"dataset": SMALL}, headers=KEY)
    assert r.status_code == 202 and r.headers["location"] == f"/v1/jobs/{r.json()['id']}"
    job = c.get(r.headers["location"]).json()
    assert (job["state"], job["kind"], job["progress"]) == ("queued", "dataset", 0.0)
    assert job["id"] in [j["id"] for j in c.get("/v1/jobs", params={"state": "queued"}).json()["jobs"]]
    assert c.delete(f"/v1/jobs/{job['id']}", headers=KEY).json()["state"] == "cancelled"
    r = c.delete(f"/v1/jobs/{job['id']}", headers=KEY)
    assert r.status_code == 409 and "nothing to cancel" in r.json()["detail"][0]["msg"]
    assert c.get("/v1/jobs/nope").status_code == 404


def test_an_if_better_job_on_the_active_models_windows_is_queued(app_client):
    one_second = {**{k: v for k, v in SMALL.items() if k != "window"}, "section_points": 800}
    spec = {"dataset": one_second, "train": {}, "score": {}, "activate": "if_better"}
    r = app_client.post("/v1/jobs", json=spec, headers=KEY)
    assert r.status_code == 202, r.text
    assert app_client.delete(r.headers["location"], headers=KEY).json()["state"] == "cancelled"


@pytest.mark.parametrize("spec, loc, message", [
    ({"dataset": {"points": 0}}, ["body", "dataset"], "points = 0"),
    ({"dataset": {"bogus": 1}}, ["body", "dataset"], "unrecognized arguments: --bogus 1"),
    ({"dataset": {"out": "/tmp"}}, ["body", "dataset", "out"], "chosen by the server"),
    ({"dataset": {"workers": 0}}, ["body", "dataset"], "workers = 0"),
    ({"train": {"dataset_id": "nope"}}, ["body", "train", "dataset_id"], "no dataset 'nope'"),
    ({"train": {"estimator": "magic"}, "dataset": SMALL}, ["body", "train"], "invalid choice: 'magic'"),
    ({"dataset": SMALL, "activate": "always"}, ["body"], "score and activate need a training spec"),
    ({"dataset": SMALL, "train": {}, "activate": "if_better"}, ["body"], "if_better needs a score spec"),
    ({}, ["body"], "give a dataset spec, a training spec or both"),
    ({"dataset": SMALL, "train": {}, "score": {}, "activate": "if_better"}, ["body", "dataset"],
     f"the active model {SHIPPED_VERSION} takes 1 s at 10000 Hz"),
    ({"dataset": SMALL, "train": {}, "score": {"dataset_id": "nope"}}, ["body", "score", "dataset_id"],
     "no dataset 'nope'"),
])
def test_a_job_its_commands_would_refuse_is_not_queued(app_client, spec, loc, message):
    before = len(app_client.get("/v1/jobs").json()["jobs"])
    r = app_client.post("/v1/jobs", json=spec, headers=KEY)
    assert r.status_code == 422, r.json()
    detail = r.json()["detail"][0]
    assert detail["loc"][:len(loc)] == loc and message in detail["msg"], detail
    assert len(app_client.get("/v1/jobs").json()["jobs"]) == before
