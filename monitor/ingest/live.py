"""The live bus loop of ``epg monitor``: the bus opened for CAN FD through ``can.Bus``, a ``Notifier`` feeding a
bounded queue, the ingestion worker on the calling thread, the verdict frame sent back per window, the bus
reopened with back-off after a bus error, a clean stop (the queue drained, the last windows decided and sent,
the bus shut down)."""

from __future__ import annotations

import errno
import logging
import queue
import threading
import time
from collections.abc import Callable

import can

from monitor.ingest.codec import VERDICT_MESSAGE, encode_message, verdict_values
from monitor.ingest.ingestion import BATCH_FRAMES, Ingestion
from monitor.ingest.listener import QueueListener
from monitor.ingest.settings import IngestSettings

log = logging.getLogger(__name__)


def bus_factory(spec: str | None, **kwargs) -> Callable[[], can.BusABC]:
    """A bus opener for ``spec`` = ``INTERFACE:CHANNEL`` (``socketcan:vcan0``, ``virtual:demo``,
    ``udp_multicast:239.74.163.2``) or None: python-can's own configuration (``can.rc``, its config file,
    ``CAN_INTERFACE``/``CAN_CHANNEL``…). Always FD, so that FD frames are seen (and counted where not expected)."""
    config = dict(kwargs)
    if spec:
        interface, _, channel = spec.partition(":")
        config["interface"] = interface
        if channel:
            config["channel"] = channel
    return lambda: can.Bus(fd=True, **config)


def send_retrying(bus: can.BusABC, msg: can.Message, timeout_s: float) -> can.CanError | None:
    """Send ``msg``, retried while the interface's queue is full (ENOBUFS, as SocketCAN says it) within
    ``timeout_s``; the error that stopped it, or None when sent."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            bus.send(msg, timeout=timeout_s)
            return None
        except can.CanOperationError as exc:
            if exc.error_code == errno.ENOBUFS and time.monotonic() < deadline:
                time.sleep(0.001)
                continue
            return exc
        except can.CanError as exc:
            return exc


class Monitor:
    """``open_bus()`` → frames → ``ingestion`` → results: to ``emit`` (a log line, JSON …) and, with
    ``model_hash`` not None, as verdict frames on the bus."""

    def __init__(self, open_bus: Callable[[], can.BusABC], ingestion: Ingestion, settings: IngestSettings, *,
                 emit: Callable[[dict], None], model_hash: str | None, stats_line: Callable[[str], None] = print):
        self.open_bus, self.ingestion, self.settings = open_bus, ingestion, settings
        self.emit, self.model_hash, self.stats_line = emit, model_hash, stats_line
        self.stats = ingestion.stats
        self.frames: queue.Queue = queue.Queue(maxsize=settings.queue_frames)
        self.listener = QueueListener(self.frames, self.stats)
        self.stop_event = threading.Event()
        self.bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None

    def run(self) -> None:
        """Until :attr:`stop_event` is set (or KeyboardInterrupt): then the clean stop."""
        next_stats = time.monotonic() + self.settings.stats_every_s
        try:
            self._connect()
            while not self.stop_event.is_set():
                if self.listener.bus_failed.is_set():
                    self._reconnect()
                self._process(self._batch(timeout_s=0.1))
                if self.settings.stats_every_s and time.monotonic() >= next_stats:
                    self.stats_line(self.stats.line())
                    next_stats += self.settings.stats_every_s
        finally:
            self._stop()

    def _batch(self, timeout_s: float) -> list[can.Message]:
        try:
            batch = [self.frames.get(timeout=timeout_s)]
        except queue.Empty:
            return []
        while len(batch) < BATCH_FRAMES:
            try:
                batch.append(self.frames.get_nowait())
            except queue.Empty:
                break
        self.stats.queue_depth = self.frames.qsize()
        return batch

    def _process(self, batch: list[can.Message]) -> None:
        for result in self.ingestion.feed(batch) if batch else []:
            self._publish(result)

    def _publish(self, result: dict) -> None:
        self.emit(result)
        if self.model_hash is not None and self.bus is not None:
            self.send(encode_message(VERDICT_MESSAGE, result["asset"],
                                     verdict_values(result, result["window"], self.model_hash)))

    def send(self, msg: can.Message) -> bool:
        """Send a verdict frame (:func:`send_retrying`), counted."""
        error = send_retrying(self.bus, msg, self.settings.send_timeout_s)
        if error is None:
            self.stats.count("verdicts_sent")
            return True
        self.stats.count("send_failures")
        log.warning("verdict not sent: %s", error)
        return False

    def _connect(self) -> None:
        """Open the bus, retrying with doubling back-off (up to reopen_max_s) until it opens or the stop."""
        delay = self.settings.reopen_first_s
        while not self.stop_event.is_set():
            try:
                self.bus = self.open_bus()
                break
            except (can.CanError, OSError) as exc:
                self.stats.count("bus_open_failures")
                log.warning("cannot open the bus (%s); retrying in %.1f s", exc, delay)
                self.stop_event.wait(delay)
                delay = min(2 * delay, self.settings.reopen_max_s)
        if self.bus is not None:
            self.listener.bus_failed.clear()
            self._notifier = can.Notifier(self.bus, [self.listener], timeout=0.1)

    def _reconnect(self) -> None:
        self._stop_notifier()
        self._shutdown_bus()
        self.stats.count("bus_reopens")
        self.stop_event.wait(self.settings.reopen_first_s)
        self._connect()

    def _stop_notifier(self) -> None:
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None

    def _shutdown_bus(self) -> None:
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except (can.CanError, OSError) as exc:
                log.warning("bus shutdown: %s", exc)
            self.bus = None

    def _stop(self) -> None:
        """The clean stop: no new frames; the queued ones ingested; the windows they complete decided, published
        (verdicts sent while the bus is still open); the bus shut down."""
        self._stop_notifier()
        while batch := self._batch(timeout_s=0):
            self._process(batch)
        for result in self.ingestion.flush():
            self._publish(result)
        self._shutdown_bus()
