"""Known answers of ``classify_sequence`` on data alone (issue 21): a tolerance adapted to the noise of the points,
and an exponent estimated from the points, checked against IAAFT surrogates, when the caller passes none."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.regimes import classify_sequence, lyapunov_from_log_stretch, noise_tolerance, witness_k
from sim.regimes._divergence import iaaft

N = 2000
GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0
# Periodic windows of the logistic map x -> r x (1 - x): the cascade r = 3.2, 3.5, 3.56 (periods 2, 4, 8;
# Strogatz, Nonlinear Dynamics and Chaos, 2nd ed. 2015, sec. 10.2) and the period-3 window from r = 1 + sqrt 8
# = 3.8284 (Strogatz sec. 10.4).
WINDOWS = [(3.2, 2), (3.5, 4), (3.56, 8), (3.83, 3)]


def logistic(r: float, n: int = N, x: float = 0.3, transient: int = 2000) -> np.ndarray:
    out = np.empty(n)
    for i in range(transient + n):
        x = r * x * (1.0 - x)
        if i >= transient:
            out[i - transient] = x
    return out


def henon(n: int = N) -> np.ndarray:
    """Henon map a = 1.4, b = 0.3, points (x, y) after 1000 iterations."""
    x, y = 0.1, 0.1
    out = np.empty((n, 2))
    for i in range(1000 + n):
        x, y = 1.0 - 1.4 * x * x + y, 0.3 * x
        if i >= 1000:
            out[i - 1000] = x, y
    return out


def ar1(a: float, n: int = N, seed: int = 3) -> np.ndarray:
    """x_k = a x_{k-1} + e_k, Gaussian e_k: coloured noise, correlation time -1 / ln a samples."""
    e = np.random.default_rng(seed).standard_normal(n + 500)
    x = np.zeros_like(e)
    for i in range(1, e.size):
        x[i] = a * x[i - 1] + e[i]
    return x[500:]


def with_noise(clean: np.ndarray, level: float, seed: int = 1) -> np.ndarray:
    """Gaussian noise of standard deviation ``level`` times the attractor's size (peak to peak)."""
    return clean + level * np.ptp(clean) * np.random.default_rng(seed).standard_normal(clean.shape)


@pytest.mark.parametrize("level", [0.0, 1e-6, 1e-5, 1e-4, 1e-3])
@pytest.mark.parametrize("r, n", WINDOWS, ids=[f"r={r}" for r, _ in WINDOWS])
def test_periodic_orbit_with_noise_reads_periodic_with_its_n(r: float, n: int, level: float) -> None:
    res = classify_sequence(with_noise(logistic(r), level))
    assert res.regime == "periodic"
    assert res.period == n
    assert res.tol_source == ("default" if level == 0.0 else "noise")
    if level:
        assert res.tol < 0.1 * np.ptp(logistic(r))  # a tolerance of the noise, not of the orbit


@pytest.mark.slow
@pytest.mark.parametrize("level", [3e-3, 1e-2, 3e-2, 1e-1])
def test_noise_never_makes_clusters_quasi_periodic(level: float) -> None:
    # The period-8 orbit's closest points are 1.7 % of its size apart: from noise 3e-3 on, the clusters are no
    # longer told apart, and the label is "uncertain" -- never a torus (D2 ~ 1 and K ~ 0 of noisy clusters once
    # read quasi-periodic; the exponent from the points, ~0.3, now forbids that).
    res = classify_sequence(with_noise(logistic(3.56), level))
    assert res.regime == "uncertain"


def test_small_torus_is_not_noise() -> None:
    # Three circles of radius 0.01 visited in turn are as small as noise around three points; their residuals
    # rotate from visit to visit (correlated), so no noise tolerance is taken and the torus reads quasi-periodic.
    k = np.arange(N)
    centres = 2.0 * np.c_[np.cos(2 * np.pi * k / 3), np.sin(2 * np.pi * k / 3)]
    points = centres + 0.01 * np.c_[np.cos(2 * np.pi * GOLDEN * k), np.sin(2 * np.pi * GOLDEN * k)]
    assert noise_tolerance(points, 16) is None
    res = classify_sequence(points)
    assert res.regime == "quasi_periodic"
    assert res.n_curves == 3


def test_a_noisy_fixed_point_is_not_given_a_noise_tolerance() -> None:
    # One cluster with noise cannot be told from the noise alone: no tolerance is adapted to it.
    noisy = 0.6 + 1e-4 * np.random.default_rng(2).standard_normal(N)
    assert noise_tolerance(noisy[:, None], 16) is None


@pytest.mark.parametrize(
    "points, exponent",
    [
        # r = 4: conjugate to the tent map, lambda = ln 2 (Ott, Chaos in Dynamical Systems, 2nd ed. 2002, 2.3)
        (logistic(4.0), np.log(2.0)),
        # Henon a = 1.4, b = 0.3: lambda_1 = 0.41922 (Sprott, Chaos and Time-Series Analysis, 2003, app. A),
        # from (x, y) and from x alone (the delay embedding recovers y)
        (henon(), 0.41922),
        (henon()[:, 0], 0.41922),
    ],
    ids=["logistic-r4", "henon-xy", "henon-x"],
)
def test_chaotic_maps_read_chaotic_from_points_alone(points: np.ndarray, exponent: float) -> None:
    res = classify_sequence(points)
    assert res.regime == "chaotic"
    assert res.lle_source == "points"
    assert res.lle.converged
    assert res.lle.value == pytest.approx(exponent, rel=0.05)
    check = res.surrogate_check
    assert check.deterministic and check.n_surrogates == 19
    assert check.exponent < 0.3 * check.surrogate_min  # far below the surrogates, not at the edge


