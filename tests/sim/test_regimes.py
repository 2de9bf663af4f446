"""Known-answer tests of the regime labeller (sim.regimes)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.regimes import (
    RegimeResult,
    Section,
    classify_flow,
    classify_map,
    classify_sequence,
    impact_state,
    lyapunov_from_log_stretch,
    with_exponent,
    zero_one_test,
)

GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


def logistic(r: float):
    return lambda x: r * x * (1.0 - x)


def logistic_jacobian(r: float):
    return lambda x: np.array([[r * (1.0 - 2.0 * x[0])]])


def henon(x: np.ndarray) -> np.ndarray:
    return np.array([1.0 - 1.4 * x[0] ** 2 + x[1], 0.3 * x[0]])


def henon_jacobian(x: np.ndarray) -> np.ndarray:
    return np.array([[-2.8 * x[0], 1.0], [0.3, 0.0]])


def orbit(f, x0, n_transient: int, n_points: int) -> np.ndarray:
    x = np.atleast_1d(np.asarray(x0, dtype=float))
    for _ in range(n_transient):
        x = f(x)
    out = np.empty((n_points, x.size))
    for i in range(n_points):
        x = f(x)
        out[i] = x
    return out


def lorenz(t: float, y: np.ndarray) -> np.ndarray:
    return np.array([10.0 * (y[1] - y[0]), y[0] * (28.0 - y[2]) - y[1], y[0] * y[1] - 8.0 / 3.0 * y[2]])


def rossler(t: float, y: np.ndarray) -> np.ndarray:
    return np.array([-y[1] - y[2], y[0] + 0.2 * y[1], 0.2 + y[2] * (y[0] - 5.7)])


def ueda(k: float, b: float):
    """x'' + k x' + x^3 = B cos(theta), theta' = 1, made autonomous with a clock (u, w) = (cos, sin theta).

    The clock is a unit-frequency limit cycle that attracts radially (rate 2 per unit time): a bare
    phase state would grow without bound (eating precision at the section), and a neutral harmonic clock
    would add a spurious zero section exponent.
    """

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        x, v, u, w = y
        a = 1.0 - u * u - w * w
        return np.array([v, -k * v - x**3 + b * u, -w + u * a, u + w * a])

    return rhs


STROBOSCOPIC = Section(lambda y: y[3], (0, 1))  # sin(theta) crossing upwards: theta = 0 mod 2 pi


# --- maps -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("r, n", [(3.2, 2), (3.5, 4), (3.56, 8)])
def test_logistic_period_doubling_cascade(r: float, n: int) -> None:
    # Period-doubling thresholds r_1 = 3, r_2 = 1 + sqrt(6) = 3.449, r_3 = 3.5441, r_inf = 3.5699
    # (Feigenbaum 1978; Strogatz, Nonlinear Dynamics and Chaos, 2nd ed. 2015, sec. 10.2).
    res = classify_map(logistic(r), 0.3, n_transient=2000, n_points=2000, jacobian=logistic_jacobian(r))
    assert res.regime == "periodic"
    assert res.period == n
    assert res.lle.value < -0.05  # a stable cycle contracts
    assert res.block_verdict == "consistent"
    assert abs(res.k_01) < 0.1


def test_logistic_fully_chaotic_exponent_is_ln2() -> None:
    # r = 4: conjugate to the tent map, lambda = ln 2 exactly
    # (Ott, Chaos in Dynamical Systems, 2nd ed. 2002, sec. 2.3).
    res = classify_map(logistic(4.0), 0.3, n_transient=1000, n_points=4000, jacobian=logistic_jacobian(4.0))
    assert res.regime == "chaotic"
    assert res.period is None
    assert res.lle.converged
    assert res.lle.value == pytest.approx(np.log(2.0), rel=0.02)
    assert res.k_01 > 0.95


def test_logistic_two_trajectory_matches_tangent_method() -> None:
    tangent = classify_map(
        logistic(4.0), 0.3, n_transient=1000, n_points=4000, jacobian=logistic_jacobian(4.0)
    )
    twin = classify_map(logistic(4.0), 0.3, n_transient=1000, n_points=4000)
    assert twin.regime == "chaotic"
    assert twin.lle.value == pytest.approx(np.log(2.0), rel=0.02)
    assert twin.lle.value == pytest.approx(tangent.lle.value, rel=1e-3)


@pytest.mark.parametrize("jacobian", [henon_jacobian, None], ids=["tangent", "two-trajectory"])
def test_henon_chaotic(jacobian) -> None:
    # a = 1.4, b = 0.3: lambda_1 = 0.41922 per iteration (Sprott, Chaos and Time-Series Analysis, 2003,
    # app. A); correlation dimension 1.21 (Grassberger & Procaccia, Physica D 9, 189, 1983).
    res = classify_map(henon, [0.1, 0.1], n_transient=1000, n_points=4000, jacobian=jacobian)
    assert res.regime == "chaotic"
    assert res.lle.value == pytest.approx(0.41922, rel=0.05)
    assert res.k_01 > 0.95
    assert res.correlation_dimension == pytest.approx(1.21, abs=0.1)
    assert res.spectral_line_fraction < 0.6


def test_henon_points_only_rule() -> None:
    # Without an exponent the rule needs K > 0.8, D2 > 1 and a broadband spectrum; Henon has all three.
    res = classify_sequence(orbit(henon, [0.1, 0.1], 1000, 4000), estimate_lle=False)
    assert res.regime == "chaotic"
    assert res.lle is None
    assert res.correlation_dimension > 1.1
    assert res.spectral_line_fraction < 0.6


def test_points_only_one_dimensional_chaos_is_uncertain() -> None:
    # Binding rule: without an exponent chaos also needs D2 > 1, which a 1-D map cannot show
    # (logistic r = 4: D2 = 1, GP estimate ~0.85 from the arcsine density).  The labeller must not guess.
    # (With the exponent estimated from the points it reads chaotic: tests/sim/test_sequence_labeller.py.)
    res = classify_sequence(orbit(logistic(4.0), 0.3, 1000, 4000), estimate_lle=False)
    assert res.k_01 > 0.95
    assert res.correlation_dimension < 1.0
    assert res.regime == "uncertain"


def test_fixed_point_guards_the_01_test() -> None:
    # r = 2.5: stable fixed point x* = 1 - 1/r = 0.6, multiplier 2 - r = -0.5 so lambda = ln 0.5.
    res = classify_map(logistic(2.5), 0.3, n_transient=1000, n_points=500, jacobian=logistic_jacobian(2.5))
    assert res.regime == "periodic"
    assert res.period == 1
    assert res.k_01 == 0.0
    assert res.k_01_flag == "constant_observable"
    assert res.lle.value == pytest.approx(np.log(0.5), rel=1e-6)
    k, flag = zero_one_test(np.full(1000, 0.6))
    assert (k, flag) == (0.0, "constant_observable")


def test_golden_mean_circle_map_is_quasi_periodic() -> None:
    # Sine circle map theta -> theta + Omega - K/(2 pi) sin(2 pi theta) with K = 0.5 < 1 is a circle
    # diffeomorphism; at Omega = golden mean its rotation number is irrational (Arnold 1965; Ott 2002,
    # sec. 6.2), so the orbit fills an invariant circle: lambda = 0, K ~ 0, D2 = 1.  Embedded in the plane.
    def circle_map(x: np.ndarray) -> np.ndarray:
        theta = np.arctan2(x[1], x[0]) / (2 * np.pi)
        theta = theta + GOLDEN - 0.5 / (2 * np.pi) * np.sin(2 * np.pi * theta)
        return np.array([np.cos(2 * np.pi * theta), np.sin(2 * np.pi * theta)])

    res = classify_map(circle_map, [1.0, 0.0], n_transient=1000, n_points=4000)
    assert res.regime == "quasi_periodic"
    assert abs(res.lle.value) < 1e-3
    assert abs(res.k_01) < 0.05
    assert res.correlation_dimension == pytest.approx(1.0, abs=0.1)
    assert res.n_curves == 1
    assert res.incommensurate_frequency is not None
    assert res.spectral_line_fraction > 0.99


def test_triple_quasi_periodic_points() -> None:
    # Three small invariant circles visited in turn (a torus of a period-3 orbit after a Neimark-Sacker
    # bifurcation): points-only rule, three curves found in cyclic order.
    k = np.arange(3000)
    centres = 2.0 * np.c_[np.cos(2 * np.pi * k / 3), np.sin(2 * np.pi * k / 3)]
    angle = 2 * np.pi * GOLDEN * k
    points = centres + 0.3 * np.c_[np.cos(angle), np.sin(angle)]
    res = classify_sequence(points)
    assert res.regime == "quasi_periodic"
    assert res.period is None
    assert res.n_curves == 3
    assert res.correlation_dimension == pytest.approx(1.0, abs=0.15)
    assert abs(res.k_01) < 0.2


@pytest.mark.parametrize("noise_over_tol", [1e-4, 0.1])
def test_noisy_period_four_stays_periodic(noise_over_tol: float) -> None:
    # Period-4 logistic cycle (r = 3.5) measured with Gaussian noise of sigma = noise_over_tol * tol,
    # tol given by the caller (as b_c for the gear).
    tol = 1e-3
    clean = orbit(logistic(3.5), 0.3, 2000, 4000)
    noisy = clean + noise_over_tol * tol * np.random.default_rng(1).standard_normal(clean.shape)
    res = classify_sequence(noisy, tol=tol)
    assert res.regime == "periodic"
    assert res.period == 4
    assert res.recurrence_error < tol


def test_slow_drift_is_not_periodic() -> None:
    # A period-2 pattern that drifts by tol/1000 per step passes the step-to-step recurrence test,
    # but the first and last blocks are 3 tol apart: the drift guard must refuse "periodic".
    tol = 1e-3
    k = np.arange(4000)
    points = np.where(k % 2 == 0, 0.5, 0.8) + k * tol / 1000
    res = classify_sequence(points, tol=tol)
    assert res.block_verdict == "drift"
    assert res.period is None
    assert res.regime == "uncertain"


def test_chaotic_transient_then_cycle_is_not_periodic() -> None:
    # A long chaotic transient ending on a period-4 cycle: only the last block is periodic.
    points = np.concatenate((orbit(logistic(4.0), 0.3, 100, 1500), orbit(logistic(3.5), 0.3, 2000, 2500)))
    res = classify_sequence(points, tol=1e-6)
    assert res.block_verdict == "settling"
    assert res.regime == "uncertain"


def test_external_exponent_drives_the_rule() -> None:
    # The gear feeds its own section points plus its own twin-trajectory exponent.
    points = orbit(henon, [0.1, 0.1], 1000, 2000)
    positive = lyapunov_from_log_stretch(np.full(2000, 0.42), unit="return")
    assert classify_sequence(points, lle=positive).regime == "chaotic"
    zero = lyapunov_from_log_stretch(np.full(2000, 0.0), unit="return")
    assert classify_sequence(points, lle=zero).regime == "uncertain"  # K ~ 1 contradicts lambda = 0


def _circle_points(n: int) -> np.ndarray:
    theta = np.mod(0.1 + GOLDEN * np.arange(n), 1.0)
    return np.c_[np.cos(2 * np.pi * theta), np.sin(2 * np.pi * theta)]


@pytest.mark.parametrize("case", ["henon", "circle", "period_4_noisy", "drift"])
@pytest.mark.parametrize("lle_value", [0.42, 0.0, -0.05])
def test_with_exponent_is_classify_sequence_with_that_exponent(case: str, lle_value: float) -> None:
    # The labeller decides once from the points (is the record stationary?) and again with the exponent; the
    # second decision reuses the first's evidence and must be the full classification's, field for field.
    rng = np.random.default_rng(3)
    if case == "henon":
        points, tol = orbit(henon, [0.1, 0.1], 1000, 2000), None
    elif case == "circle":
        points, tol = _circle_points(2000), None
    elif case == "period_4_noisy":
        cycle = np.array([[0.0, 1.0], [1.0, 0.0], [0.0, -1.0], [-1.0, 0.0]])
        points, tol = np.tile(cycle, (500, 1)) + 1e-4 * rng.standard_normal((2000, 2)), None
    else:
        points, tol = np.c_[np.linspace(0.0, 1.0, 2000), np.zeros(2000)], 1e-3
    lle = lyapunov_from_log_stretch(np.full(2000, lle_value) + 1e-3 * rng.standard_normal(2000), unit="return")
    full = classify_sequence(points, tol=tol, observable=[0, 1], lle=lle)
    again = with_exponent(classify_sequence(points, tol=tol, observable=[0, 1], estimate_lle=False), lle)
    assert again.to_dict() == full.to_dict()


def test_with_exponent_refuses_a_result_that_has_one() -> None:
    points = orbit(henon, [0.1, 0.1], 1000, 2000)
    lle = lyapunov_from_log_stretch(np.full(2000, 0.42), unit="return")
    with pytest.raises(ValueError, match="points-only"):
        with_exponent(classify_sequence(points, lle=lle), lle)
    with pytest.raises(ValueError, match="per time"):
        with_exponent(classify_sequence(points, estimate_lle=False),
                      lyapunov_from_log_stretch(np.full(100, 0.4), 0.5, unit="time"))


def test_lyapunov_bookkeeping() -> None:
    logs = np.r_[np.full(500, 1.0), np.full(500, 2.0)]
    est = lyapunov_from_log_stretch(logs, 0.5, unit="time")
    assert est.value == pytest.approx(3.0)  # 1500 / (1000 * 0.5)
    assert est.last_half == pytest.approx(4.0)
    assert est.drift == pytest.approx(1.0 / 3.0)
    assert not est.converged
    steady = lyapunov_from_log_stretch(np.full(100, -0.2))
    assert steady.converged and steady.value == pytest.approx(-0.2) and steady.unit == "return"


# --- flows ----------------------------------------------------------------------------------------


def test_lorenz_flow_exponent() -> None:
    # sigma = 10, rho = 28, beta = 8/3: lambda_1 = 0.9056 per unit time (Sprott 2003, app. A).
    # Section z = rho - 1 = 27 crossed upwards, points (x, y).
    res = classify_flow(
        lorenz,
        [1.0, 1.0, 20.0],
        Section(lambda y: y[2] - 27.0, (0, 1)),
        t_transient=50.0,
        n_section_points=500,
    )
    assert res.regime == "chaotic"
    assert res.lle_flow.value == pytest.approx(0.9056, rel=0.03)
    assert res.lle_flow.unit == "time" and res.lle.unit == "return"
    # Section-map exponent per return = flow exponent x mean return time for a chaotic flow.
    assert res.lle.value / res.mean_return_time == pytest.approx(res.lle_flow.value, rel=0.03)
    assert res.k_01 > 0.9


@pytest.mark.slow
def test_rossler_flow_exponent() -> None:
    # a = b = 0.2, c = 5.7: lambda_1 = 0.0714 per unit time (Sprott 2003, app. A).  Section x = 0
    # upwards (once per loop, at y < 0); points (y, z).  ~3000 time units for a 10 % answer.
    res = classify_flow(
        rossler, [1.0, 1.0, 0.0], Section(lambda y: y[0], (1, 2)), t_transient=200.0, n_section_points=500
    )
    assert res.regime == "chaotic"
    assert res.lle_flow.value == pytest.approx(0.0714, rel=0.10)
    assert res.lle.value > 0.3  # ~0.42 per return: lambda_1 x mean return time ~5.9
    assert res.k_01 > 0.9


def test_ueda_chaotic() -> None:
    # k = 0.05, B = 7.5: Ueda's "Japanese attractor" (Ueda, in New Approaches to Nonlinear Problems in
    # Dynamics, SIAM 1980; Thompson & Stewart, Nonlinear Dynamics and Chaos, 2002, ch. 1).
    res = classify_flow(
        ueda(0.05, 7.5),
        [1.0, 0.0, 1.0, 0.0],
        STROBOSCOPIC,
        t_transient=100 * np.pi,
        n_section_points=200,
        rtol=1e-9,
        atol=1e-11,
    )
    assert res.regime == "chaotic"
    assert res.mean_return_time == pytest.approx(2 * np.pi, rel=1e-6)
    assert res.lle.value > 0.3
    assert res.k_01 > 0.9
    assert res.correlation_dimension > 1.2


def test_ueda_periodic() -> None:
    # k = 0.05, B = 2.0: harmonic (period-1) response from (x, x') = (1, 0) -- checked here, no source
    # gives this exact point.  For a 1-dof forced oscillator the section map contracts areas by
    # exp(-2 pi k) per period, so both exponents of a focus-type cycle equal -pi k = -0.157 per return.
    res = classify_flow(
        ueda(0.05, 2.0),
        [1.0, 0.0, 1.0, 0.0],
        STROBOSCOPIC,
        t_transient=200 * np.pi,
        n_section_points=300,
        rtol=1e-9,
        atol=1e-11,
    )
    assert res.regime == "periodic"
    assert res.period == 1
    assert res.lle.value == pytest.approx(-np.pi * 0.05, rel=0.15)
    assert abs(res.lle_flow.value) < 0.005  # the plain flow exponent of a cycle reads ~0
    assert res.k_01_flag == "constant_observable"


def test_two_frequency_torus_flow() -> None:
    # Two uncoupled Stuart-Landau oscillators z' = (1 + i w) z - (1 + i c)|z|^2 z: attracting torus
    # r1 = r2 = 1 with phase speeds w - c = 1 and golden ratio; section Im z1 = 0 upwards samples z2,
    # rotated by 2 pi x golden per return -> quasi-periodic, section exponent 0 (transverse directions
    # contract at rate 2).
    c = 0.5

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        out = []
        for x, v, w in ((y[0], y[1], 1.0 + c), (y[2], y[3], 1.0 + GOLDEN + c)):
            r2 = x * x + v * v
            out += [x - w * v - (x - c * v) * r2, v + w * x - (v + c * x) * r2]
        return np.array(out)

    res = classify_flow(
        rhs, [0.5, 0.0, 0.3, 0.2], Section(lambda y: y[1], (2, 3)), t_transient=50.0, n_section_points=300
    )
    assert res.regime == "quasi_periodic"
    assert abs(res.lle.value) < 0.003
    assert abs(res.k_01) < 0.1
    assert res.correlation_dimension == pytest.approx(1.0, abs=0.15)
    assert res.mean_return_time == pytest.approx(2 * np.pi, rel=1e-3)


# --- result, impact state, errors ---------------------------------------------------------------


def test_result_is_json_ready() -> None:
    res = classify_map(logistic(3.5), 0.3, n_transient=1000, n_points=500, jacobian=logistic_jacobian(3.5))
    res = res.with_impact_state(impact_state(np.array([0.3, 0.5, 2.0]), 1.0))
    blob = json.loads(json.dumps(res.to_dict(), allow_nan=False))
    assert blob["regime"] == "periodic" and blob["period"] == 4
    assert blob["impact_state"] == "single_sided"
    assert blob["lle"]["unit"] == "iteration" and blob["lle"]["converged"] is True
    assert isinstance(res, RegimeResult)
    with pytest.raises(ValueError, match="impact_state"):
        res.with_impact_state("bouncing")


def test_impact_state() -> None:
    b = 5e-6  # half backlash [m]
    assert impact_state(np.array([6e-6, 9e-6, 7e-6]), b) == "no_impact"
    assert impact_state(np.array([6e-6, 5e-6, 1e-6]), b) == "single_sided"
    assert impact_state(np.array([6e-6, 0.0, -6e-6]), b) == "double_sided"
    with pytest.raises(ValueError, match="NaN"):
        impact_state(np.array([1.0, np.nan]), b)
    with pytest.raises(ValueError, match="backlash"):
        impact_state(np.array([1.0]), 0.0)
    with pytest.raises(ValueError, match="empty"):
        impact_state(np.array([]), b)


@pytest.mark.parametrize(
    "points, match",
    [
        (np.array([]), "too few points"),
        (np.linspace(0, 1, 50), "too few points"),
        (np.r_[np.linspace(0, 1, 200), np.nan], "NaN or inf"),
        (np.zeros((200, 2, 2)), "shape"),
    ],
)
def test_sequence_input_errors(points: np.ndarray, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        classify_sequence(points)


def test_other_input_errors() -> None:
    with pytest.raises(ValueError, match="tol must be > 0"):
        classify_sequence(np.linspace(0, 1, 200), tol=0.0)
    with pytest.raises(ValueError, match="observable"):
        classify_sequence(np.zeros((200, 2)), observable=2)
    with pytest.raises(ValueError, match="diverged"), np.errstate(over="ignore"):
        classify_map(lambda x: x * x + 10.0, 1.0, n_transient=100, n_points=200)
    with pytest.raises(ValueError, match="n_points"):
        classify_map(logistic(4.0), 0.3, n_transient=10, n_points=10)
    with pytest.raises(ValueError, match="no upward section crossing"):
        classify_flow(
            lorenz,
            [1.0, 1.0, 20.0],
            Section(lambda y: y[2] - 100.0, (0, 1)),
            t_transient=1.0,
            n_section_points=100,
            max_return_time=5.0,
        )
    with pytest.raises(ValueError, match="at least 2"):
        lyapunov_from_log_stretch(np.array([0.1]))
    with pytest.raises(ValueError, match="per time"):
        classify_sequence(np.linspace(0, 1, 200), lle=lyapunov_from_log_stretch(np.ones(10), unit="time"))
    with pytest.raises(ValueError, match="0-1 test needs"):
        zero_one_test(np.ones(5))
    with pytest.raises(ValueError, match="section components"):
        classify_flow(
            lorenz,
            [1.0, 1.0, 20.0],
            Section(lambda y: y[2] - 27.0, (0, 3)),
            t_transient=0.0,
            n_section_points=100,
        )
