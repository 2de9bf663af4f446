"""Ground-truth regime labels of simulated gear runs: section points, the section-map exponent, the labeller.

The section is the sun mesh phase Z_s θ_s = 2πk (one point per mesh cycle, angle based, so it stays right when
the speed fluctuates). The exponent is decision 11's section-map exponent: by default a tangent vector carried by
the labelling run itself (:mod:`sim.tangent`); or a twin trajectory, each of the two sampled at its own crossing
of the section, separated in the angle-free state (everything but θ_s, scaled by the solver's characteristic
scales), renormalised every return (Benettin). Periodic orbits then read negative, quasi-periodic ≈ 0 and chaos
> 0 per mesh cycle — unlike a flow exponent, which reads 0 on any limit cycle of this autonomous system.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from sim.params import OperatingPoint, ParameterError, Preset
from sim.regimes import (
    MAX_PERIOD,
    MIN_POINTS,
    LyapunovEstimate,
    RegimeResult,
    classify_sequence,
    detect_period,
    impact_state,
    lyapunov_from_log_stretch,
    with_exponent,
)
from sim.simulate import (
    Model,
    SimulationResult,
    SolverOptions,
    build,
    simulate_model,
    state_scales,
)
from sim.tangent import exponent, next_return, record_tangent, section_map_lyapunov_tangent


@dataclass(frozen=True)
class LabelOptions:
    """Run lengths and labeller settings (docs/model.md §6: ≥ 0.5 s + 500 mesh periods discarded, ≥ 2000 points).

    ``tolerance_bc`` is the clustering tolerance in units of b_c (decision 13); ``lyapunov_returns`` = 0 skips
    the exponent (the labeller then decides from the points alone). A record the labeller finds not yet
    stationary (its first and last blocks disagree: "settling" or "drift") is continued from its end state
    and labelled again, up to ``max_extensions`` times (docs/model.md §6: "uncertain → longer run"); slowly
    contracting periodic orbits (exponent ≈ −0.003 per mesh cycle) need that.

    The twin's separation (``perturbation``, in the solver's scaled units: 1e-4 is 1 nm of mesh deflection)
    must stand well above the solver's noise at the dead-zone kinks, which differs between the two
    trajectories' step sequences: measured on a stable period-2 point (ζ 0.15, wear 15 µm, 2000 returns) the
    exponent read +1.53 at (1e-6, rtol 1e-8), +0.40 at (1e-5, 1e-8), −0.0062 … −0.0067 at (1e-5 … 1e-3, rtol
    1e-10); on a chaotic point (20 A) +0.384 … +0.387 for 1e-5 … 1e-3 at rtol 1e-10 — linear, and noise-free
    (``python3 bench/lyapunov_separation.py``, which gives the whole grid).

    ``lyapunov_method`` "tangent" (the default) carries the tangent on the labelling run itself, at the run's
    tolerance, over ``lyapunov_returns`` returns of the record after 5 % more that align it (:mod:`sim.tangent`):
    on the period-2 test point it approaches the orbit's exact Floquet exponent faster than the twins
    (tests/sim/test_tangent.py). "twin" runs the twin trajectories above from the record's last section state
    (``perturbation``, ``lyapunov_rtol``).
    """

    transient_s: float = 0.5
    transient_mesh_periods: int = 500
    section_points: int = 2000
    lyapunov_returns: int = 2000
    perturbation: float = 1e-4
    lyapunov_rtol: float = 1e-10
    tolerance_bc: float = 1e-3
    max_extensions: int = 2
    lyapunov_method: str = "tangent"

    def __post_init__(self) -> None:
        if self.transient_s < 0 or self.transient_mesh_periods < 0:
            raise ParameterError("LabelOptions: transient_s and transient_mesh_periods must be >= 0")
        if not 0 <= self.max_extensions <= 10:
            raise ParameterError(f"LabelOptions.max_extensions = {self.max_extensions} must be in [0, 10]")
        if self.section_points < MIN_POINTS:
            raise ParameterError(f"LabelOptions.section_points = {self.section_points} must be >= {MIN_POINTS}")
        if self.lyapunov_returns != 0 and self.lyapunov_returns < 10:
            raise ParameterError(f"LabelOptions.lyapunov_returns = {self.lyapunov_returns} must be 0 or >= 10")
        if self.lyapunov_method not in LYAPUNOV_METHODS:
            raise ParameterError(f"LabelOptions.lyapunov_method = {self.lyapunov_method!r} must be one of "
                                 f"{', '.join(LYAPUNOV_METHODS)}")
        if not 0 < self.perturbation < 1e-2 or not self.tolerance_bc > 0 or not 1e-13 <= self.lyapunov_rtol <= 1e-4:
            raise ParameterError("LabelOptions: perturbation must be in (0, 0.01), tolerance_bc > 0, "
                                 "lyapunov_rtol in [1e-13, 1e-4]")


#: How the section-map exponent is estimated (see :class:`LabelOptions`).
LYAPUNOV_METHODS = ("tangent", "twin")

#: The smallest half backlash the impact-state test is given (a closed clearance, b = 0, becomes this).
ZERO_GAP_M = 1e-12

#: A record may fall short of the section points asked for by this share before it goes unlabelled.
MIN_SHARE_OF_POINTS = 0.9

#: Block verdicts of the labeller that mean "not yet stationary".
NOT_STATIONARY = ("settling", "drift")

#: Labelling runs integrate more tightly than a plain simulation: at rtol 1e-6 the dead-zone kinks jitter the
#: section points by ~1e-3 b_c — the clustering tolerance — and a clean period-2 fails the recurrence test; at
#: 1e-8 the jitter is ~7e-5 b_c (measured on the ζ = 0.15, wear 15 µm point) for a similar wall time.
LABEL_SOLVER = SolverOptions(rtol=1e-8)


@dataclass(frozen=True)
class LabelledRun:
    result: SimulationResult
    regime: RegimeResult
    observed_planet: int
    extensions: int = 0
    timings_s: dict = field(default_factory=dict)
    #: Simulated time before the labelled record (s): the discarded transient and the records the stationarity
    #: check found not yet stationary. The label holds from here on — a time found, not fixed.
    settled_s: float = 0.0

    def to_dict(self) -> dict:
        return {**self.regime.to_dict(), "observed_planet": self.observed_planet + 1, "extensions": self.extensions,
                "timings_s": self.timings_s}


def _section_scale(model: Model) -> np.ndarray:
    """The solver's characteristic scale per state component; inf for the cyclic sun angle (left out)."""
    scale = state_scales(model)
    scale[model.index.theta_sun] = np.inf
    return scale


