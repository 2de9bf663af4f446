"""A real PostgreSQL for the ``db`` tests: Debian's server binaries, a throw-away cluster on a free loopback port.

PostgreSQL refuses to run as root, so as root the cluster belongs to the ``postgres`` user. Set
``EPG_TEST_POSTGRES_URL`` (a server URL whose user may create databases) to use a server of your own instead.
"""

from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile
import uuid
from pathlib import Path


class CannotStart(RuntimeError):
    """No PostgreSQL server here (the binaries are missing or the cluster would not start)."""


def _bindir() -> Path:
    found = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    if not found:
        raise CannotStart("no PostgreSQL server binaries under /usr/lib/postgresql (Debian package postgresql)")
    return Path(found[-1]).parent


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresServer:
    """``start()`` a private cluster, ``database()`` a fresh empty database URL per test, ``stop()`` it all."""

    def __init__(self) -> None:
        self.root: Path | None = None
        self.url: str | None = None

    def _run(self, *argv: str) -> None:
        as_owner = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        done = subprocess.run([*as_owner, *argv], capture_output=True, text=True, timeout=120)
        if done.returncode:
            raise CannotStart(f"{Path(argv[0]).name} failed ({done.returncode}): {done.stderr.strip()[-800:]}")

    def start(self) -> str:
        if url := os.environ.get("EPG_TEST_POSTGRES_URL"):
            self.url = url
            return url
        bindir = _bindir()
        self.root = Path(tempfile.mkdtemp(prefix="epg-pg-"))
        if os.geteuid() == 0:
            shutil.chown(self.root, "postgres", "postgres")
        data, port = self.root / "data", _free_port()
        self._run(str(bindir / "initdb"), "-D", str(data), "-U", "epg", "--auth=trust", "-E", "UTF8", "--no-sync")
        self._run(str(bindir / "pg_ctl"), "-D", str(data), "-l", str(self.root / "log"), "-w", "-t", "60", "-o",
                  f"-p {port} -k {self.root} -c listen_addresses=127.0.0.1 -c fsync=off", "start")
        self.url = f"postgresql+psycopg://epg@127.0.0.1:{port}/postgres"
        return self.url

    def database(self) -> str:
        """A new empty database on the server, as a URL."""
        import sqlalchemy as sa

        name = f"t_{uuid.uuid4().hex[:12]}"
        engine = sa.create_engine(self.url, isolation_level="AUTOCOMMIT")
        with engine.connect() as connection:
            connection.execute(sa.text(f"CREATE DATABASE {name}"))
        engine.dispose()
        return self.url.rsplit("/", 1)[0] + f"/{name}"

    def stop(self) -> None:
        if self.root is None:
            return
        self._run(str(_bindir() / "pg_ctl"), "-D", str(self.root / "data"), "-m", "immediate", "stop")
        shutil.rmtree(self.root, ignore_errors=True)
