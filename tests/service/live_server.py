"""A real ``epg serve`` on a free loopback port, for the service's tests (a module of its own: test modules
import it by name, which a ``conftest`` cannot be when several test folders hold one)."""

from __future__ import annotations

import tempfile
from pathlib import Path

from service.process import ServiceProcess, free_port

ROOT = Path(__file__).resolve().parents[2]
__all__ = ["ROOT", "Server", "free_port"]


class Server(ServiceProcess):
    """:class:`service.process.ServiceProcess` from the checkout's root on a store of its own (unless ``env``
    names one), started at once."""

    def __init__(self, workers: int = 1, timeout_s: float = 300.0, env: dict[str, str] | None = None):
        self.data = tempfile.TemporaryDirectory(prefix="epg-serve-")
        super().__init__(Path(self.data.name), workers=workers, cwd=ROOT, env={"PYTHONPATH": str(ROOT), **(env or {})})
        self.start(timeout_s)

    def stop(self) -> int | None:
        try:
            return super().stop()
        finally:
            self.data.cleanup()