def section_map_lyapunov(model: Model, y_section: np.ndarray, n_returns: int, *, perturbation: float = 1e-4,
                         rtol: float = 1e-10, max_step_per_mesh: float = 40.0, seed: int = 0) -> LyapunovEstimate:
    """Largest exponent of the return map, per mesh cycle, from a state on the section (see module docstring)."""
    scale = _section_scale(model)
    keep = np.isfinite(scale)
    rng = np.random.default_rng(seed)
    direction = np.zeros_like(y_section)
    direction[keep] = rng.standard_normal(keep.sum())
    direction /= np.linalg.norm(direction[keep])

    def step(y: np.ndarray) -> np.ndarray:
        return next_return(model, y, rtol=rtol, max_step_per_mesh=max_step_per_mesh)

    a_state = y_section.copy()
    b_state = a_state + perturbation * direction * np.where(keep, scale, 0.0)
    logs = np.empty(n_returns)
    for k in range(n_returns):
        a_state, b_state = step(a_state), step(b_state)
        sep = np.where(keep, (b_state - a_state) / scale, 0.0)
        dist = float(np.linalg.norm(sep))
        floor = 1e-15
        if dist > floor:
            direction = sep / dist
        logs[k] = np.log(max(dist, floor) / perturbation)
        b_state = a_state + perturbation * direction * np.where(keep, scale, 0.0)
        b_state[model.index.theta_sun] = a_state[model.index.theta_sun]
    return lyapunov_from_log_stretch(logs, 1.0, unit="return")


