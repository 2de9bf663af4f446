"""The served model behind one object, which the routes reach only through :mod:`service.deps`: the store's active
version, hot-swapped.

Each worker reads the active version from the store at most once per :data:`REFRESH_S` (the cache that lets
every worker and replica serve a new activation within that time) and, when it changed, loads the new model in a
thread — off the event loop, which goes on answering with the old one meanwhile — then swaps it in with one
assignment. A request holds the :class:`~monitor.serving.ServedModel` it started with, so requests in flight
finish on the old model, and each answer names the version (the registry id) that produced it.
"""

from __future__ import annotations

import asyncio
import logging
import time
from pathlib import Path

from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from monitor.serving import ServedModel
from monitor.store import registry

log = logging.getLogger("service.models")

#: longest time a worker serves a version after another was activated, s
REFRESH_S = 1.0


class ModelNotReady(Exception):
    """No model to serve (it failed to load); the reason is the message."""


class ModelSlot:
    """The active model of this worker, or why there is none."""

    def __init__(self, data_dir: Path, refresh_s: float = REFRESH_S):
        self.data_dir = Path(data_dir)
        self.refresh_s = refresh_s
        self.sessions: sessionmaker[Session] | None = None
        self._served: ServedModel | None = None
        self._error = "not loaded yet"
        self._checked = -float("inf")
        self._lock = asyncio.Lock()
        self._loaded: dict[str, ServedModel] = {}  # the last two versions: a rollback swaps back at once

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

    def _active_id(self) -> str | None:
        with self.sessions() as s:
            return registry.active_id(s)

    def _sync(self) -> None:
        """Read the active version and, if it is not the one served, load and swap it in (blocking: run in a
        thread from the event loop). A model that fails to load leaves the one served in place, logged."""
        self._checked = time.monotonic()
        active = self._active_id()
        if active is None or (self._served is not None and self._served.version == active):
            return
        served = self._loaded.get(active)
        if served is None:
            try:
                with self.sessions() as s:
                    served = registry.load(self.data_dir, registry.get(s, active))
            except (ValueError, OSError) as exc:
                self._error = f"active model {active}: {exc}"
                log.error("%s; still serving %s", self._error, self._served.version if self._served else "nothing")
                return
            self._loaded = {k: v for k, v in self._loaded.items() if self._served and k == self._served.version}
            self._loaded[active] = served
        previous, self._served = self._served, served
        log.info("serving model %s version %s (hash %s)%s", served.name, served.version, served.hash[:16],
                 f", was {previous.version}" if previous else "")

    async def refresh(self) -> None:
        """At most once per ``refresh_s``: the store's active version, swapped in if it changed. One check at a
        time; requests meanwhile go on with the model served."""
        if self.sessions is None or time.monotonic() - self._checked < self.refresh_s or self._lock.locked():
            return
        async with self._lock:
            try:
                await asyncio.to_thread(self._sync)
            except SQLAlchemyError as exc:  # the store unreachable for a moment: go on with the model served
                log.error("reading the active model version: %s", exc)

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
        """The served model called ``name`` (at ``version`` if given), or None."""
        s = self.active()
        return s if s.name == name and version in (None, s.version) else None
