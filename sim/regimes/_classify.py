"""Decision rule and the public entry points (sequence, map, flow)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from ._divergence import sequence_exponent
from ._flow import Rhs, Section, section_returns
from ._lyapunov import iterate_map, lyapunov_from_log_stretch
from ._points import (
    correlation_dimension,
    count_invariant_curves,
    default_tol,
    detect_period,
    noise_tolerance,
    spectral_evidence,
    zero_one_test,
)
from ._result import DEFAULT_THRESHOLDS, MIN_POINTS, LyapunovEstimate, RegimeResult, SurrogateCheck, Thresholds


def _as_points(points: np.ndarray) -> np.ndarray:
    """Validate and reshape to (N, d); the reason for rejecting goes into the ValueError."""
    p = np.asarray(points, dtype=float)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2:
        raise ValueError(f"points must have shape (n,) or (n, d), got {p.shape}")
    if len(p) < MIN_POINTS:
        raise ValueError(
            f"too few points: {len(p)} < {MIN_POINTS} (the 0-1 test and block comparison need them)"
        )
    if p.shape[1] == 0:
        raise ValueError("points have zero components")
    bad = ~np.all(np.isfinite(p), axis=1)
    if np.any(bad):
        raise ValueError(f"points contain NaN or inf (first at index {int(np.argmax(bad))})")
    return p


def witness_k(points: np.ndarray, columns: Sequence[int], *, tol: float,
              seed: int = 0) -> tuple[int, float, str | None]:
    """The 0-1 test on each of ``columns``: (the column with the largest K, that K, its flag).

    Why the largest: a regular orbit gives K ~ 0 on every observable, so one column with K ~ 1 is evidence of
    chaos, while one column with K ~ 0 is not evidence of regularity -- the Gottwald-Melbourne test assumes a
    generic observable, and a column can fail to be one.  The gear's case (issue 21, docs/sequence-labeller.md):
    when two of four planets float, the two held in contact by half the load each show a smeared period-2 whose
    smear is the chaos (K 0.06-0.16 over 2000 points), while the floating pair rattles in its clearance with
    K 0.94-0.99 and the state's exponent is +0.25 ... +0.30 per mesh cycle (twins and tangent alike); with no load
    and 40 um of wear the deflections wander over ~9 b_c and read K 0.12-0.75, every rate 0.998.  A column
    whose whole range is within ``tol`` (a planet standing still within the clustering tolerance) has no K
    ("constant_observable") and is the witness only when every column is such.  Ties go to the first column.
    """
    tests = [zero_one_test(points[:, c], tol=tol, seed=seed) for c in columns]
    moving = [j for j, (_, flag) in enumerate(tests) if flag != "constant_observable"] or [0]
    best = max(moving, key=lambda j: tests[j][0])
    return int(columns[best]), *tests[best]


def _decide(
    period: int | None,
    verdict: str,
    k: float,
    dim: float,
    broadband: bool,
    lle: LyapunovEstimate | None,
    th: Thresholds,
    check: SurrogateCheck | None = None,
    from_points: bool = False,
) -> tuple[str, tuple[str, ...]]:
    """The binding project rule; returns (regime, reasons).

    A record that is recurrent but drifting, or periodic only in its last block, has not reached its
    attractor: "uncertain" whatever K says.  Non-periodic blocks of different extent ("inconsistent") are
    only reported -- intermittent chaos shows that at finite N.  When the exponent was to come from the points
    (``from_points``), "chaotic" also needs its surrogate ``check`` to find the sequence deterministic: noise
    has a positive exponent, a broadband spectrum, K ~ 1 and any dimension.
    """
    chaos_ok = not from_points or (check is not None and check.deterministic)
    not_chaos = () if chaos_ok else (
        "no evidence of determinism: the exponent from the points is not below its surrogates'"
        + (f" ({check.exponent:.3g} against {check.surrogate_min:.3g} ... median {check.surrogate_median:.3g})"
           if check is not None else " (none could be estimated)"),
    )
    if period is not None:
        return "periodic", (f"recurrent within tol with n = {period}, first and last blocks agree",)
    if verdict in ("drift", "settling"):
        return "uncertain", (f"block comparison: {verdict}; not stationary, lengthen the transient",)
    reasons = []
    if verdict != "consistent":
        reasons.append(f"block comparison: {verdict}")
    dim_qp = th.dim_qp_min <= dim <= th.dim_qp_max
    if lle is not None and not lle.converged:
        reasons.append(f"exponent not converged (drift {lle.drift:.2f}); points-only rule used")
        lle = None
    if lle is not None:
        if lle.value > th.lle_chaos_min and k > th.k_chaos_min and not chaos_ok:
            return "uncertain", (*reasons, f"LLE {lle.value:.4g}, K {k:.3f}", *not_chaos)
        if lle.value > th.lle_chaos_min and k > th.k_chaos_min:
            return "chaotic", (
                *reasons,
                f"LLE {lle.value:.4g} > {th.lle_chaos_min} and K {k:.3f} > {th.k_chaos_min}",
            )
        if abs(lle.value) < th.lle_qp_max and k < th.k_qp_max and dim_qp:
            return "quasi_periodic", (
                *reasons,
                f"|LLE| {abs(lle.value):.2g} < {th.lle_qp_max}, K {k:.3f}, D2 {dim:.2f}",
            )
        return "uncertain", (*reasons, f"LLE {lle.value:.4g}, K {k:.3f}, D2 {dim:.2f} fit no rule")
    if k > th.k_chaos_min and dim > th.dim_chaos_min and broadband and chaos_ok:
        return "chaotic", (*reasons, f"no exponent; K {k:.3f}, D2 {dim:.2f} > {th.dim_chaos_min}, broadband")
    if k < th.k_qp_max and dim_qp:
        return "quasi_periodic", (*reasons, f"no exponent; K {k:.3f} < {th.k_qp_max}, D2 {dim:.2f}")
    return "uncertain", (*reasons, f"no exponent; K {k:.3f}, D2 {dim:.2f}, broadband {broadband} fit no rule",
                         *not_chaos)


def _check_per_return(lle: LyapunovEstimate) -> None:
    """The decision's thresholds are per iteration or per section return: an exponent per unit time is refused."""
    if lle.unit == "time":
        raise ValueError("lle must be per iteration or per section return (the thresholds are); got per time")


