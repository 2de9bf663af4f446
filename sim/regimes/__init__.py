"""Regime labeller: periodic (period n <= 16), quasi-periodic, chaotic or uncertain.

Pure numerics, not tied to the gear.  Methods: period-n by recurrence clustering with a drift guard;
largest Lyapunov exponent by the tangent method or Benettin two-trajectory renormalisation (for flows the
section-map exponent of decision 11 plus the plain flow exponent), or for points alone Rosenstein's divergence
checked against IAAFT surrogates; the Gottwald-Melbourne 0-1 test (correlation method, 2009);
Grassberger-Procaccia correlation dimension and spectral lines for tori.
"""

from ._classify import classify_flow, classify_map, classify_sequence, with_exponent, witness_k
from ._divergence import sequence_exponent
from ._flow import Section, SectionReturns, section_returns
from ._lyapunov import lyapunov_from_log_stretch
from ._points import (
    correlation_dimension,
    count_invariant_curves,
    detect_period,
    noise_tolerance,
    spectral_evidence,
    zero_one_test,
)
from ._result import (
    DEFAULT_THRESHOLDS,
    DIM_CHAOS_MIN,
    DIM_QP_MAX,
    DIM_QP_MIN,
    IMPACT_STATES,
    K_CHAOS_MIN,
    K_QP_MAX,
    LINE_FRACTION_MAX,
    LLE_CHAOS_MIN,
    LLE_MAX_DRIFT,
    LLE_QP_MAX,
    MAX_PERIOD,
    MIN_POINTS,
    REGIMES,
    SURROGATE_RATIO_MAX,
    LyapunovEstimate,
    RegimeResult,
    SurrogateCheck,
    Thresholds,
    impact_state,
)

__all__ = [
    "DEFAULT_THRESHOLDS",
    "DIM_CHAOS_MIN",
    "DIM_QP_MAX",
    "DIM_QP_MIN",
    "IMPACT_STATES",
    "K_CHAOS_MIN",
    "K_QP_MAX",
    "LINE_FRACTION_MAX",
    "LLE_CHAOS_MIN",
    "LLE_MAX_DRIFT",
    "LLE_QP_MAX",
    "MAX_PERIOD",
    "MIN_POINTS",
    "REGIMES",
    "SURROGATE_RATIO_MAX",
    "LyapunovEstimate",
    "RegimeResult",
    "Section",
    "SectionReturns",
    "SurrogateCheck",
    "Thresholds",
    "classify_flow",
    "classify_map",
    "classify_sequence",
    "correlation_dimension",
    "count_invariant_curves",
    "detect_period",
    "impact_state",
    "lyapunov_from_log_stretch",
    "noise_tolerance",
    "section_returns",
    "sequence_exponent",
    "spectral_evidence",
    "with_exponent",
    "witness_k",
    "zero_one_test",
]
