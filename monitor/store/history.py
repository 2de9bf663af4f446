"""An asset's classification history, its latest spectrum and its summary — written by the REST service (source
``rest``) and the CAN monitor (``can``, ``replay``) through the same functions.

What is recorded is what the classifier already computed for the window (:class:`monitor.classifier.Prediction`):
the operating estimates are the analysis' own — RMS current of the fundamental and slip/speed from its
:class:`monitor.analysis.SpeedEstimate`, the line voltage where one was measured — and the spectrum is the
analysis' mean phase power re the fundamental, peak-held down to :data:`MAX_SPECTRUM_POINTS` points (a line
stays at its level and frequency), with the f_s ± r·f_mesh lines the features measured marked on it. An answer
that arrives without its analysis (classified through the service) is recorded from its evidence, with no
spectrum.

Retention (:class:`Retention`, from :class:`monitor.store.settings.StoreSettings`, under an asset's own limits
where it has them) is applied per asset as its rows are written: the rows past the age and past the count go in
the same transaction, through the ``(asset_id, time)`` index, so a write's cost stays bounded by what it adds.
"""

from __future__ import annotations

import base64
import logging
import math
import queue
import threading
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime, timedelta

import numpy as np
import sqlalchemy as sa
from sqlalchemy.orm import Session, sessionmaker

from monitor.classifier import Prediction
from monitor.features import line_of_name
from monitor.store.db import utc_now
from monitor.store.readings import add_reading
from monitor.store.settings import StoreSettings
from monitor.store.tables import AssetRow, ClassificationRow, SpectrumRow

log = logging.getLogger(__name__)

SOURCES = ("rest", "can", "replay")
#: Most points of a stored spectrum (the dashboard's plot).
MAX_SPECTRUM_POINTS = 2000
#: The evidence kept with each classification: what a regime call rests on (margins over the noise floor, the
#: incommensurate line, the spectrum's shape) and where the lines sit (supply and mesh frequency).
KEY_EVIDENCE_SUFFIXES = ("_margin_db",)
KEY_EVIDENCE = ("supply_frequency_hz", "mesh_frequency_hz", "floor_noise_db", "spectral_entropy",
                "envelope_incommensurate_db", "envelope_incommensurate_prominence_db")
_TINY_DB = -300.0


@dataclass(frozen=True)
class Spectrum:
    """A window's current spectrum for the dashboard: frequencies (Hz) and levels (dB re the fundamental) of at
    most :data:`MAX_SPECTRUM_POINTS` points, and its decisive lines."""

    freq_hz: list[float]
    level_db: list[float]
    lines: dict


@dataclass(frozen=True)
class Observation:
    """One classified window as the history stores it; ``time`` the window's end (UTC-aware)."""

    time: datetime
    source: str
    status: str
    regime: str
    probabilities: dict[str, float] | None
    reasons: list[dict]
    model_version: str
    current_rms_a: float | None = None
    voltage_rms_v: float | None = None
    slip: float | None = None
    speed_rpm: float | None = None
    evidence: dict[str, float | None] | None = None
    #: The features beyond the model's training range (:func:`monitor.feature_ranges.check`; None: not checked).
    outside_training_range: dict[str, list[float]] | None = None
    spectrum: Spectrum | None = field(default=None, compare=False, repr=False)
    #: The meters' reading at the window (:data:`monitor.store.readings.QUANTITIES`), stored beside it: the CAN
    #: path's meter frames (:class:`monitor.ingest.recorder.StoreRecorder`).
    reading: dict | None = field(default=None, compare=False, repr=False)

    @classmethod
    def of_prediction(cls, p: Prediction, *, time: datetime, source: str, model_version: str,
                      outside_training_range: dict | None = None) -> Observation:
        """From the classifier's prediction and its analysis (and its answer's ``outside_training_range``)."""
        speed, spec = p.speed, p.spectrum
        measured_voltage = spec is not None and spec.voltage_phasors is not None
        reasons = [{"code": r.code, "message": r.message} for r in p.reasons]
        return cls(time, _source(source), p.status, p.label, p.probabilities, reasons, model_version,
                   current_rms_a=None if spec is None else _finite(spec.fundamental_rms_a),
                   voltage_rms_v=_finite(speed.voltage_v) if speed is not None and measured_voltage else None,
                   slip=None if speed is None else _finite(speed.slip),
                   speed_rpm=None if speed is None else _finite(speed.speed_rpm),
                   evidence=key_evidence(p.evidence), outside_training_range=outside_training_range,
                   spectrum=spectrum_of(p))

    @classmethod
    def of_answer(cls, a: dict, *, time: datetime, source: str, model_version: str) -> Observation:
        """From an answer without its analysis (:func:`monitor.serving.answer`'s dict from a service): the
        estimates its evidence carries (none for a refused or implausible window), no voltage, no spectrum; the
        version the answer names (else ``model_version``)."""
        evidence = a.get("evidence") or {}
        version = (a.get("model") or {}).get("version") or model_version
        return cls(time, _source(source), a["status"], a["label"], a.get("probabilities"), _reasons(a), version,
                   current_rms_a=evidence.get("current_rms_a"), slip=evidence.get("slip"),
                   speed_rpm=evidence.get("speed_rpm"), evidence=key_evidence(evidence),
                   outside_training_range=a.get("outside_training_range"))