def section_points(result: SimulationResult) -> np.ndarray:
    """Per section point: every planet's δ_sp / b_c and δ̇_sp / (b_c ω_mesh), shape (n, 2N)."""
    m = result.model
    b_c = m.preset.gear.length_scale_m
    w_mesh = m.preset.gear.sun_teeth * float(np.mean(result.speed_sun_rad_s))
    return np.hstack([result.section_deflection_sp_m / b_c, result.section_deflection_rate_sp_m_s / (b_c * w_mesh)])


def k_columns(planet: int, n_planets: int) -> tuple[int, ...]:
    """The columns of :func:`section_points` the 0–1 test reads: every planet's δ_sp, the most loaded ``planet``'s
    first (it gives K when no other column's K is larger), then every planet's rate.

    Why every column: where planets float, the most loaded planet's section carries the chaos only as a small smear
    on a period-2 (K ≈ 0.1 at the paper's baseline, exponent +0.28 per mesh cycle) while the floating planets rattle
    in their clearance with K ≈ 0.97; with no load at all and 40 µm of wear every planet wanders over ~9 b_c of
    clearance and the deflections read K 0.12–0.75 where every rate reads 0.998 (exponent +0.36). A regular orbit
    reads K ≈ 0 on every column, so the largest K cannot make it chaotic (docs/sequence-labeller.md, "The second
    look and the fix")."""
    return (planet, *(i for i in range(n_planets) if i != planet), *range(n_planets, 2 * n_planets))


def column_name(column: int, n_planets: int) -> str:
    """A :func:`section_points` column's name: ``delta_sp3`` is planet 3's δ_sp, ``rate_sp3`` its rate."""
    return f"{'delta' if column < n_planets else 'rate'}_sp{column % n_planets + 1}"


@dataclass(frozen=True)
class Stationarity:
    """The labeller's first-versus-last-block check on a record's section points, at its clustering tolerance.

    ``verdict`` is the block verdict of :func:`sim.regimes.detect_period`: "consistent" (stationary), "settling"
    (periodic only in the last quarter), "drift" (recurrent but moving) or "inconsistent" (the first and last
    quarter span different extents: at 30 A after the default 1 s transient the first spans -0.52 ... 2.38 b_c,
    the last 1.22 ... 1.52 b_c -- a chaotic transient that has not yet died out; intermittent chaos can show it
    too, so the labeller itself does not lengthen such a record). None, like ``stationary``, when the record has
    too few (or non-finite) section points to judge.
    """

    stationary: bool | None
    verdict: str | None
    period: int | None
    n_points: int

    def to_dict(self) -> dict:
        return {"stationary": self.stationary, "block_verdict": self.verdict, "period": self.period,
                "section_points": self.n_points}

    def describe(self) -> str:
        """One line for a person: what the check found and, if the record is not stationary, what to do."""
        if self.stationary is None:
            return (f"stationarity not judged: {self.n_points} section points (the labeller needs {MIN_POINTS} "
                    "finite ones)")
        found = f"period {self.period}" if self.period is not None else "not periodic"
        if self.stationary:
            return f"record stationary: its first and last quarter of {self.n_points} section points agree ({found})"
        what = {"settling": "periodic only in its last quarter: a transient was still dying out",
                "drift": "recurrent, but the orbit moves between its first and last quarter",
                "inconsistent": "its first and last quarter span different extents: a transient still dying out, "
                                "or intermittency"}[self.verdict]
        return (f"record NOT stationary ({what}; {self.n_points} section points): a classifier reads the transient; "
                "lengthen --transient (the labeller discards 0.5 s + 500 mesh periods, and continues a settling or "
                f"drifting record up to {LabelOptions.max_extensions} times)")


