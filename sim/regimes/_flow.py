"""Poincare-section sampling of an autonomous ODE with twin-trajectory exponents (solve_ivp, DOP853)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ._lyapunov import renormalise

Rhs = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Section:
    """Poincare section: upward zero crossings (dg/dt > 0) of ``function(y)``.

    ``components`` are the state indices kept as section points (the observable of the labeller is
    chosen among them).  Leave out clock states such as an unbounded forcing phase.
    """

    function: Callable[[np.ndarray], float]
    components: tuple[int, ...]


@dataclass(frozen=True)
class SectionReturns:
    """Reference section points and the per-return log stretches of the two companion trajectories."""

    points: np.ndarray  # (n, len(components)) reference states at its crossings
    return_times: np.ndarray  # (n,) time between consecutive crossings
    log_stretch_section: np.ndarray  # (n,) section-map separations (each trajectory at its own crossing)
    log_stretch_flow: np.ndarray  # (n,) equal-time separations at the reference crossing


class _UpCrossing:
    """Terminal event on g(reference state) crossing zero upwards.

    A restart sits on the section with |g| ~ round-off of either sign, which solve_ivp would report as
    an immediate crossing; within half the first step of the start the event therefore reads +1 (a true
    return cannot fit in half an integrator step).
    """

    terminal = True
    direction = 1.0

    def __init__(self, g: Callable[[np.ndarray], float], n: int, dead_until: float) -> None:
        self._g, self._n, self._dead_until = g, n, dead_until

    def __call__(self, t: float, y: np.ndarray) -> float:
        return 1.0 if t < self._dead_until else float(self._g(y[: self._n]))


def _to_next_crossing(fun: Rhs, t: float, y: np.ndarray, g, n: int, first_step: float | None, opts: dict):
    """Integrate to the next upward crossing; returns (t_cross, state, size of the last full step)."""
    dead = t + 0.5 * first_step if first_step is not None else t
    sol = solve_ivp(
        fun,
        (t, t + opts["max_return_time"]),
        y,
        method="DOP853",
        rtol=opts["rtol"],
        atol=opts["atol"],
        events=_UpCrossing(g, n, dead),
        first_step=first_step,
    )
    if sol.status == -1:
        raise RuntimeError(f"section integration failed at t = {t:.6g}: {sol.message}")
    if sol.t_events[0].size == 0:
        raise ValueError(
            f"no upward section crossing within max_return_time = {opts['max_return_time']:g}"
            f" after t = {t:.6g}"
            " (orbit may have settled on an equilibrium, or the section misses the attractor)"
        )
    steps = np.diff(sol.t)
    h = float(steps[-2]) if steps.size >= 2 else float(steps[-1])
    return float(sol.t_events[0][0]), sol.y_events[0][0].copy(), h


def _onto_section(rhs: Rhs, t: float, z: np.ndarray, g, h: float) -> np.ndarray:
    """Move z along the flow to its own crossing of g = 0 (one Newton step; z is O(d0) from it).

    The linearisation error is O(d0^2), i.e. round-off for d0 ~ 1e-8.
    """
    fz = rhs(t, z)
    gdot = (g(z + h * fz) - g(z - h * fz)) / (2.0 * h)
    return z - (g(z) / gdot) * fz


def section_returns(
    rhs: Rhs,
    y0: np.ndarray,
    section: Section,
    *,
    t_transient: float,
    n_returns: int,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_return_time: float = 1e3,
    rel_perturbation: float = 1e-8,
    seed: int = 0,
) -> SectionReturns:
    """Sample n_returns section crossings after t_transient, with two companions renormalised each return.

    Companion "section" (decision 11): both trajectories are taken at their own crossing and the
    separation is measured between section states, so periodic orbits read negative, tori ~ 0, chaos > 0.
    Companion "flow": classic Benettin equal-time separation at the reference crossing (per unit time;
    periodic orbits of autonomous flows read 0).  All three trajectories are integrated as one system so
    they share the step sequence and their differences are not swamped by independent truncation errors.
    """
    y = np.asarray(y0, dtype=float).ravel().copy()
    n = y.size
    if not section.components or not all(0 <= i < n for i in section.components):
        raise ValueError(f"section components {section.components} must be non-empty indices into {n} states")
    g = section.function
    opts = {"rtol": rtol, "atol": atol, "max_return_time": max_return_time}

    def triple(t: float, Y: np.ndarray) -> np.ndarray:
        return np.concatenate((rhs(t, Y[:n]), rhs(t, Y[n : 2 * n]), rhs(t, Y[2 * n :])))

    t = 0.0
    if t_transient > 0:
        sol = solve_ivp(rhs, (0.0, t_transient), y, method="DOP853", rtol=rtol, atol=atol)
        if sol.status != 0:
            raise RuntimeError(f"transient integration failed: {sol.message}")
        t, y = float(sol.t[-1]), sol.y[:, -1].copy()
    if not np.all(np.isfinite(y)):
        raise ValueError("state became non-finite during the transient")
    t, y, h = _to_next_crossing(rhs, t, y, g, n, None, opts)

    d0 = rel_perturbation * max(1.0, float(np.linalg.norm(y)))
    direction = np.random.default_rng(seed).standard_normal(n)
    direction /= np.linalg.norm(direction)
    _, y_sec, dir_sec = renormalise(y, _onto_section(rhs, t, y + d0 * direction, g, 1e-3 * h), d0, direction)
    y_flow, dir_flow = y + d0 * direction, direction

    points = np.empty((n_returns, len(section.components)))
    return_times = np.empty(n_returns)
    log_sec = np.empty(n_returns)
    log_flow = np.empty(n_returns)
    for k in range(n_returns):
        t_new, Y, h = _to_next_crossing(triple, t, np.concatenate((y, y_flow, y_sec)), g, n, h, opts)
        y, y_flow, y_sec = Y[:n], Y[n : 2 * n], Y[2 * n :]
        log_flow[k], y_flow, dir_flow = renormalise(y, y_flow, d0, dir_flow)
        log_sec[k], y_sec, dir_sec = renormalise(
            y, _onto_section(rhs, t_new, y_sec, g, 1e-3 * h), d0, dir_sec
        )
        points[k] = y[list(section.components)]
        return_times[k] = t_new - t
        t = t_new
    return SectionReturns(points, return_times, log_sec, log_flow)