def _source(source: str) -> str:
    if source not in SOURCES:
        raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
    return source


def _reasons(answer: dict) -> list[dict]:
    return [{"code": r["code"], "message": r["message"]} for r in answer.get("reasons", ())]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def key_evidence(evidence: dict[str, float | None]) -> dict[str, float | None] | None:
    """The evidence kept with a classification (:data:`KEY_EVIDENCE`, the margins); None when there is none."""
    kept = {k: v for k, v in evidence.items() if k in KEY_EVIDENCE or k.endswith(KEY_EVIDENCE_SUFFIXES)}
    return kept or None


def spectrum_of(p: Prediction) -> Spectrum | None:
    """The prediction's spectrum, peak-held to at most :data:`MAX_SPECTRUM_POINTS` points (each point the
    strongest bin of its group, at that bin's frequency), and its lines: the fundamental, the noise floor and
    each f_s ± r·f_mesh line the features measured (level from the evidence; ``period`` marks the reported
    period's line). None when the gate refused the window before its spectrum."""
    spec = p.spectrum
    if spec is None:
        return None
    power = np.asarray(spec.power_rel, dtype=float).mean(axis=0)
    step = math.ceil(power.size / MAX_SPECTRUM_POINTS)
    groups = np.pad(power, (0, -power.size % step), constant_values=-np.inf).reshape(-1, step)
    bins = np.arange(groups.shape[0]) * step + np.argmax(groups, axis=1)
    level = 10 * np.log10(np.maximum(power[bins], 10 ** (_TINY_DB / 10)))
    lines: dict = {"fundamental_hz": round(spec.fundamental_hz, 4), "period": p.period,
                   "noise_floor_db": p.evidence.get("floor_noise_db"), "sidebands": []}
    f0, fm = p.evidence.get("supply_frequency_hz"), p.evidence.get("mesh_frequency_hz")
    if f0 is not None and fm is not None:
        for name, value in p.evidence.items():
            line = line_of_name(name)
            if line is None:
                continue
            side, r = line
            lines["sidebands"].append({"name": name, "ratio": r, "side": "+" if side > 0 else "-",
                                       "freq_hz": round(abs(f0 + side * r * fm), 4), "level_db": value,
                                       "period": p.period is not None and math.isclose(r, 1 / p.period)})
    return Spectrum(np.round(bins * spec.df_hz, 4).tolist(), np.round(level, 2).tolist(), lines)


@dataclass(frozen=True)
class Retention:
    """How much history an asset keeps: rows younger than ``max_age_days`` and at most ``max_windows`` of them,
    the newest (None: no limit of that kind)."""

    max_age_days: float | None = None
    max_windows: int | None = None

    @classmethod
    def of(cls, settings: StoreSettings) -> Retention:
        """The default of every asset (``EPG_HISTORY_MAX_AGE_DAYS``, ``EPG_HISTORY_MAX_WINDOWS``)."""
        return cls(settings.history_max_age_days, settings.history_max_windows)

    def under(self, override: dict | None) -> Retention:
        """This default under an asset's own limits (:attr:`AssetRow.retention`: the keys it sets win)."""
        return replace(self, **(override or {}))


