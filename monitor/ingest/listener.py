"""The python-can ``Listener`` on the bus thread: it only queues frames (bounded; a full queue drops the newest
frame and counts it) and flags bus errors, and nothing it does raises — so the ``Notifier``'s thread never dies."""

from __future__ import annotations

import logging
import queue
import threading
import time

import can

from monitor.ingest.stats import IngestStats

log = logging.getLogger(__name__)

#: The Notifier thread's pause after a bus error (s).
ERROR_PAUSE_S = 0.05


class QueueListener(can.Listener):
    """Frames into ``frames`` (a bounded queue); a bus error sets ``bus_failed`` for the monitor to reopen the bus."""

    def __init__(self, frames: queue.Queue, stats: IngestStats) -> None:
        self.frames, self.stats = frames, stats
        self.bus_failed = threading.Event()

    def on_message_received(self, msg: can.Message) -> None:
        try:
            self.frames.put_nowait(msg)
        except queue.Full:
            self.stats.skip("queue_full")

    def on_error(self, exc: Exception) -> None:
        """Called by the Notifier for an exception in ``bus.recv`` (or in a listener): counted, the bus flagged
        (logged once per failure), and the Notifier's thread paused a little, so a dead bus is not spun on
        until the monitor replaces it."""
        self.stats.count("bus_errors")
        if not self.bus_failed.is_set():
            log.warning("bus error: %s: %s", type(exc).__name__, exc)
            self.bus_failed.set()
        time.sleep(ERROR_PAUSE_S)

    def stop(self) -> None:
        pass