def _with_tolerance_reason(reasons: tuple[str, ...], tol_source: str, tol: float,
                           period: int | None) -> tuple[str, ...]:
    """The reasons, led by where the tolerance came from when the points' noise set it."""
    if tol_source != "noise":
        return reasons
    return (f"tolerance {tol:.3g} from the noise of the points (period {period} plus noise)", *reasons)


def classify_sequence(
    points: np.ndarray,
    *,
    tol: float | None = None,
    observable: int | Sequence[int] = 0,
    lle: LyapunovEstimate | None = None,
    lle_flow: LyapunovEstimate | None = None,
    mean_return_time: float | None = None,
    seed: int = 0,
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
    estimate_lle: bool = True,
) -> RegimeResult:
    """Label section or map samples, shape (n,) or (n, d), in the caller's units.

    tol is the absolute clustering tolerance on ||P_{k+n} - P_k|| (gear: b_c = 10 um).  Without one, 1e-6 *
    max(1, median |P|), and if that finds no period, a tolerance adapted to the points' noise when they read as
    a period-n orbit plus measurement noise (:func:`noise_tolerance`).  ``observable`` is the column -- or the
    columns -- fed to the 0-1 test; with several, K is the largest of theirs (:func:`witness_k`) and that column
    (``k_01_observable``) also feeds the spectrum and the exponent estimate.  Pass an exponent (per return, e.g.
    from a twin trajectory via :func:`lyapunov_from_log_stretch`) as ``lle``; without one (and with
    ``estimate_lle``) it is estimated from that column (:func:`sequence_exponent`: Rosenstein's divergence,
    checked against IAAFT surrogates, which "chaotic" then needs).  ``estimate_lle=False`` keeps the points-only
    rule (K, D2, spectrum).
    """
    p = _as_points(points)
    columns = (observable,) if isinstance(observable, (int, np.integer)) else tuple(observable)
    if not columns or not all(isinstance(c, (int, np.integer)) and 0 <= c < p.shape[1] for c in columns):
        raise ValueError(f"observable index {observable} out of range for {p.shape[1]} components")
    if lle is not None:
        _check_per_return(lle)
    tol_source = "given" if tol is not None else "default"
    tol = default_tol(p) if tol is None else float(tol)
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    period, rec_err, verdict = detect_period(p, tol, thresholds.max_period)
    if period is None and tol_source == "default" and (noisy := noise_tolerance(p, thresholds.max_period)):
        tol, tol_source = noisy[0], "noise"
        period, rec_err, verdict = detect_period(p, tol, thresholds.max_period)
    witness, k, k_flag = witness_k(p, columns, tol=tol, seed=seed)
    phi = p[:, witness]
    lle_source = "given" if lle is not None else None
    from_points = lle is None and estimate_lle
    check = None
    if from_points and period is None and verdict not in ("drift", "settling"):
        lle, check = sequence_exponent(phi, seed=seed, max_drift=thresholds.lle_max_drift)
        lle_source = "points" if lle is not None else None
    line_fraction, incommensurate = spectral_evidence(phi, thresholds.max_period)
    if period is None:
        dim = correlation_dimension(p, tol=tol)
        n_curves = count_invariant_curves(p, thresholds.max_period)
    else:  # a finite set of points
        dim, n_curves = 0.0, None
    regime, reasons = _decide(
        period, verdict, k, dim, line_fraction < thresholds.line_fraction_max, lle, thresholds, check, from_points
    )
    return RegimeResult(
        regime=regime,
        period=period,
        n_points=len(p),
        tol=tol,
        recurrence_error=rec_err,
        block_verdict=verdict,
        k_01=k,
        k_01_flag=k_flag,
        correlation_dimension=dim,
        spectral_line_fraction=line_fraction,
        incommensurate_frequency=incommensurate,
        n_curves=n_curves,
        lle=lle,
        lle_flow=lle_flow,
        mean_return_time=mean_return_time,
        reasons=_with_tolerance_reason(reasons, tol_source, tol, period),
        tol_source=tol_source,
        lle_source=lle_source,
        surrogate_check=check,
        k_01_observable=witness,
    )


