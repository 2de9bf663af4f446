"""Result types, binding thresholds and the impact-state helper of the regime labeller."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

REGIMES = ("periodic", "quasi_periodic", "chaotic", "uncertain")
IMPACT_STATES = ("no_impact", "single_sided", "double_sided")

# Binding project thresholds (decision rule of the labeller); exponents are per section return / iteration.
MAX_PERIOD = 16
LLE_CHAOS_MIN = 0.01
LLE_QP_MAX = 0.003
K_CHAOS_MIN = 0.8
K_QP_MAX = 0.2
DIM_QP_MIN = 0.8
DIM_QP_MAX = 1.3
DIM_CHAOS_MIN = 1.0
LLE_MAX_DRIFT = 0.2
# Share of the sequence's power held by its strongest 5 % of frequency bins above which the spectrum is
# called "discrete" (lines) rather than broadband.  Set from the known answers: the tori of the test
# suite hold > 0.999, its chaotic cases (logistic, Henon, Lorenz, Rossler, Ueda) 0.2-0.45.
LINE_FRACTION_MAX = 0.9
# Fewest points that make the 0-1 test (N/10 lags) and the block comparison meaningful.
MIN_POINTS = 100
# An exponent estimated from the points is evidence of determinism when it is below every IAAFT surrogate's and
# below this share of their median.  Measured (2000 and 4000 points, bench/sequence_known_answers.py): white,
# uniform and AR(1) noise (a = 0.5 ... 0.99) read 0.98-1.02 of their surrogates' median; logistic r = 4 and 3.7,
# Henon and the golden rotation 0-0.14.
SURROGATE_RATIO_MAX = 0.75


@dataclass(frozen=True)
class Thresholds:
    """Decision thresholds; defaults are the binding project values (module constants)."""

    max_period: int = MAX_PERIOD
    lle_chaos_min: float = LLE_CHAOS_MIN
    lle_qp_max: float = LLE_QP_MAX
    k_chaos_min: float = K_CHAOS_MIN
    k_qp_max: float = K_QP_MAX
    dim_qp_min: float = DIM_QP_MIN
    dim_qp_max: float = DIM_QP_MAX
    dim_chaos_min: float = DIM_CHAOS_MIN
    lle_max_drift: float = LLE_MAX_DRIFT
    line_fraction_max: float = LINE_FRACTION_MAX


DEFAULT_THRESHOLDS = Thresholds()


@dataclass(frozen=True)
class LyapunovEstimate:
    """Largest Lyapunov exponent from renormalised separations, with its convergence check.

    ``value`` is the whole-record estimate, ``last_half`` the estimate over the second half of the
    renormalisation intervals; ``drift`` = |last_half - value| / |value|.  ``unit`` says what the
    exponent is per: "iteration", "return" (section return) or "time" (per unit of the ODE's time).
    """

    value: float
    last_half: float
    drift: float
    converged: bool
    n_intervals: int
    unit: str


@dataclass(frozen=True)
class SurrogateCheck:
    """Whether an exponent estimated from the points themselves is evidence of determinism.

    ``exponent`` is the estimate at ``embedding_dim`` (its initial slope fitted over ``fit_steps`` steps);
    ``surrogate_min`` / ``surrogate_median`` the same estimate on ``n_surrogates`` IAAFT surrogates (the
    observable's spectrum and amplitude distribution, nothing else). ``deterministic``: the exponent lies below
    every surrogate's and below ``SURROGATE_RATIO_MAX`` of their median -- neighbours part more slowly than a
    linear stochastic process with the same spectrum would part them.
    """

    exponent: float
    embedding_dim: int
    fit_steps: int
    surrogate_min: float
    surrogate_median: float
    n_surrogates: int
    deterministic: bool


@dataclass(frozen=True)
class RegimeResult:
    """Regime label plus the evidence behind it (all fields JSON-friendly via ``to_dict``).

    ``lle`` is the exponent the decision uses (per iteration for maps, per section return for flows:
    the section-map exponent of decision 11); ``lle_flow`` is the plain flow exponent per unit time.
    ``block_verdict`` compares the first and last quarter of the points: "consistent", "drift"
    (recurrent within tol but the orbit moved), "settling" (periodic only in the last block) or
    "inconsistent" (non-periodic blocks with different extents).  ``tol_source`` says where ``tol`` came
    from ("given", "default" or "noise": adapted to the points' noise); ``lle_source`` where ``lle`` came from
    ("given" by the caller or estimated from the "points", then with its ``surrogate_check``).
    """

    regime: str
    period: int | None
    n_points: int
    tol: float
    recurrence_error: float
    block_verdict: str
    k_01: float
    k_01_flag: str | None
    correlation_dimension: float | None
    spectral_line_fraction: float
    incommensurate_frequency: float | None
    n_curves: int | None
    lle: LyapunovEstimate | None = None
    lle_flow: LyapunovEstimate | None = None
    mean_return_time: float | None = None
    impact_state: str | None = None
    reasons: tuple[str, ...] = field(default_factory=tuple)
    tol_source: str = "given"
    lle_source: str | None = None
    surrogate_check: SurrogateCheck | None = None
    #: The column of the points whose 0-1 test gave ``k_01`` (the largest K of the observables passed).
    k_01_observable: int = 0

    def __post_init__(self) -> None:
        if self.regime not in REGIMES:
            raise ValueError(f"regime must be one of {REGIMES}, got {self.regime!r}")
        if self.impact_state is not None and self.impact_state not in IMPACT_STATES:
            raise ValueError(
                f"impact_state must be one of {IMPACT_STATES} or None, got {self.impact_state!r}"
            )

    def with_impact_state(self, state: str) -> RegimeResult:
        """Copy with the gear's impact state filled in (see :func:`impact_state`)."""
        return dataclasses.replace(self, impact_state=state)

    def to_dict(self) -> dict:
        """Plain dict for ``json.dumps``; non-finite floats become None (strict JSON has no NaN/inf)."""
        return _json_safe(dataclasses.asdict(self))


def _json_safe(value):
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def impact_state(deflection: np.ndarray, backlash: float) -> str:
    """Contact regime of a mesh from its deflection time series x(t) and half backlash b (same units).

    Contact needs x > b; |x| <= b is tooth separation and x < -b back-side contact, hence:
    "double_sided" if x < -b ever occurs, else "single_sided" if |x| <= b occurs, else "no_impact".
    """
    x = np.asarray(deflection, dtype=float).ravel()
    if x.size == 0:
        raise ValueError("impact_state: empty deflection series")
    if not np.all(np.isfinite(x)):
        raise ValueError("impact_state: deflection contains NaN or inf")
    if not (math.isfinite(backlash) and backlash > 0.0):
        raise ValueError(f"impact_state: half backlash must be finite and > 0, got {backlash!r}")
    if np.any(x < -backlash):
        return "double_sided"
    if np.any(x <= backlash):
        return "single_sided"
    return "no_impact"
