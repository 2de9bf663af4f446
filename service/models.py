"""The served model behind one object, which the routes reach only through :mod:`service.deps`.

Part 1 serves one model file (``Settings.model_path``), loaded at start-up; part 2's registry replaces
:meth:`ModelSlot.load` and :meth:`ModelSlot.active` with the store's active version (hot-swap), the routes
unchanged.
"""

from __future__ import annotations

import logging
from pathlib import Path

from monitor.serving import ServedModel, load_served

log = logging.getLogger("service.models")


class ModelNotReady(Exception):
    """No model to serve (it failed to load); the reason is the message."""


class ModelSlot:
    """The one active model, or why there is none."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._served: ServedModel | None = None
        self._error = "not loaded yet"

    def load(self) -> None:
        """Load the model file; a failure leaves the slot empty with the reason (readiness answers 503)."""
        try:
            self._served = load_served(self.path)
        except ValueError as exc:
            self._served, self._error = None, f"model {self.path}: {exc}"
            log.error(self._error)
            return
        s = self._served
        log.info("serving model %s version %s (hash %s) from %s", s.name, s.version, s.hash[:16], self.path)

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