def record(session: Session, asset_id: str, observations: Sequence[Observation], retention: Retention) -> None:
    """Add ``observations`` to ``asset_id``'s history (the asset must exist: a foreign key), its stored spectrum
    replaced by the newest one given where that is newer, and the retention applied to the asset (``retention``
    the default, under the asset's own limits)."""
    if not observations:
        return
    session.add_all([ClassificationRow(
        asset_id=asset_id, time=o.time, source=o.source, status=o.status, regime=o.regime,
        probabilities=o.probabilities, reasons=o.reasons, model_version=o.model_version,
        current_rms_a=o.current_rms_a, voltage_rms_v=o.voltage_rms_v, slip=o.slip, speed_rpm=o.speed_rpm,
        evidence=o.evidence, outside_training_range=o.outside_training_range) for o in observations])
    for o in observations:
        if o.reading:
            add_reading(session, asset_id, o.time, o.source, **o.reading)
    with_spectrum = [o for o in observations if o.spectrum is not None]
    if with_spectrum:
        put_spectrum(session, asset_id, max(with_spectrum, key=lambda o: o.time))
    session.flush()
    prune(session, asset_id, retention)


def put_spectrum(session: Session, asset_id: str, o: Observation) -> None:
    """``o``'s spectrum as the asset's, unless the stored one is newer: one UPDATE (the stored arrays are never
    read back), an INSERT for the asset's first."""
    s = o.spectrum
    values = {"time": o.time, "model_version": o.model_version, "freq_hz": s.freq_hz, "level_db": s.level_db,
              "lines": s.lines}
    table = SpectrumRow.__table__  # Core: the ORM's UPDATE builds a statement around the arrays, ~30x slower
    updated = session.execute(table.update().where(table.c.asset_id == asset_id, table.c.time <= o.time),
                              values).rowcount
    if not updated and session.scalar(sa.select(SpectrumRow.time).where(SpectrumRow.asset_id == asset_id)) is None:
        session.add(SpectrumRow(asset_id=asset_id, **values))


def prune(session: Session, asset_id: str, retention: Retention, now: datetime | None = None) -> int:
    """Delete ``asset_id``'s rows past its retention (``retention`` the default, under the asset's own limits);
    how many went."""
    override = session.scalar(sa.select(AssetRow.retention).where(AssetRow.id == asset_id))
    return _prune(session, asset_id, retention.under(override), now)


def _prune(session: Session, asset_id: str, retention: Retention, now: datetime | None) -> int:
    rows = ClassificationRow
    deleted = 0
    if retention.max_age_days is not None:
        cutoff = (now or utc_now()) - timedelta(days=retention.max_age_days)
        deleted += session.execute(sa.delete(rows).where(rows.asset_id == asset_id, rows.time < cutoff)).rowcount
    if retention.max_windows is not None:
        oldest_kept = session.execute(
            sa.select(rows.time, rows.id).where(rows.asset_id == asset_id).order_by(rows.time.desc(), rows.id.desc())
            .offset(retention.max_windows - 1).limit(1)).first()
        if oldest_kept is not None:
            t, i = oldest_kept
            deleted += session.execute(sa.delete(rows).where(
                rows.asset_id == asset_id, sa.or_(rows.time < t, sa.and_(rows.time == t, rows.id < i)))).rowcount
    return deleted


def prune_all(session: Session, retention: Retention, now: datetime | None = None) -> int:
    """:func:`prune` every asset, each under its own limits (``epg db prune``: the age limit for assets that no
    longer write)."""
    return sum(_prune(session, asset_id, retention.under(override), now)
               for asset_id, override in session.execute(sa.select(AssetRow.id, AssetRow.retention)))


# Reading -----------------------------------------------------------------------------------------------------

#: The columns of a history row as the API and the CSV export give them, in order.
COLUMNS = ("id", "time", "source", "status", "regime", "probabilities", "reasons", "model_version", "current_rms_a",
           "voltage_rms_v", "slip", "speed_rpm", "evidence", "outside_training_range")


def row_dict(row: ClassificationRow) -> dict:
    return {c: getattr(row, c) for c in COLUMNS}


def encode_cursor(row: ClassificationRow) -> str:
    """An opaque paging cursor: the position (time, id) after which the next page starts."""
    return base64.urlsafe_b64encode(f"{row.time.isoformat()}|{row.id}".encode()).decode().rstrip("=")


