"""The generic Dormand–Prince integrator against known solutions and scipy."""

import numpy as np
import pytest
from numba import njit
from scipy.integrate import solve_ivp

from sim.integrate import make_dopri5, solve


@njit(cache=True)
def _oscillator(t, y, p, dydt):
    # y'' = -w^2 y; exact solution y = cos(w t) from y(0) = 1, y'(0) = 0.
    dydt[0] = y[1]
    dydt[1] = -p[0] * p[0] * y[0]


@njit(cache=True)
def _phase(y, p):
    # Phase angle / 2π of the oscillator, monotone: events at y = (1, 0) each period.
    return np.arctan2(-y[1] / p[0], y[0]) / (2 * np.pi)


_integrate = make_dopri5(_oscillator, _phase)
W = np.array([2 * np.pi])


def _run(**kw):
    kw.setdefault("rtol", np.full(2, 1e-9))
    kw.setdefault("atol", np.full(2, 1e-12))
    return solve(_integrate, np.array([1.0, 0.0]), 0.0, kw.pop("t1", 3.0), W, **kw)


def test_adaptive_solution_matches_exact_and_samples_on_grid():
    tr = _run(h_max=0.1, sample_dt=0.01)
    assert tr.ok
    assert tr.t_s.size == 301
    assert np.allclose(tr.t_s, np.arange(301) * 0.01)
    err = np.max(np.abs(tr.y[:, 0] - np.cos(W[0] * tr.t_s)))
    assert err < 1e-7
    assert tr.n_accepted > 0 and tr.n_rhs == 6 * (tr.n_accepted + tr.n_rejected) + 1


@pytest.mark.parametrize("which", ["step", "dense"])
def test_order_of_accuracy_fixed_step(which):
    """Global error of the step is O(h^5); the dense output adds an O(h^5) local (O(h^4)-bounded) term."""
    errs = []
    hs = [0.04, 0.02, 0.01]
    for h in hs:
        dt = h if which == "step" else h * 0.37
        tr = _run(h_max=h, fixed_step=h, sample_dt=dt, t1=2.0)
        errs.append(np.max(np.abs(tr.y[:, 0] - np.cos(W[0] * tr.t_s))))
    slopes = np.diff(np.log(errs)) / np.diff(np.log(hs))
    if which == "step":
        assert np.all((slopes > 4.6) & (slopes < 5.6)), slopes
    else:
        assert np.all(slopes > 3.8), slopes


def test_matches_scipy_dop853_and_tolerance_proportionality():
    ref = solve_ivp(lambda t, y: [y[1], -W[0] ** 2 * y[0]], (0, 3), [1.0, 0.0], method="DOP853",
                    rtol=1e-13, atol=1e-14, dense_output=True)
    errs = []
    for rtol in (1e-6, 1e-7):
        tr = _run(rtol=np.full(2, rtol), atol=np.full(2, rtol * 1e-3), h_max=1.0, sample_dt=0.005)
        errs.append(np.max(np.abs(tr.y[:, 0] - ref.sol(tr.t_s)[0])))
        assert errs[-1] < 100 * rtol
    assert 3 < errs[0] / errs[1] < 30


def test_section_events_located_on_the_period():
    tr = _run(h_max=0.05, sample_dt=0.1, section_capacity=10, t1=3.2)
    # The phase crosses integers at t = 1, 2, 3 (t = 0 is the start, not a crossing).
    assert tr.n_section_events == 3
    assert np.allclose(tr.section_t_s, [1.0, 2.0, 3.0], atol=1e-9)
    assert np.allclose(tr.section_y[:, 0], 1.0, atol=1e-8)


def test_section_buffer_overflow_counts_events_but_stores_capacity():
    tr = _run(h_max=0.05, sample_dt=0.1, section_capacity=2, t1=3.2)
    assert tr.n_section_events == 3 and tr.section_t_s.size == 2


def test_chunked_run_equals_single_run_and_can_stop_early():
    a = _run(h_max=0.05, sample_dt=0.01)
    b = _run(h_max=0.05, sample_dt=0.01, chunk=0.37)
    assert np.allclose(a.y, b.y, atol=1e-8)
    stops = []
    c = _run(h_max=0.05, sample_dt=0.01, chunk=1.0, on_chunk=lambda t, y: stops.append(t) or t < 1.5)
    assert len(stops) == 2 and c.t_end_s == pytest.approx(2.0)
    assert c.t_s[-1] <= 2.0 and np.all(np.isfinite(c.y))


def test_bad_interval_rejected():
    with pytest.raises(ValueError, match="t1 must exceed t0"):
        solve(_integrate, np.array([1.0, 0.0]), 1.0, 1.0, W, rtol=np.ones(2), atol=np.ones(2),
              h_max=0.1, sample_dt=0.1)
