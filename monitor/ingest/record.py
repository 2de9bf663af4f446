"""``epg record``: what a bus carries, written by python-can's ``Logger`` (the format from the file's suffix), with
the frames counted by kind as the ingestion would route them."""

from __future__ import annotations

import threading
import time
from collections import Counter
from pathlib import Path

import can

from monitor.ingest.codec import METER_MESSAGES, VERDICT_MESSAGE, WAVE_MESSAGES, database, split_id


def _kinds() -> dict[int, str]:
    db = database()
    kinds = {}
    for m in db.messages:
        kinds[m.frame_id] = ("waveform" if m.name in WAVE_MESSAGES else "meter" if m.name in METER_MESSAGES
                             else "verdict" if m.name == VERDICT_MESSAGE else "other")
    return kinds


def record(bus: can.BusABC, path: Path, stop: threading.Event, *, duration_s: float | None = None,
           idle_s: float | None = None) -> dict:
    """Log every frame ``bus`` receives to ``path`` until ``stop`` is set, ``duration_s`` has passed, or the bus
    has been silent ``idle_s`` after its first frame; the counts (frames, and by kind). ValueError for a file
    python-can cannot write."""
    try:
        logger = can.Logger(path)
    except ValueError as exc:  # an unknown suffix
        raise ValueError(str(exc)) from None
    kinds = _kinds()
    counts: Counter = Counter()
    t0 = time.monotonic()
    last = None
    try:
        while not stop.is_set():
            now = time.monotonic()
            if duration_s is not None and now - t0 >= duration_s:
                break
            if idle_s is not None and last is not None and now - last >= idle_s:
                break
            m = bus.recv(timeout=0.1)
            if m is None:
                continue
            last = time.monotonic()
            logger.on_message_received(m)
            counts["frames"] += 1
            if m.is_error_frame:
                counts["error frames"] += 1
            elif m.is_extended_id:
                counts["other"] += 1
            else:
                counts[kinds.get(split_id(m.arbitration_id)[0], "other")] += 1
    finally:
        logger.stop()
    return {"frames": counts.pop("frames", 0), **dict(sorted(counts.items())),
            "wall_s": round(time.monotonic() - t0, 2)}