def decode_cursor(text: str) -> tuple[datetime, int]:
    """The position of a cursor from :func:`encode_cursor`; ValueError for anything else."""
    try:
        time, _, ident = base64.urlsafe_b64decode(text + "=" * (-len(text) % 4)).decode().partition("|")
        position = datetime.fromisoformat(time), int(ident)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"not a cursor this service gave: {exc}") from None
    if position[0].tzinfo is None or not 0 < position[1] < 2**63:
        raise ValueError("not a cursor this service gave")
    return position


def history(session: Session, asset_id: str, *, start: datetime | None = None, end: datetime | None = None,
            limit: int = 100, after: tuple[datetime, int] | None = None) -> tuple[list[ClassificationRow], str | None]:
    """``asset_id``'s classifications with ``start`` <= time < ``end``, oldest first, at most ``limit`` of them
    after the cursor position ``after``; and the next page's cursor (None on the last page)."""
    rows = ClassificationRow
    query = sa.select(rows).where(rows.asset_id == asset_id).order_by(rows.time, rows.id).limit(limit + 1)
    if start is not None:
        query = query.where(rows.time >= start)
    if end is not None:
        query = query.where(rows.time < end)
    if after is not None:
        t, i = after
        query = query.where(sa.or_(rows.time > t, sa.and_(rows.time == t, rows.id > i)))
    page = list(session.scalars(query))
    more = len(page) > limit
    page = page[:limit]
    return page, encode_cursor(page[-1]) if more else None


def iter_history(sessions: sessionmaker[Session], asset_id: str, *, start: datetime | None = None,
                 end: datetime | None = None, page: int = 1000) -> Iterator[ClassificationRow]:
    """Every row of the range, oldest first, read a page (one short transaction) at a time: an export of a
    long history neither holds it in memory nor keeps a transaction open while it is sent."""
    after = None
    while True:
        with sessions() as session:
            rows, cursor = history(session, asset_id, start=start, end=end, limit=page, after=after)
        yield from rows
        if cursor is None:
            return
        after = (rows[-1].time, rows[-1].id)


def spectrum(session: Session, asset_id: str) -> SpectrumRow | None:
    return session.get(SpectrumRow, asset_id)


def summary(session: Session, asset_id: str, windows: int) -> dict:
    """The asset's state: ``latest`` (its newest classification), ``verdict`` over its last ``windows`` windows
    (the regime most of the classified ones gave, its share, the counts by regime and by status) and
    ``last_regime_change`` (when the classified windows' regime last changed, from what to what; None if never)."""
    rows = ClassificationRow
    newest_first = (rows.time.desc(), rows.id.desc())
    recent = list(session.scalars(sa.select(rows).where(rows.asset_id == asset_id).order_by(*newest_first)
                                  .limit(windows)))
    classified = Counter(r.regime for r in recent if r.status == "classified")
    regime, n = classified.most_common(1)[0] if classified else ("unknown", 0)
    verdict = {"regime": regime, "share": n / sum(classified.values()) if classified else None,
               "windows": len(recent), "regimes": dict(classified),
               "statuses": dict(Counter(r.status for r in recent))}
    return {"latest": row_dict(recent[0]) if recent else None, "verdict": verdict,
            "last_regime_change": _last_change(session, asset_id)}


def _last_change(session: Session, asset_id: str) -> dict | None:
    """The first window of the current run of classified regimes, and the regime before it."""
    rows = ClassificationRow
    classified = sa.select(rows).where(rows.asset_id == asset_id, rows.status == "classified")
    latest = session.scalars(classified.order_by(rows.time.desc(), rows.id.desc()).limit(1)).first()
    if latest is None:
        return None
    before = session.scalars(classified.where(
        rows.regime != latest.regime, sa.or_(rows.time < latest.time, sa.and_(rows.time == latest.time,
                                                                               rows.id < latest.id)))
        .order_by(rows.time.desc(), rows.id.desc()).limit(1)).first()
    if before is None:
        return None
    first = session.scalars(classified.where(sa.or_(rows.time > before.time, sa.and_(rows.time == before.time,
                                                                                      rows.id > before.id)))
                            .order_by(rows.time, rows.id).limit(1)).one()
    return {"time": first.time, "from": before.regime, "to": first.regime}


# The CAN monitor's writer --------------------------------------------------------------------------------------

