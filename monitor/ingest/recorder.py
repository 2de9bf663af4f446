"""The CAN path's asset history: ``epg monitor``/``epg replay --store [URL] --store-asset NODE=ID`` record each
window of a mapped node into that registered asset's history (:mod:`monitor.store.history`, the service's store
and functions; source ``can`` or ``replay``), through a :class:`monitor.store.history.HistoryWriter`: the
ingestion only queues, a thread of the writer's own writes in batches, a store error is logged and counted
(``store_errors`` in the counters), never the bus loop's end."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime, timedelta

import sqlalchemy.exc
from sqlalchemy.orm import Session, sessionmaker

from monitor.ingest.ingestion import PredictionDict
from monitor.ingest.stats import IngestStats
from monitor.store import assets, db
from monitor.store.db import utc_now
from monitor.store.history import HistoryWriter, Observation, Retention
from monitor.store.settings import StoreSettings
from sim.asset import Asset
from sim.params import ParameterError

#: Bus timestamps from this value on are Unix times (a live bus, a log with absolute times); earlier ones are a
#: log's own clock, placed at the replay's start.
EPOCH_FROM_S = 1e9


def parse_mapping(values: list[str], nodes: list[int] | None) -> dict[int, str]:
    """``--store-asset`` values (``NODE=ID``, or a bare ``ID`` when ``--asset-id`` names one node) as node → id;
    ParameterError naming the value at fault."""
    out: dict[int, str] = {}
    for v in values:
        node_text, sep, asset_id = v.rpartition("=")
        if not sep:
            if not nodes or len(nodes) != 1:
                raise ParameterError(f"--store-asset {v}: give NODE=ID (a bare ID needs exactly one --asset-id)")
            node = nodes[0]
        else:
            try:
                node = int(node_text)
            except ValueError:
                raise ParameterError(f"--store-asset {v}: NODE must be a node id 0-15") from None
        if not 0 <= node <= 15:
            raise ParameterError(f"--store-asset {v}: node ids are 0-15")
        try:
            out[node] = assets.check_id(asset_id)
        except ValueError as exc:
            raise ParameterError(f"--store-asset {v}: {exc}") from None
    return out


def open_store(url: str | None) -> tuple[sessionmaker[Session], StoreSettings]:
    """The store at ``url`` (None: EPG_DATABASE_URL / EPG_DATA_DIR), which must be on this code's schema;
    ParameterError otherwise."""
    from monitor.cli import load_settings

    settings = load_settings(StoreSettings, "EPG_", **({"database_url": url} if url else {}))
    try:
        engine = db.engine_for(settings.store_url)
        db.check_current(engine)
    except (sqlalchemy.exc.ArgumentError, sqlalchemy.exc.OperationalError, db.SchemaOutOfDate) as exc:
        raise ParameterError(f"--store {settings.store_url}: {getattr(exc, 'orig', None) or exc}") from None
    return db.sessions(engine), settings


def machines(sessions: sessionmaker[Session], mapping: dict[int, str]) -> dict[int, Asset]:
    """Each mapped node's registered machine; ParameterError for an id nobody registered."""
    with sessions() as session:
        try:
            return {node: assets.machine(assets.get_asset(session, a)) for node, a in mapping.items()}
        except assets.UnknownAsset as exc:
            raise ParameterError(f"--store-asset: {exc}") from None


class StoreRecorder:
    """The ingestion's ``on_result``: each window of a mapped node (classified, abstained, implausible, refused by
    the gate or by the ingestion) queued for its asset's history; windows of other nodes are not recorded."""

    def __init__(self, writer: HistoryWriter, mapping: dict[int, str], *, source: str, window_s: float,
                 model_version: str, ambient_c: float = 20.0):
        self.writer, self.mapping, self.source = writer, mapping, source
        self.window_s, self.model_version, self.ambient_c = window_s, model_version, ambient_c
        self.started = utc_now()

    def reading(self, meters: dict[str, float]) -> dict | None:
        """The node's latest meter frames as a reading (the asset's readings, for the advice and the prognosis):
        the three phase RMS currents, the mean of the three line voltages, the gear temperature less the ambient
        (``EPG_AMBIENT_TEMPERATURE_C``); None when no meter frame came yet."""
        currents = [meters[k] for k in ("CurrentRmsA", "CurrentRmsB", "CurrentRmsC") if k in meters]
        voltages = [meters[k] for k in ("VoltageRmsAB", "VoltageRmsBC", "VoltageRmsCA") if k in meters]
        out = {"stator_current_a": currents if len(currents) == 3 else None,
               "voltage_v": sum(voltages) / 3 if len(voltages) == 3 and all(voltages) else None,
               "temperature_rise_c": meters["GearTemperature"] - self.ambient_c if "GearTemperature" in meters
               else None}
        return out if any(v is not None for v in out.values()) else None

    def time_of(self, t_start_s: float) -> datetime:
        """The window's end (UTC): a Unix time as it is, a log's own clock from the replay's start."""
        t = t_start_s + self.window_s
        if t >= EPOCH_FROM_S:
            return datetime.fromtimestamp(t, UTC)
        return self.started + timedelta(seconds=t)

    def __call__(self, result: dict) -> None:
        asset_id = self.mapping.get(result["asset"])
        if asset_id is None or result.get("error"):
            return
        time, p = self.time_of(result["t_start_s"]), result["prediction"]
        if p is None:
            o = Observation(time, self.source, "refused", "unknown", None, result["refused"], self.model_version)
        elif isinstance(p, PredictionDict):
            o = Observation.of_prediction(p.prediction, time=time, source=self.source,
                                          model_version=self.model_version,
                                          outside_training_range=p["outside_training_range"])
        else:  # an answer from a service: its own model version
            o = Observation.of_answer(p, time=time, source=self.source, model_version=self.model_version)
        self.writer.put(asset_id, replace(o, reading=self.reading(result.get("meters") or {})))


def recorder(url: str | None, mapping: dict[int, str], *, source: str, window_s: float, model_version: str,
             stats: IngestStats) -> tuple[StoreRecorder, dict[int, Asset]]:
    """The recorder for the store at ``url`` and the mapped nodes' machines (the windows' asset data)."""
    sessions, settings = open_store(url)
    nodes = machines(sessions, mapping)
    writer = HistoryWriter(sessions, Retention.of(settings), count=stats.count)
    return StoreRecorder(writer, mapping, source=source, window_s=window_s, model_version=model_version,
                         ambient_c=settings.ambient_temperature_c), nodes
