"""``GET /metrics`` (Prometheus text format, prometheus-client): requests and their latency per route template,
classifications per regime and status, the served model, jobs per state.

With several uvicorn workers ``epg serve`` points ``PROMETHEUS_MULTIPROC_DIR`` at a temporary folder before the
workers start: each worker's counters live in files there, a scrape (answered by any one worker) sums them all
(prometheus-client's multiprocess mode), and a worker that stops marks its files dead. The model and the jobs
are read at scrape time: the model from the answering worker's slot (the registry keeps every worker on the
active version), the jobs from the store, which all workers share.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator

import sqlalchemy as sa
from fastapi import APIRouter, Request
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST, REGISTRY, CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import GaugeMetricFamily, InfoMetricFamily
from prometheus_client.multiprocess import MultiProcessCollector, mark_process_dead
from prometheus_client.registry import Collector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from monitor.store.tables import JOB_STATES, JobRow

MULTIPROC_ENV = "PROMETHEUS_MULTIPROC_DIR"
#: the label of a request no route matched (the path itself would make a series per probe)
UNMATCHED = "unmatched"

REQUESTS = Counter("epg_http_requests", "HTTP requests answered, by method, route template and status",
                   ["method", "route", "status"])
LATENCY = Histogram("epg_http_request_duration_seconds", "time from a request's arrival to its answer, in s",
                    ["method", "route"],
                    buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0))
CLASSIFICATIONS = Counter("epg_classifications", "windows classified, by regime (label) and status",
                          ["regime", "status"])

router = APIRouter(tags=["metrics"])


def count_answer(answer: dict) -> None:
    CLASSIFICATIONS.labels(answer["label"], answer["status"]).inc()


class MetricsMiddleware:
    """Counts and times every HTTP request by its route template (``/v1/assets/{asset_id}``), after the route
    has answered; a plain ASGI middleware (Starlette's BaseHTTPMiddleware costs a task per request)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status = 500

        async def send_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_status)
        finally:
            route = getattr(scope.get("route"), "path", UNMATCHED)
            REQUESTS.labels(scope["method"], route, str(status)).inc()
            LATENCY.labels(scope["method"], route).observe(time.perf_counter() - started)


class _Forward(Collector):
    """The process's own registry inside a scrape's (single-process mode)."""

    def collect(self) -> Iterator:
        yield from REGISTRY.collect()


class _Scraped(Collector):
    """What is read when scraped: the served model (``epg_model_info``, ``epg_model_ready``) and the jobs per
    state (``epg_jobs``, every state, 0 where none is)."""

    def __init__(self, request: Request) -> None:
        self.app = request.app

    def collect(self) -> Iterator:
        slot = self.app.state.models
        yield GaugeMetricFamily("epg_model_ready", "1 when a model is being served", value=float(slot.ready))
        info = InfoMetricFamily("epg_model", "the model answering classifications")
        if slot.ready:
            s = slot.active()
            info.add_metric([], {"name": s.name, "version": s.version, "hash": s.hash})
        yield info
        jobs = GaugeMetricFamily("epg_jobs", "jobs in the store, by state", labels=["state"])
        with self.app.state.store() as session:
            counts = dict(session.execute(sa.select(JobRow.state, sa.func.count()).group_by(JobRow.state)).all())
        for state in (*JOB_STATES, *sorted(set(counts) - set(JOB_STATES))):
            jobs.add_metric([state], counts.get(state, 0))
        yield jobs


@router.get("/metrics", summary="Prometheus metrics (text format)", response_class=Response,
            responses={200: {"content": {CONTENT_TYPE_LATEST: {"schema": {"type": "string"}}}}})
def metrics(request: Request) -> Response:
    """Plain ``def``: FastAPI runs it in its thread pool, where the store's jobs query may wait."""
    registry = CollectorRegistry()
    if os.environ.get(MULTIPROC_ENV):
        MultiProcessCollector(registry)
    else:
        registry.register(_Forward())
    registry.register(_Scraped(request))
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)


def worker_exit() -> None:
    """A worker's last act in multiprocess mode: its live gauges' files marked dead (its counters stay summed)."""
    if os.environ.get(MULTIPROC_ENV):
        mark_process_dead(os.getpid())
