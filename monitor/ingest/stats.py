"""The ingestion's counters: frames read, skipped by reason, windows by outcome, regimes; printed as one line
(``--stats``) and served in the Prometheus text format on ``--metrics-port`` (prometheus-client)."""

from __future__ import annotations

import threading
from collections import Counter

from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.registry import Collector


class IngestStats:
    """Counters shared by the bus thread (frames queued, dropped) and the ingestion worker (everything else).

    ``skipped``: frames (or samples, for ``late_samples``) left out, by reason; ``events``: gaps, restarts, bus
    reopens, verdicts sent …; ``windows``: windows by status (``classified``, ``abstained``, ``implausible``,
    ``refused`` by the quality gate, ``window_refused`` by ingestion, ``error``); ``regimes``: classified labels.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.frames = 0
        self.skipped: Counter[str] = Counter()
        self.events: Counter[str] = Counter()
        self.windows: Counter[str] = Counter()
        self.regimes: Counter[str] = Counter()
        self.queue_depth = 0

    def skip(self, reason: str, n: int = 1) -> None:
        with self._lock:
            self.skipped[reason] += n

    def count(self, event: str, n: int = 1) -> None:
        with self._lock:
            self.events[event] += n

    def read(self, n: int) -> None:
        with self._lock:
            self.frames += n

    def window(self, status: str, label: str | None) -> None:
        with self._lock:
            self.windows[status] += 1
            if status == "classified" and label:
                self.regimes[label] += 1

    def snapshot(self) -> dict:
        """A JSON-ready copy."""
        with self._lock:
            return {"frames": self.frames, "skipped": dict(self.skipped), "events": dict(self.events),
                    "windows": dict(self.windows), "regimes": dict(self.regimes), "queue_depth": self.queue_depth}

    def line(self) -> str:
        """One log line of every non-zero counter."""
        s = self.snapshot()
        parts = [f"frames {s['frames']}"]
        for key in ("skipped", "windows", "regimes", "events"):
            if s[key]:
                parts.append(f"{key} " + ", ".join(f"{k} {v}" for k, v in sorted(s[key].items())))
        return "; ".join(parts)


class StatsCollector(Collector):
    """The counters as Prometheus metrics (``epg_can_*``), read at every scrape."""

    def __init__(self, stats: IngestStats) -> None:
        self.stats = stats

    def collect(self):
        s = self.stats.snapshot()
        frames = CounterMetricFamily("epg_can_frames", "CAN frames read")
        frames.add_metric([], s["frames"])
        yield frames
        for name, key, label, doc in (("epg_can_skipped", "skipped", "reason", "frames (or samples) skipped"),
                                      ("epg_can_events", "events", "event", "ingestion events"),
                                      ("epg_can_windows", "windows", "status", "windows by outcome"),
                                      ("epg_can_regimes", "regimes", "regime", "windows classified, by regime")):
            family = CounterMetricFamily(name, doc, labels=[label])
            for k, v in sorted(s[key].items()):
                family.add_metric([k], v)
            yield family
        depth = GaugeMetricFamily("epg_can_queue_depth", "frames waiting for the ingestion worker")
        depth.add_metric([], s["queue_depth"])
        yield depth


def serve_metrics(stats: IngestStats, port: int, addr: str = "127.0.0.1"):
    """Serve ``stats`` on http://addr:port/metrics in a daemon thread; returns (server, thread)."""
    from prometheus_client import CollectorRegistry, start_http_server

    registry = CollectorRegistry()
    registry.register(StatsCollector(stats))
    return start_http_server(port, addr=addr, registry=registry)
