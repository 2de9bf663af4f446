"""The served model behind one object, which the routes reach only through :mod:`service.deps`: the store's active
version, hot-swapped.

Each worker watches the store's active version (a read every :data:`POLL_S`, so a worker serves a version well
within a second after it was activated, however many workers or replicas there are) and, when it changed, loads
the new model in a thread — off the event loop, which goes on answering with the old one — then swaps it in with
one assignment (the newest registration and the rollback's target are loaded beforehand). A request holds the
:class:`~monitor.serving.ServedModel` it started with, so requests in flight finish on the old model, and each
answer names the version (the registry id) that produced it.
"""

from __future__ import annotations

import asyncio
import logging
from pathlib import Path

from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from monitor.serving import ServedModel
from monitor.store import registry

log = logging.getLogger("service.models")

#: how often a worker reads the active version, s: a new one is served within this (it is loaded beforehand when
#: it is the newest registration or the rollback's target; else add its load, 0.2 s for the shipped model)
POLL_S = 0.25


class ModelNotReady(Exception):
    """No model to serve (it failed to load); the reason is the message."""


class ModelSlot:
    """The active model of this worker, or why there is none."""

    def __init__(self, data_dir: Path, served_name: str, poll_s: float = POLL_S):
        self.data_dir = Path(data_dir)
        self.served_name = served_name
        self.poll_s = poll_s
        self.sessions: sessionmaker[Session] | None = None
        self._served: ServedModel | None = None
        self._error = "not loaded yet"
        self._loaded: dict[str, ServedModel] = {}  # the served version and the likely next ones, by id

    def attach(self, sessions: sessionmaker[Session], default_model: Path) -> None:
        """Open on the store (at start-up): register and activate ``default_model`` if no model ever was, then
        load the active one."""
        self.sessions = sessions
        try:
            registry.ensure_default(sessions, self.data_dir, default_model)
        except registry.RegistryError as exc:
            self._error = str(exc)
            log.error(self._error)
        self._sync()

    def _load(self, model_id: str) -> ServedModel | None:
        """A version from this worker's cache or the store, warmed up (:meth:`ServedModel.warm_up`: a model's
        first classification pays for its own first-call costs, which a hot-swapped model would otherwise put on
        its first request); None (logged) when it fails to load or to classify the warm-up windows."""
        if (served := self._loaded.get(model_id)) is not None:
            return served
        try:
            with self.sessions() as s:
                served = registry.load(self.data_dir, registry.get(s, model_id))
            served.warm_up()
            return served
        except (ValueError, OSError) as exc:
            self._error = f"model {model_id}: {exc}"
            log.error("%s; still serving %s", self._error, self._served.version if self._served else "nothing")
            return None

    def _sync(self) -> None:
        """Read the active version and, if it is not the one served, load (unless preloaded) and swap it in.
        Blocking: run in a thread from the event loop. A model that fails to load leaves the one served in place,
        logged."""
        with self.sessions() as s:
            active = registry.active_id(s)
        if active is not None and (self._served is None or self._served.version != active):
            if (served := self._load(active)) is not None:
                previous, self._served = self._served, served
                log.info("serving model %s version %s (hash %s)%s", served.name, served.version, served.hash[:16],
                         f", was {previous.version}" if previous else "")

    def _preload(self) -> None:
        """Keep the likely next versions loaded (the newest registration, the rollback's target), so that their
        activation is only a swap; in a thread of its own, so that a slow load never delays :meth:`_sync`."""
        with self.sessions() as s:
            upcoming = registry.likely_next(s)
        keep = {m.version: m for m in ([self._served] if self._served else [])}
        for model_id in upcoming:
            if model_id not in keep and (served := self._load(model_id)) is not None:
                keep[model_id] = served
        self._loaded = keep

    async def watch(self) -> None:
        """Follow the store's active version until cancelled (a task of the worker's lifespan), and preload."""
        preload = asyncio.create_task(self._every(self._preload, 4 * self.poll_s))
        try:
            await self._every(self._sync, self.poll_s)
        finally:
            preload.cancel()

    @staticmethod
    async def _every(step, period_s: float) -> None:
        while True:
            await asyncio.sleep(period_s)
            try:
                await asyncio.to_thread(step)
            except SQLAlchemyError as exc:  # the store unreachable for a moment: go on with the model served
                log.error("reading the registry: %s", exc)

    @property
    def ready(self) -> bool:
        return self._served is not None

    @property
    def error(self) -> str | None:
        return None if self.ready else self._error

    def active(self) -> ServedModel:
        if self._served is None:
            raise ModelNotReady(self._error)
        return self._served

    def find(self, name: str, version: str | None = None) -> ServedModel | None:
        """The active model if ``name`` is the served name (``EPG_MODEL_NAME``, the one clients were given:
        it follows every activation) or the active model's registry name, and ``version`` (if given) is its
        version; else None."""
        s = self.active()
        return s if name in (self.served_name, s.name) and version in (None, s.version) else None