def stationarity(result: SimulationResult, tolerance_bc: float = LabelOptions.tolerance_bc) -> Stationarity:
    """Whether a record's section points have reached their attractor, by the check :func:`label_run` makes."""
    pts = section_points(result)
    if len(pts) < MIN_POINTS or not np.all(np.isfinite(pts)):
        return Stationarity(None, None, None, len(pts))
    period, _, verdict = detect_period(pts, tolerance_bc, MAX_PERIOD)
    return Stationarity(verdict == "consistent", verdict, period, len(pts))


def label_run(
    preset: Preset | str = "paper",
    op: OperatingPoint | None = None,
    *,
    options: LabelOptions | None = None,
    solver: SolverOptions | None = None,
    seed: int = 0,
    y0: np.ndarray | None = None,
) -> LabelledRun:
    """Simulate past the transient, record the section, estimate the exponent and label the regime.

    The 0–1 test reads every column of the section points (:func:`k_columns`) and K is the largest
    (:func:`sim.regimes.witness_k`); the most loaded planet's mesh gives the impact state.
    """
    op = OperatingPoint() if op is None else op
    options = LabelOptions() if options is None else options
    solver = LABEL_SOLVER if solver is None else solver
    model = build(preset, op, seed=seed)
    period = model.mesh_period_s
    transient = options.transient_s + options.transient_mesh_periods * period
    # Margin for speed droop: a violent attractor dissipates enough in the gear to slow the motor by ~5 %.
    duration = (options.section_points + 2) * period * 1.15
    transient_first = transient
    start, extensions = y0, 0
    ride = options.lyapunov_returns > 0 and options.lyapunov_method == "tangent"
    t0 = time.perf_counter()
    while True:
        tangent = record_tangent(model, options.lyapunov_returns, from_s=transient, seed=seed) if ride else None
        result = simulate_model(model, duration_s=duration, transient_s=transient, options=solver, y0=start,
                                tangent=tangent)
        if not result.ok:
            raise FloatingPointError(f"run ended early ({result.stats['status']}); no label")
        if result.section_t_s.size < MIN_SHARE_OF_POINTS * options.section_points:
            raise FloatingPointError(f"only {result.section_t_s.size} section points of {options.section_points} "
                                     "(the motor ran far below its steady-state speed); no label")
        pts = section_points(result)[: options.section_points]
        planet = int(np.nanargmax(result.load_share)) if np.any(np.isfinite(result.load_share)) else 0
        columns = k_columns(planet, model.system.n_planets)
        regime = classify_sequence(pts, tol=options.tolerance_bc, observable=columns, seed=seed, estimate_lle=False)
        if regime.block_verdict not in NOT_STATIONARY or extensions == options.max_extensions:
            break
        start, transient = result.states[-1], 0.0  # the record just made is the longer transient
        extensions += 1
    t1 = time.perf_counter()
    if ride and result.section_log_stretch.size == options.lyapunov_returns:
        lle = exponent(result.section_log_stretch)
    elif ride:  # a record with fewer returns than asked (a slowed motor): the tangent continues on its own
        lle = section_map_lyapunov_tangent(model, result.section_states[-1], options.lyapunov_returns,
                                           rtol=solver.rtol, max_step_per_mesh=solver.max_step_per_mesh, seed=seed)
    elif options.lyapunov_returns:
        lle = section_map_lyapunov(result.model, result.section_states[-1], options.lyapunov_returns,
                                   perturbation=options.perturbation, rtol=options.lyapunov_rtol,
                                   max_step_per_mesh=solver.max_step_per_mesh, seed=seed)
    if options.lyapunov_returns:
        regime = with_exponent(regime, lle)
    # A clearance closed by heat (b = 0) has no gap to cross: any separation is then a back contact.
    state = impact_state(result.deflection_sp_m[:, planet], max(result.model.system.b_sp, ZERO_GAP_M))
    timings = {"simulate": t1 - t0, "lyapunov": time.perf_counter() - t1,
               "simulated_s": (extensions + 1) * duration + transient_first}
    return LabelledRun(result, regime.with_impact_state(state), planet, extensions, timings,
                       settled_s=transient_first + extensions * duration)