def with_exponent(result: RegimeResult, lle: LyapunovEstimate, *,
                  thresholds: Thresholds = DEFAULT_THRESHOLDS) -> RegimeResult:
    """A points-only label (``classify_sequence(..., estimate_lle=False)``, these ``thresholds``) decided again with
    an exponent: the same result as ``classify_sequence(points, ..., lle=lle)``, without computing the points'
    evidence twice. None of it (period, blocks, 0-1 tests, dimension, spectrum) depends on the exponent, and it is
    most of a label's cost: the labeller, which must see the points before it knows the record is stationary
    (``sim.labels.label_run``), otherwise paid the 0-1 tests on every column a second time."""
    if result.lle is not None or result.surrogate_check is not None:
        raise ValueError("with_exponent needs a points-only result (classify_sequence with estimate_lle=False)")
    _check_per_return(lle)
    broadband = result.spectral_line_fraction < thresholds.line_fraction_max
    regime, reasons = _decide(result.period, result.block_verdict, result.k_01, result.correlation_dimension,
                              broadband, lle, thresholds)
    return dataclasses.replace(result, regime=regime, lle=lle, lle_source="given",
                               reasons=_with_tolerance_reason(reasons, result.tol_source, result.tol, result.period))


def classify_map(
    f: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray | float,
    *,
    n_transient: int,
    n_points: int,
    jacobian: Callable[[np.ndarray], np.ndarray] | None = None,
    tol: float | None = None,
    observable: int = 0,
    rel_perturbation: float = 1e-8,
    seed: int = 0,
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
) -> RegimeResult:
    """Label an iterated map x -> f(x) from n_points iterates after n_transient, exponent per iteration.

    The exponent comes from the dynamics: tangent method if ``jacobian(x)`` (d x d) is given, else
    two-trajectory renormalisation with initial separation rel_perturbation * max(1, |x|).
    """
    if n_transient < 0 or n_points < MIN_POINTS:
        raise ValueError(f"need n_transient >= 0 and n_points >= {MIN_POINTS}, got {n_transient}, {n_points}")
    points, logs = iterate_map(
        f,
        x0,
        n_transient=n_transient,
        n_points=n_points,
        jacobian=jacobian,
        rel_perturbation=rel_perturbation,
        seed=seed,
    )
    lle = lyapunov_from_log_stretch(logs, unit="iteration", max_drift=thresholds.lle_max_drift)
    return classify_sequence(
        points, tol=tol, observable=observable, lle=lle, seed=seed, thresholds=thresholds
    )


def classify_flow(
    rhs: Rhs,
    y0: np.ndarray,
    section: Section,
    *,
    t_transient: float,
    n_section_points: int,
    tol: float | None = None,
    observable: int = 0,
    rtol: float = 1e-10,
    atol: float = 1e-12,
    max_return_time: float = 1e3,
    rel_perturbation: float = 1e-8,
    seed: int = 0,
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
) -> RegimeResult:
    """Label an autonomous ODE dy/dt = rhs(t, y) from its crossings of ``section``.

    The decision uses the section-map exponent per return (decision 11); the plain flow exponent per
    unit time is reported as ``lle_flow``.  ``observable`` indexes ``section.components``.  Integration:
    solve_ivp DOP853 with rtol/atol, one solve per return (companions renormalised each return).
    """
    if t_transient < 0 or n_section_points < MIN_POINTS:
        raise ValueError(
            f"need t_transient >= 0 and n_section_points >= {MIN_POINTS},"
            f" got {t_transient}, {n_section_points}"
        )
    ret = section_returns(
        rhs,
        y0,
        section,
        t_transient=t_transient,
        n_returns=n_section_points,
        rtol=rtol,
        atol=atol,
        max_return_time=max_return_time,
        rel_perturbation=rel_perturbation,
        seed=seed,
    )
    lle = lyapunov_from_log_stretch(
        ret.log_stretch_section, unit="return", max_drift=thresholds.lle_max_drift
    )
    lle_flow = lyapunov_from_log_stretch(
        ret.log_stretch_flow, ret.return_times, unit="time", max_drift=thresholds.lle_max_drift
    )
    return classify_sequence(
        ret.points,
        tol=tol,
        observable=observable,
        lle=lle,
        lle_flow=lle_flow,
        mean_return_time=float(ret.return_times.mean()),
        seed=seed,
        thresholds=thresholds,
    )
