"""schemathesis over the committed spec against a real ``epg serve``: bounded, 0 server errors."""

from __future__ import annotations

import json
import shutil
import subprocess

import httpx
import pytest
from live_server import ROOT, Server

pytestmark = pytest.mark.slow

MAX_EXAMPLES = 30  # per operation; about a minute on this machine


needs_schemathesis = pytest.mark.skipif(shutil.which("schemathesis") is None, reason="schemathesis is in the dev extra")


def _schemathesis(url: str, tmp_path, *extra: str) -> None:
    """schemathesis over the committed spec at ``url`` (``extra``: its further options); 0 failures."""
    report = tmp_path / "report.json"
    run = subprocess.run(
        ["schemathesis", "run", str(ROOT / "api-spec" / "openapi.json"), "--url", url,
         "--checks", "not_a_server_error", "--max-examples", str(MAX_EXAMPLES), "--phases", "examples,coverage,fuzzing",
         "--workers", "1", "--seed", "14", "--request-timeout", "30", "--generation-database", "none", "--report",
         "json", "--report-json-path", str(report), *extra], cwd=tmp_path, capture_output=True, text=True,
        timeout=600)
    result = json.loads(report.read_text())
    cases = result["test_cases"]
    print(f"schemathesis: {result['operations']['tested']} operations, {cases['generated']} cases run, "
          f"{cases['with_failures']} with failures, {cases['errored']} generation errors, "
          f"{len(result['errors'])} errors, {result['running_time']:.0f} s")
    assert run.returncode == 0, run.stdout[-4000:]
    assert result["operations"]["tested"] == result["operations"]["selected"]
    assert cases["with_failures"] == 0 and cases["errored"] == 0 and not result["errors"]


@needs_schemathesis
def test_no_server_error_for_generated_requests(server, tmp_path):
    _schemathesis(server.url, tmp_path)


@needs_schemathesis
def test_no_server_error_on_the_asset_routes_with_the_admin_key(tmp_path):
    """The asset routes with the key (so DELETE gets past the admin check), on assets that exist: generated ids
    seldom name one, so a few are registered first."""
    server = Server(env={"EPG_API_KEY": "schemathesis-key"})
    try:
        for asset_id in ("pump-1", "0", "a"):
            httpx.put(f"{server.url}/v1/assets/{asset_id}", json={"preset": "paper"}).raise_for_status()
        _schemathesis(server.url, tmp_path, "--include-path-regex", "^/v1/assets", "--header",
                      "X-API-Key: schemathesis-key")
    finally:
        server.stop()
