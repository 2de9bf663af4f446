"""schemathesis over the committed spec against a real ``epg serve``: bounded, 0 server errors."""

from __future__ import annotations

import json
import shutil
import subprocess

import pytest
from live_server import ROOT

pytestmark = pytest.mark.slow

MAX_EXAMPLES = 30  # per operation; about a minute on this machine


@pytest.mark.skipif(shutil.which("schemathesis") is None, reason="schemathesis is in the dev extra")
def test_no_server_error_for_generated_requests(server, tmp_path):
    report = tmp_path / "report.json"
    run = subprocess.run(
        ["schemathesis", "run", str(ROOT / "api-spec" / "openapi.json"), "--url", server.url,
         "--checks", "not_a_server_error", "--max-examples", str(MAX_EXAMPLES), "--phases", "examples,coverage,fuzzing",
         "--workers", "1", "--seed", "14", "--request-timeout", "30", "--generation-database", "none", "--report",
         "json", "--report-json-path", str(report)], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    result = json.loads(report.read_text())
    cases = result["test_cases"]
    print(f"schemathesis: {result['operations']['tested']} operations, {cases['generated']} cases run, "
          f"{cases['with_failures']} with failures, {cases['errored']} generation errors, "
          f"{len(result['errors'])} errors, {result['running_time']:.0f} s")
    assert run.returncode == 0, run.stdout[-4000:]
    assert result["operations"]["tested"] == result["operations"]["total"]
    assert cases["with_failures"] == 0 and cases["errored"] == 0 and not result["errors"]
