"""Streams for the CAN tests: three-phase currents and line voltages on the ADC's code grid (so that the frames
carry them exactly), framed as a meter node sends them, and an ingestion that keeps every window it is given."""

from __future__ import annotations

import shutil
import subprocess
from functools import lru_cache

import numpy as np

from monitor.ingest.framing import StreamFramer
from monitor.ingest.ingestion import Ingestion
from sim.asset import Asset
from sim.presets import get_preset

FS = 10000.0
STEP_I, STEP_V = 200 / 2**16, 2000 / 2**16


def signals(seconds: float, seed: int = 0) -> np.ndarray:
    """(n, 6) samples: currents a, b, c and voltages ab, bc, ca with a little noise, on the code grid."""
    t = np.arange(round(seconds * FS)) / FS
    phase = np.array([0, -2 * np.pi / 3, 2 * np.pi / 3])
    rng = np.random.default_rng(seed)
    i = 30 * np.sin(2 * np.pi * 50 * t[:, None] + phase) + rng.normal(0, 0.05, (t.size, 3))
    v = 540 * np.sin(2 * np.pi * 50 * t[:, None] + phase + np.pi / 6) + rng.normal(0, 0.5, (t.size, 3))
    return np.hstack([np.round(i / STEP_I) * STEP_I, np.round(v / STEP_V) * STEP_V])


def frames(data: np.ndarray, *, node: int = 1, fd: bool = True, t0_s: float = 0.0, six: bool = True):
    framer = StreamFramer(node, FS, 0b111111 if six else 0b1, fd, t0_s)
    return framer.frames(data[:, :3] if six else data[:, 0], data[:, 3:] if six else None)


class Kept:
    """The injected classifier: every window's arrays kept, a fixed answer given."""

    def __init__(self) -> None:
        self.windows = []

    def __call__(self, window) -> dict:
        self.windows.append(window)
        return {"label": "periodic", "status": "classified", "probabilities": {"periodic": 1.0}, "period": None,
                "reasons": []}


def ingestion(classify=None, **kw) -> Ingestion:
    return Ingestion(classify or Kept(), Asset.from_preset(get_preset("paper")), model_fs_hz=FS, window_s=1.0,
                     hop_s=0.5, **kw)


def window_samples(result: dict, window) -> np.ndarray:
    """A window's samples as (n, 6) (NaN where the channel set has none)."""
    out = np.full((window.n_samples, 6), np.nan)
    out[:, :window.phases.shape[1]] = window.phases
    if window.voltage_v is not None:
        out[:, 3:] = window.voltage_v
    return out


@lru_cache(maxsize=1)
def netns_problem() -> str | None:
    """Why a private network namespace (``unshare --net``, with ``ip``) cannot be had here, or None."""
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare or ip missing"
    if subprocess.run(["unshare", "--net", "true"], capture_output=True).returncode:
        return "unshare --net is not permitted here"
    return None


def run_epg(*argv: str) -> tuple[int, str, str]:
    """``epg ARGV`` in process: its exit code, stdout and stderr."""
    import io
    from contextlib import redirect_stderr, redirect_stdout

    from epg.cli import main

    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()