def test_golden_rotation_reads_quasi_periodic_from_points_alone() -> None:
    angle = 2 * np.pi * GOLDEN * np.arange(N)
    res = classify_sequence(np.c_[np.cos(angle), np.sin(angle)])
    assert res.regime == "quasi_periodic"
    assert abs(res.lle.value) < 1e-3
    assert res.lle_source == "points"


@pytest.mark.slow
@pytest.mark.parametrize(
    "points",
    [
        np.random.default_rng(4).standard_normal(N),
        np.random.default_rng(5).standard_normal((N, 2)),
        np.random.default_rng(6).uniform(size=N),
        ar1(0.5),
        ar1(0.9),
        ar1(0.99),
    ],
    ids=["white", "white-2d", "uniform", "ar1-0.5", "ar1-0.9", "ar1-0.99"],
)
def test_noise_reads_uncertain(points: np.ndarray) -> None:
    # Noise has a positive exponent, K ~ 1, a broadband spectrum and, in 2-D, D2 ~ 2 (the points-only rule
    # called 2-D white noise chaotic); its exponent is its surrogates', so there is no evidence of determinism.
    res = classify_sequence(points)
    assert res.regime == "uncertain"
    check = res.surrogate_check
    assert not check.deterministic
    assert check.exponent > 0.5 * check.surrogate_median
    assert any("no evidence of determinism" in r for r in res.reasons)
    assert classify_sequence(points, estimate_lle=False).regime in ("chaotic", "uncertain")


def test_a_given_tolerance_and_exponent_bypass_both() -> None:
    # The gear's path: its tolerance (b_c) and its own exponent; nothing is adapted or estimated.
    points = with_noise(logistic(3.5), 1e-4)
    res = classify_sequence(points, tol=1e-9, lle=lyapunov_from_log_stretch(np.full(100, 0.3)))
    assert (res.tol_source, res.lle_source, res.surrogate_check) == ("given", "given", None)
    assert res.tol == 1e-9 and res.period is None
    blob = json.loads(json.dumps(classify_sequence(henon()).to_dict(), allow_nan=False))
    assert blob["surrogate_check"]["deterministic"] is True and blob["lle_source"] == "points"


def test_iaaft_keeps_the_values_and_the_spectrum() -> None:
    phi = ar1(0.9)
    s = iaaft(phi, np.random.default_rng(0))
    assert np.array_equal(np.sort(s), np.sort(phi))
    assert not np.array_equal(s, phi)
    a, b = np.abs(np.fft.rfft(phi))[1:], np.abs(np.fft.rfft(s))[1:]
    assert np.linalg.norm(a - b) / np.linalg.norm(a) < 0.1


def smeared_period_two(smear: float, n: int = N) -> np.ndarray:
    """Points (n, 2): a period-2 orbit smeared by ``smear`` times a chaotic logistic (r = 4) sequence, and that
    sequence itself -- one state seen through a column that carries its chaos only as a small modulation (the
    gear's loaded planet beside a floating one) and through a generic column."""
    x = logistic(4.0, n)
    return np.column_stack([np.where(np.arange(n) % 2 == 0, 1.0, -1.0) + smear * x, x])


LN2 = lyapunov_from_log_stretch(np.full(N, np.log(2.0)), unit="iteration")


def test_chaos_seen_only_as_a_smear_on_one_column_is_found_on_another() -> None:
    pts = smeared_period_two(0.05)
    alone = classify_sequence(pts, observable=0, lle=LN2)
    assert alone.regime == "uncertain" and alone.k_01 < 0.2  # the 0-1 test's blind spot: K 0.02
    both = classify_sequence(pts, observable=(0, 1), lle=LN2)
    assert both.regime == "chaotic" and both.k_01 > 0.99 and both.k_01_observable == 1
    assert classify_sequence(pts, observable=(1, 0), lle=LN2).to_dict() == both.to_dict()


def test_a_regular_orbit_stays_regular_on_every_column() -> None:
    k = np.arange(N)
    torus = np.column_stack([np.cos(2 * np.pi * GOLDEN * k), np.sin(2 * np.pi * GOLDEN * k),
                             np.cos(2 * np.pi * GOLDEN * k) ** 3])
    flat = lyapunov_from_log_stretch(np.zeros(N), unit="iteration")
    res = classify_sequence(torus, observable=(0, 1, 2), lle=flat)
    assert res.regime == "quasi_periodic" and res.k_01 < 0.2


def test_a_column_standing_still_is_not_the_witness() -> None:
    pts = np.column_stack([np.full(N, 0.5), smeared_period_two(0.05)[:, 0]])
    column, k, flag = witness_k(pts, (0, 1), tol=1e-6)
    assert column == 1 and flag is None and k < 0.2
    assert witness_k(np.zeros((N, 2)), (1, 0), tol=1e-6) == (1, 0.0, "constant_observable")


@pytest.mark.parametrize("observable", [(), (0, 2), (-1,), 2])
def test_observables_out_of_range(observable) -> None:
    with pytest.raises(ValueError, match="observable"):
        classify_sequence(np.zeros((200, 2)), observable=observable)
