"""Synthetic motor currents with known content: the paper motor's T-circuit plus amplitude modulation."""

from __future__ import annotations

import math

import numpy as np

from sim import motor as mot
from sim.presets import get_preset

PAPER = get_preset("paper")
PHASE_SHIFTS = np.array([0.0, -2 * np.pi / 3, 2 * np.pi / 3])


def motor_signals(*, slip: float = 0.036, f0_hz: float = 50.0, voltage_v: float = 380.0,
                  am: dict[float, float] | None = None, t0_s: float = 0.0, duration_s: float = 1.0,
                  fs_hz: float = 10000.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Three-phase current (n, 3) and line voltages (n, 3) of the paper motor at ``slip`` (its T-circuit),
    amplitude-modulated at r × f_mesh with index m for each {r: m} in ``am``; the mesh frequency is returned.
    ``t0_s`` starts the same stationary signal later (another supply phase at the window's start)."""
    m = mot.at_frequency(PAPER.motor, f0_hz)
    point = mot.circuit(m, slip, voltage_v)
    fm = PAPER.gear.sun_teeth * (1 - slip) * f0_hz / m.pole_pairs
    t = np.arange(int(round(duration_s * fs_hz)))[:, None] / fs_hz + t0_s
    envelope = np.ones_like(t)
    for k, (r, index) in enumerate((am or {}).items()):
        envelope = envelope + index * np.cos(2 * np.pi * r * fm * t + 0.7 * k)
    theta = 2 * np.pi * f0_hz * t + PHASE_SHIFTS
    current = math.sqrt(2) * point.stator_current_a * envelope * np.cos(theta + np.angle(point.stator_current))
    phase_v = math.sqrt(2 / 3) * voltage_v * np.cos(theta)
    return current, phase_v - np.roll(phase_v, -1, axis=1), fm