class HistoryWriter:
    """Observations from the bus loop written by a thread of its own, in batches (one transaction each): the loop
    only queues. A store error is logged and counted, the batch kept and retried with back-off (1 s doubling to
    30 s); past ``max_queued`` waiting observations new ones are dropped and counted. Only the newest spectrum
    per asset is held (the store keeps no other), so a queue of a failing store's windows costs their rows, not
    ~100 kB of spectrum each. ``count(event, n)`` receives ``store_written``, ``store_errors``,
    ``store_dropped``."""

    def __init__(self, sessions: sessionmaker[Session], retention: Retention, *, count: Callable[[str, int], None],
                 max_queued: int = 10_000, batch: int = 256):
        self.sessions, self.retention, self.count, self.batch = sessions, retention, count, batch
        self._queue: queue.Queue[tuple[str, Observation]] = queue.Queue(maxsize=max_queued)
        self._spectra: dict[str, Observation] = {}  # asset → the newest observation with a spectrum, unwritten
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="epg-history-writer", daemon=True)
        self._thread.start()

    def put(self, asset_id: str, observation: Observation) -> bool:
        """Queue one observation; False (counted ``store_dropped``) when the queue is full."""
        if observation.spectrum is not None:  # held first: the batch that takes the row finds its spectrum
            self._hold_spectrum(asset_id, observation)
        try:
            self._queue.put_nowait((asset_id, replace(observation, spectrum=None)))
        except queue.Full:
            self.count("store_dropped", 1)
            return False
        return True

    def _hold_spectrum(self, asset_id: str, o: Observation) -> None:
        with self._lock:
            held = self._spectra.get(asset_id)
            if held is None or held.time <= o.time:
                self._spectra[asset_id] = o

    def close(self, timeout_s: float = 30.0) -> None:
        """Write what is queued (one last attempt for a failing store) and stop the thread."""
        self._stop.set()
        self._thread.join(timeout_s)

    def _run(self) -> None:
        pending: list[tuple[str, Observation]] = []
        delay = 1.0
        while True:
            stopping = self._stop.is_set()
            pending += self._take(self.batch - len(pending), wait=not pending and not stopping)
            if not pending:
                if stopping:
                    return
                continue
            if self._write(pending):
                pending, delay = [], 1.0
            elif stopping:
                self.count("store_dropped", len(pending) + self._queue.qsize())
                log.error("history: %d observations not written, the store is failing", len(pending))
                return
            else:
                self._stop.wait(delay)
                delay = min(2 * delay, 30.0)

    def _take(self, n: int, wait: bool) -> list[tuple[str, Observation]]:
        out = []
        try:
            if wait:
                out.append(self._queue.get(timeout=0.2))
            while len(out) < n:
                out.append(self._queue.get_nowait())
        except queue.Empty:
            pass
        return out

    def _write(self, items: list[tuple[str, Observation]]) -> bool:
        """One transaction per asset; False when the store failed (the asset's observations stay in ``items`` for
        the retry). An asset that is gone (its foreign key fails) loses its observations, counted as dropped."""
        by_asset: dict[str, list[Observation]] = {}
        for asset_id, o in items:
            by_asset.setdefault(asset_id, []).append(o)
        for asset_id, observations in by_asset.items():
            with self._lock:
                spectrum = self._spectra.pop(asset_id, None)
            try:
                with self.sessions.begin() as session:
                    record(session, asset_id, observations, self.retention)
                    if spectrum is not None:
                        put_spectrum(session, asset_id, spectrum)
            except sa.exc.IntegrityError as exc:
                self.count("store_errors", 1)
                self.count("store_dropped", len(observations))
                log.warning("history: asset %s refused %d observations: %s", asset_id, len(observations), exc.orig)
            except sa.exc.SQLAlchemyError as exc:
                if spectrum is not None:
                    self._hold_spectrum(asset_id, spectrum)
                self.count("store_errors", 1)
                log.warning("history: writing %d observations of asset %s failed: %s", len(observations), asset_id,
                            exc)
                items[:] = [(a, o) for a, o in items if a not in _done(by_asset, asset_id)]
                return False
            else:
                self.count("store_written", len(observations))
        return True


def _done(by_asset: dict[str, list[Observation]], failed: str) -> set[str]:
    """The assets written before ``failed`` (dict order is the writing order)."""
    out = set()
    for asset_id in by_asset:
        if asset_id == failed:
            return out
        out.add(asset_id)
    return out
