"""The committed OpenAPI document is the app's: regenerate it with ``epg api-spec`` when a route changes."""

from __future__ import annotations

import json

from live_server import ROOT

from epg.cli import main
from service.cli import spec_text


def test_committed_spec_is_the_apps():
    committed = (ROOT / "api-spec" / "openapi.json").read_text()
    assert committed == spec_text(), "api-spec/openapi.json drifted from the app: run `python3 -m epg api-spec`"


def test_spec_names_every_endpoint_and_both_body_types():
    doc = json.loads(spec_text())
    assert {"/v1/classify", "/v1/classify/batch", "/v2", "/v2/health/live", "/v2/health/ready", "/v2/models/{name}",
            "/v2/models/{name}/versions/{version}", "/v2/models/{name}/ready", "/v2/models/{name}/infer",
            "/v2/models/{name}/versions/{version}/infer"} <= set(doc["paths"])
    content = doc["paths"]["/v1/classify"]["post"]["requestBody"]["content"]
    assert set(content) == {"application/json", "application/octet-stream"}
    assert content["application/json"]["schema"]["$ref"].split("/")[-1] in doc["components"]["schemas"]


def test_check_flag_fails_on_drift(tmp_path, capsys):
    stale = tmp_path / "openapi.json"
    stale.write_text("{}\n")
    assert main(["api-spec", "--out", str(stale), "--check"]) == 2
    assert main(["api-spec", "--out", str(stale)]) == 0 and main(["api-spec", "--out", str(stale), "--check"]) == 0


def test_docs_are_served_without_a_cdn(client):
    for path in ("/docs", "/redoc"):
        html = client.get(path).text
        assert "cdn." not in html and "/static-offline-docs/" in html
    assert client.get("/static-offline-docs/swagger-ui-bundle.js").status_code == 200
    assert client.get("/static-offline-docs/redoc.standalone.js").status_code == 200
