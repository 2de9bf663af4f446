"""``epg serve`` as a child process on loopback, ready when its readiness probe says so: what ``epg demo`` runs the
service as (a real uvicorn, the same as a user's), and what the tests start their live servers with."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class ServiceProcess:
    """``python -m epg serve`` on ``port`` (a free one by default) over the store in ``data_dir``; ``env`` adds
    ``EPG_*`` settings. Its output goes to a file (a full pipe would stall the server), read back on failure."""

    def __init__(self, data_dir: Path, *, port: int | None = None, workers: int = 1, env: dict | None = None,
                 cwd: Path | None = None, log_path: Path | None = None):
        self.port = port or free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data_dir, self.workers, self.cwd = Path(data_dir), workers, cwd
        self.env = {**os.environ, "EPG_DATA_DIR": str(self.data_dir), **(env or {})}
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None

    def start(self, timeout_s: float = 300.0) -> ServiceProcess:
        """Start it and wait until ``/v2/health/ready`` answers 200; RuntimeError with its log if it exits or
        is not ready in time."""
        self.log = open(self.log_path, "w+") if self.log_path else tempfile.TemporaryFile(mode="w+")  # noqa: SIM115
        self.proc = subprocess.Popen([sys.executable, "-m", "epg", "serve", "--port", str(self.port), "--workers",
                                      str(self.workers)], cwd=self.cwd, env=self.env, stdout=self.log,
                                     stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"epg serve exited {self.proc.returncode}: {self.output()}")
            try:
                if httpx.get(f"{self.url}/v2/health/ready", timeout=1.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.3)
        output = self.output()
        self.stop()
        raise RuntimeError(f"epg serve not ready within {timeout_s} s: {output}")

    def output(self) -> str:
        self.log.flush()
        self.log.seek(0)
        return self.log.read()

    def stop(self) -> int | None:
        """SIGTERM (uvicorn's graceful shutdown), SIGKILL after 30 s; the exit code."""
        if self.proc is None:
            return None
        self.proc.terminate()
        try:
            return self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()
        finally:
            self.log.close()

    def __enter__(self) -> ServiceProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
