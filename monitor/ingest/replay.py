"""Replay of a recorded CAN log through the same ingestion as the live bus: every format python-can's
``LogReader`` reads (.asc .blf .log .trc .csv, .mf4 with asammdf), as fast as possible or paced by
``MessageSync`` (real time or ``speed`` × faster), its skip of long silences reported."""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import can

from monitor.ingest.ingestion import BATCH_FRAMES, Ingestion

#: In paced replay, frames are ingested at least every PACED_BATCH_S of log time, so results come as they would live.
PACED_BATCH_S = 0.05


def replay(path: Path, ingestion: Ingestion, *, speed: float | None = None, skip_s: float = 5.0) -> dict:
    """Ingest the log at ``path``; ``speed`` None: as fast as possible, else paced at ``speed`` × real time.
    Returns the summary (:func:`summary`) with every window's result."""
    path = Path(path)
    if not path.exists():
        raise ValueError(f"{path}: no such file")
    skipped_gaps: list[dict] = []
    results: list[dict] = []
    t0 = time.perf_counter()
    try:
        reader = can.LogReader(path)
    except Exception as exc:  # noqa: BLE001 — each reader raises its own types on a file it cannot parse
        raise ValueError(f"{path}: python-can cannot read it ({type(exc).__name__}: {exc})") from None
    read_error: list[str] = []
    with reader:
        frames = _guarded(reader, read_error)
        messages: Iterable[can.Message] = frames if speed is None else _paced(frames, speed, skip_s, skipped_gaps)
        batch: list[can.Message] = []
        for m in messages:
            batch.append(m)
            if len(batch) >= BATCH_FRAMES or (speed is not None and m.timestamp - batch[0].timestamp >= PACED_BATCH_S):
                results += ingestion.feed(batch)
                batch = []
        results += ingestion.feed(batch)
    results += ingestion.flush()
    if read_error and ingestion.stats.frames == 0:
        raise ValueError(f"{path}: python-can cannot read it ({read_error[0]})")
    out = summary(path, ingestion, results, time.perf_counter() - t0, skipped_gaps)
    if read_error:
        out["read_error"] = read_error[0]
    return out


def _guarded(reader: Iterable[can.Message], error: list[str]) -> Iterator[can.Message]:
    """The reader's frames until it cannot parse on: a damaged tail ends the log (said in the summary), and
    what was read before it is still ingested."""
    n = 0
    try:
        for m in reader:
            n += 1
            yield m
    except Exception as exc:  # noqa: BLE001 — each reader raises its own types on a file it cannot parse
        error.append(f"{type(exc).__name__}: {exc} after {n} frames")


def _paced(messages: Iterable[can.Message], speed: float, skip_s: float, skipped: list[dict]) -> Iterator[can.Message]:
    """``messages`` at their recorded pace ÷ ``speed`` through MessageSync (which paces by timestamps: they are
    divided by ``speed`` on the way in and restored on the way out), silences over ``skip_s`` noted."""
    def scaled() -> Iterator[can.Message]:
        last = None
        for m in messages:
            if last is not None and (m.timestamp - last) / speed > skip_s:
                skipped.append({"after_s": last, "silence_s": m.timestamp - last})
            last = m.timestamp
            m.timestamp /= speed
            yield m

    for m in can.MessageSync(scaled(), timestamps=True, skip=skip_s):
        m.timestamp *= speed
        yield m


def summary(path: Path, ingestion: Ingestion, results: list[dict], wall_s: float, skipped_gaps: list[dict]) -> dict:
    """Frames read, skipped by reason, windows by outcome, regimes over time per asset (runs of one label)."""
    stats = ingestion.stats.snapshot()
    timeline: list[dict] = []
    for r in sorted(results, key=lambda r: (r["asset"], r["window"])):
        label = r["prediction"]["label"] if r["prediction"] else "refused"
        last = timeline[-1] if timeline else None
        if last and last["asset"] == r["asset"] and last["label"] == label:
            last["to_s"], last["windows"] = r["t_start_s"], last["windows"] + 1
        else:
            timeline.append({"asset": r["asset"], "label": label, "from_s": r["t_start_s"], "to_s": r["t_start_s"],
                             "windows": 1})
    return {"log": str(path), "wall_s": wall_s, **stats, "silences_skipped": skipped_gaps, "timeline": timeline,
            "results": results}
