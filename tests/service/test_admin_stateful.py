"""schemathesis' stateful phase over the registry's and the jobs' routes of a real ``epg serve``, with the admin
key: chains of register → get / activate / archive and submit → get / cancel, following the OpenAPI links the
routes declare; no server error, status codes and bodies as documented. The spec is the server's own
(``/openapi.json``); the job runner is off, so queued jobs stay queued."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from live_server import Server

pytestmark = pytest.mark.slow
KEY = "stateful"
MAX_EXAMPLES = 15  # per operation and phase: a few minutes on this machine


@pytest.fixture(scope="module")
def admin_server():
    s = Server(workers=1, timeout_s=600, env={"EPG_API_KEY": KEY, "EPG_JOB_RUNNER": "false"})
    yield s
    s.stop()


@pytest.mark.skipif(shutil.which("schemathesis") is None, reason="schemathesis is in the dev extra")
def test_stateful_admin_routes(admin_server, tmp_path):
    report = tmp_path / "report.json"
    run = subprocess.run(
        ["schemathesis", "run", f"{admin_server.url}/openapi.json", "--phases", "examples,stateful",
         "--include-path-regex", "^/v1/(models|jobs|datasets)", "-H", f"X-API-Key: {KEY}",
         "--checks", "not_a_server_error,status_code_conformance,response_schema_conformance",
         "--max-examples", str(MAX_EXAMPLES), "--workers", "1", "--seed", "16", "--request-timeout", "60",
         "--generation-database", "none", "--report", "json", "--report-json-path", str(report)],
        cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert report.exists(), run.stdout[-4000:] + run.stderr[-2000:]
    result = json.loads(report.read_text())
    cases = result["test_cases"]
    print(f"schemathesis stateful: {result['operations']['tested']} operations, {cases['generated']} cases run, "
          f"{cases['with_failures']} with failures, {len(result['errors'])} errors, {result['running_time']:.0f} s")
    assert run.returncode == 0, run.stdout[-6000:]
    assert "stateful" in run.stdout.lower()
