"""The classify routes' side of the asset history: a registered asset's machine data for a window, and the answer
recorded in its history (:mod:`monitor.store.history`, source ``rest``) — the store's synchronous work in the
thread pool, so the event loop never waits on the database."""

from __future__ import annotations

from collections.abc import Sequence
from time import time as wall_clock_s

import sqlalchemy as sa
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from monitor.classifier import Prediction, classify_window
from monitor.sequential import AssetVerdicts
from monitor.serving import ServedModel, answer_of
from monitor.store import assets
from monitor.store.db import utc_now
from monitor.store.history import Observation, Retention, record
from monitor.window import Window
from service import metrics
from service.errors import ClientError
from service.settings import Settings
from sim.asset import Asset

#: Per registered asset, the evidence over its answered windows (monitor.sequential), on the server's wall clock
#: (a window's start: its answer's time). In memory, this process's alone: a restart starts afresh, and with
#: several server workers each holds the windows it answered.
SEQUENTIAL = AssetVerdicts()


def _machine(store: sessionmaker[Session], asset_id: str) -> Asset:
    with store() as session:
        return assets.machine(assets.get_asset(session, asset_id))


async def stored_asset(store: sessionmaker[Session], asset_id: str, loc: tuple[str | int, ...]) -> Asset:
    """The registered asset's machine; 404 naming ``loc`` when none is registered under the id."""
    try:
        return await run_in_threadpool(_machine, store, asset_id)
    except assets.UnknownAsset as exc:
        raise ClientError(404, loc, str(exc), "not_found") from None


def _record(store: sessionmaker[Session], settings: Settings, items: Sequence[tuple[str, Observation]]) -> None:
    by_asset: dict[str, list[Observation]] = {}
    for asset_id, o in items:
        by_asset.setdefault(asset_id, []).append(o)
    with store.begin() as session:
        for asset_id, observations in by_asset.items():
            record(session, asset_id, observations, Retention.of(settings))


def answers(served: ServedModel, windows: Sequence[Window], started_s: float) -> list[tuple[Prediction, dict]]:
    """Each window's prediction and answer (:func:`monitor.serving.answer_of`), counted in the metrics."""
    out = []
    for w in windows:
        p = classify_window(served.model, w)
        out.append((p, answer_of(served, p, started_s)))
        metrics.count_answer(out[-1][1])
    return out


async def recorded(store: sessionmaker[Session], settings: Settings, served: ServedModel,
                   results: Sequence[tuple[Prediction, dict]], asset_ids: Sequence[str | None],
                   loc: tuple[str | int, ...] = ("body", "asset_id")) -> list[dict]:
    """The answers, once those for a registered asset (``asset_ids``, one per result, None: not recorded) are in
    its history: one transaction, committed before the answers go out (an answer says what the history holds);
    each such answer with its asset's sequential verdict after it (``sequential``). ``loc`` names the asset id's
    field for the 404 of an asset deleted meanwhile."""
    now = utc_now()
    items = [(a, Observation.of_prediction(p, time=now, source="rest", model_version=served.version,
                                           outside_training_range=answer["outside_training_range"]))
             for a, (p, answer) in zip(asset_ids, results, strict=True) if a is not None]
    if items:
        try:
            await run_in_threadpool(_record, store, settings, items)
        except sa.exc.IntegrityError:  # deleted since it was looked up: its foreign key refuses the rows
            raise ClientError(404, loc, "the asset was deleted while its window was classified",
                              "not_found") from None
    out = [a for _, a in results]
    wall_s = wall_clock_s()
    for asset_id, a in zip(asset_ids, out, strict=True):
        if asset_id is not None:
            a["sequential"] = SEQUENTIAL.update(asset_id, a["probabilities"], wall_s, served.window_s)
    return out
