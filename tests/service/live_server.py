"""A real ``epg serve`` on a free loopback port, for the service's tests (a module of its own: test modules
import it by name, which a ``conftest`` cannot be when several test folders hold one)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    """``python3 -m epg serve`` in a subprocess on a free loopback port, ready when /v2/health/ready says so."""

    def __init__(self, workers: int = 1, timeout_s: float = 120.0, env: dict[str, str] | None = None):
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.data_dir = tempfile.TemporaryDirectory(prefix="epg-serve-")  # its own store unless env names one
        env = {**os.environ, "PYTHONPATH": str(ROOT), "EPG_DATA_DIR": self.data_dir.name, **(env or {})}
        self.log = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a full pipe would stall the server
        self.proc = subprocess.Popen([sys.executable, "-m", "epg", "serve", "--port", str(self.port), "--workers",
                                      str(workers)], cwd=ROOT, env=env, stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                self.log.seek(0)
                raise RuntimeError(f"epg serve exited {self.proc.returncode}: {self.log.read()}")
            try:
                if httpx.get(f"{self.url}/v2/health/ready", timeout=1.0).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.3)
        self.stop()
        raise RuntimeError(f"epg serve not ready within {timeout_s} s")

    def stop(self) -> int:
        self.proc.terminate()
        try:
            return self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait()
        finally:
            self.data_dir.cleanup()
