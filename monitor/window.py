"""The one window representation that simulation, the REST service and CAN ingestion all build.

A :class:`Window` is what the meters give over one stretch of time — stator currents, optionally the line
voltages and a speed reading — plus the :class:`sim.asset.Asset` it came from (what a nameplate and a gearbox drawing
say). It checks shapes and types only: whether the data are usable (finite, long enough, unclipped …) is the
quality gate's question (:mod:`monitor.quality`), answered with reasons rather than exceptions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.asset import Asset


@dataclass(frozen=True, eq=False)
class Window:
    """One window: ``current_a`` (n, 3) phases a, b, c or (n,) phase a alone, in A; ``voltage_v`` (n, 3) line
    voltages v_ab, v_bc, v_ca in V, or None; sample rate ``fs_hz``; ``speed_rpm`` an optional measured speed."""

    current_a: np.ndarray
    voltage_v: np.ndarray | None
    fs_hz: float
    asset: Asset
    speed_rpm: float | None = None

    def __post_init__(self) -> None:
        current = _numeric(self.current_a, "current_a")
        if current.ndim == 2 and current.shape[1] == 1:
            current = current[:, 0]
        if not (current.ndim == 1 or (current.ndim == 2 and current.shape[1] == 3)) or current.shape[0] < 2:
            raise ValueError(f"Window.current_a must have shape (n,) or (n, 3) with n >= 2, got {current.shape}")
        object.__setattr__(self, "current_a", current)
        if self.voltage_v is not None:
            voltage = _numeric(self.voltage_v, "voltage_v")
            if voltage.shape != (current.shape[0], 3):
                raise ValueError(f"Window.voltage_v must have shape ({current.shape[0]}, 3) (line voltages "
                                 f"v_ab, v_bc, v_ca, as many samples as current_a), got {voltage.shape}")
            object.__setattr__(self, "voltage_v", voltage)
        if not _positive_finite(self.fs_hz):
            raise ValueError(f"Window.fs_hz must be a positive finite number, got {self.fs_hz!r}")
        object.__setattr__(self, "fs_hz", float(self.fs_hz))
        if not isinstance(self.asset, Asset):
            raise ValueError(f"Window.asset must be a sim.asset.Asset, got {type(self.asset).__name__}")
        if self.speed_rpm is not None and not _positive_finite(self.speed_rpm):
            raise ValueError(f"Window.speed_rpm must be None or a positive finite number, got {self.speed_rpm!r}")

    @property
    def n_samples(self) -> int:
        return self.current_a.shape[0]

    @property
    def duration_s(self) -> float:
        return self.n_samples / self.fs_hz

    @property
    def phases(self) -> np.ndarray:
        """Currents as (n, k): k = 3 phases or 1 (phase a alone)."""
        return self.current_a.reshape(self.n_samples, -1)


def _numeric(x: object, name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"Window.{name} must be a numeric array: {exc}") from None
    return a


def _positive_finite(x: object) -> bool:
    return isinstance(x, int | float | np.number) and not isinstance(x, bool) and math.isfinite(x) and x > 0
