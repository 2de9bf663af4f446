"""/metrics of a real ``epg serve --workers 2``: whichever worker answers a scrape, it counts every worker's
requests and classifications (prometheus-client's multiprocess mode in a temporary folder, removed at the stop);
the asset history is the one store all workers share."""

from __future__ import annotations

import tempfile
from pathlib import Path

import httpx
import pytest
from live_server import Server
from test_routes_assets import _json_window, _sample

pytestmark = pytest.mark.slow
REQUESTS = 24


def _metric_folders() -> set[Path]:
    return set(Path(tempfile.gettempdir()).glob("epg-metrics-*"))


def test_two_workers_metrics_are_summed_across_workers(window):
    before = _metric_folders()
    server = Server(workers=2, timeout_s=600)  # two workers importing the model stack on a loaded machine
    try:
        assert len(_metric_folders() - before) == 1
        assert httpx.put(f"{server.url}/v1/assets/line-7", json={"preset": "paper"}).status_code == 201
        body = _json_window(window, asset_id="line-7")
        labels = set()
        for _ in range(REQUESTS):  # a connection each, so the kernel spreads them over both workers
            r = httpx.post(f"{server.url}/v1/classify", json=body, timeout=30)
            assert r.status_code == 200, r.text
            labels.add((r.json()["label"], r.json()["status"]))
        (label, status), = labels
        for _ in range(6):  # each scrape answered by either worker: the same sums
            text = httpx.get(f"{server.url}/metrics").text
            assert _sample(text, "epg_http_requests_total", method="POST", route="/v1/classify",
                           status="200") == REQUESTS
            assert _sample(text, "epg_http_request_duration_seconds_count", route="/v1/classify") == REQUESTS
            assert _sample(text, "epg_classifications_total", regime=label, status=status) == REQUESTS
            assert 'epg_jobs{state="queued"} 0.0' in text and "epg_model_info{" in text
        page = httpx.get(f"{server.url}/v1/assets/line-7/history", params={"limit": 100}).json()
        assert len(page["items"]) == REQUESTS
    finally:
        server.stop()
    assert _metric_folders() <= before
