"""Findings: what is worth telling about an asset, from fixed rules over its recent state, at ISO 13374-style
advisory levels (normal < watch < warning < alarm).

The state (:class:`State`) is what the store holds: the last classified windows' regimes and statuses, the advice
at the latest meter readings (:mod:`monitor.advice`) and the wear prognosis (:mod:`monitor.prognosis`). Each rule
gives one *condition* per kind; a finding is written when a kind's condition differs from the one its last finding
stated (so a persisting condition is told once, and its clearing is told as a ``normal`` finding of its kind):

==================  ==========================================================================  ================
kind                rule                                                                        severity
==================  ==========================================================================  ================
regime_change       the last :data:`SETTLE_WINDOWS` classified windows agree on a regime other   to chaotic: warning;
                    than the one the last regime_change finding stated (the first settled       quasi-periodic:
                    regime is stated only if it is not periodic)                                watch; periodic:
                                                                                                normal
disagreement        those windows agree on a class other than the atlas's expected class at     watch; chaotic where
                    the latest readings (the atlas's cell not on a boundary, inside its range,  periodic expected:
                    a class the labeller decided there)                                         warning
outside_envelope    the latest advice is outside the model's range, or the latest window was    watch
                    judged implausible (features or operating estimates beyond the training
                    set's); or each of the last :data:`SETTLE_WINDOWS` windows checked against  watch; warning
                    the model card's feature ranges has features beyond the training set's      when each has
                    0.5–99.5 % range (:mod:`monitor.feature_ranges`; a card without ranges:     SEVERAL_FEATURES
                    never)                                                                      or more
prognosis           hours to the wear threshold at the recorded duty under the horizon           alarm: threshold
                    (:data:`HORIZON_H`, settable): the central estimate → warning; only the      reached; warning;
                    early end of the band → watch                                               watch
==================  ==========================================================================  ================
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime

from monitor.advice import Advice
from monitor.atlas import regime_class
from monitor.feature_ranges import PERCENTILES
from monitor.prognosis import Prognosis

SEVERITIES = ("normal", "watch", "warning", "alarm")
KINDS = ("regime_change", "disagreement", "outside_envelope", "prognosis")
#: Classified windows that must agree before a regime counts as settled.
SETTLE_WINDOWS = 3
#: Features beyond the training set's range, in each of the settled windows, that make a warning of it.
SEVERAL_FEATURES = 3
#: The prognosis horizon (h) by default (the service's EPG_PROGNOSIS_HORIZON_H).
HORIZON_H = 1000.0

#: The atlas's classes a window can disagree with ("uncertain": the labeller did not decide there).
DECIDED = ("periodic", "quasi_periodic", "chaotic")

_CLASS = {"periodic": "periodic", "quasi-periodic": "quasi_periodic", "quasi_periodic": "quasi_periodic",
          "chaotic": "chaotic"}


@dataclass(frozen=True)
class Window:
    """A classified window as the findings see it: its status and regime (the classifier's words), and its features
    beyond the training set's range (name → [value, low, high]; None: not checked)."""

    time: datetime
    status: str
    regime: str
    outside_training_range: dict | None = None


@dataclass(frozen=True)
class State:
    """What the rules look at, at ``time``."""

    time: datetime
    windows: Sequence[Window] = ()
    advice: Advice | None = None
    prognosis: Prognosis | None = None
    horizon_h: float = HORIZON_H


@dataclass(frozen=True)
class Finding:
    """One finding: when, what, how severe, the evidence and what to do. ``key`` is the condition it states (the
    rule's verdict, without the figures that move from window to window)."""

    time: datetime
    kind: str
    severity: str
    key: str
    evidence: dict = field(default_factory=dict)
    recommendation: str = ""

    def to_row(self) -> dict:
        return {"time": self.time, "kind": self.kind, "severity": self.severity,
                "evidence": {**self.evidence, "condition": self.key}, "recommendation": self.recommendation}


def settled(windows: Sequence[Window]) -> str | None:
    """The regime class the last :data:`SETTLE_WINDOWS` classified windows agree on, else None."""
    last = [w for w in windows if w.status == "classified"][-SETTLE_WINDOWS:]
    classes = {_CLASS.get(w.regime) for w in last}
    return classes.pop() if len(last) == SETTLE_WINDOWS and len(classes) == 1 and None not in classes else None


def _reduce_load(advice: Advice | None) -> str:
    """The advice's way back into the periodic window along the current, in the ammeter's current."""
    if advice is None or advice.status != "ok":
        return ""
    runs = advice.window["current"]["periodic_stator_current_a"]
    spans = [f"{lo:.1f}–{hi:.1f} A" for lo, hi in runs if lo is not None and hi is not None]
    return f"; the model keeps the gear periodic at stator currents {', '.join(spans)}" if spans else \
        "; the model has no periodic window along the current at this temperature and wear"


def beyond_training(windows: Sequence[Window], t: datetime) -> Finding | None:
    """The outside_envelope finding of features beyond the training set's range: each of the last
    :data:`SETTLE_WINDOWS` checked windows has a feature beyond it (watch), :data:`SEVERAL_FEATURES` or more
    (warning); the evidence names the latest window's, with their values and ranges. None otherwise."""
    checked = [w for w in windows if w.outside_training_range is not None][-SETTLE_WINDOWS:]
    if len(checked) < SETTLE_WINDOWS or not all(w.outside_training_range for w in checked):
        return None
    several = all(len(w.outside_training_range) >= SEVERAL_FEATURES for w in checked)
    latest = checked[-1].outside_training_range
    return Finding(t, "outside_envelope", "warning" if several else "watch", "features",
                   {"features": {k: {"value": v, "range": [lo, hi]} for k, (v, lo, hi) in latest.items()},
                    "percentiles": list(PERCENTILES), "windows": SETTLE_WINDOWS},
                   f"the windows' {', '.join(latest)} lie beyond the training set's {PERCENTILES[0]:g}–"
                   f"{PERCENTILES[1]:g} % range: the classifier's label is an extrapolation there; check the asset's "
                   "data and the meters, and if they are right, train the model with this operating region")


def conditions(state: State) -> dict[str, Finding | None]:
    """Each kind's present condition: a ``normal`` one when the rule does not fire, None when the state cannot tell
    (no settled regime yet, no expected regime, no running hours): the last finding's condition then stands."""
    t, advice = state.time, state.advice
    clear = {k: Finding(t, k, "normal", "clear") for k in KINDS}
    regime = settled(state.windows)
    expected = regime_class(advice.regime) if advice is not None and advice.status == "ok" and advice.regime else None
    judged = regime is not None and expected in DECIDED and not advice.expected["boundary"]
    p = state.prognosis
    out: dict[str, Finding | None] = {"regime_change": None, "disagreement": clear["disagreement"] if judged else None,
                                      "outside_envelope": clear["outside_envelope"],
                                      "prognosis": clear["prognosis"] if p and p.hours_to_threshold else None}
    if regime is not None:
        severity = {"chaotic": "warning", "quasi_periodic": "watch"}.get(regime, "normal")
        out["regime_change"] = Finding(t, "regime_change", severity, regime, {"regime": regime,
                                       "windows": SETTLE_WINDOWS},
                                       f"the gear runs {regime.replace('_', '-')}" + _reduce_load(advice)
                                       if regime != "periodic" else "none: the gear runs periodic")
    if judged and regime != expected:
        severity = "warning" if regime == "chaotic" and expected == "periodic" else "watch"
        out["disagreement"] = Finding(
            t, "disagreement", severity, f"{regime}/{expected}",
            {"observed": regime, "expected": expected, "operating_point": advice.knobs},
            "check the temperature and wear inputs; if they are right, inspect the gear: the spectra show a "
            "behaviour the model does not expect there (a fault it does not hold)")
    implausible = next((w for w in reversed(state.windows) if w.status != "abstained"), None)
    if advice is not None and advice.status != "ok":
        out["outside_envelope"] = Finding(t, "outside_envelope", "watch", "advice", {"reason": advice.reason},
                                          "the model's advice does not cover this operating point: treat its "
                                          "regime as unknown there")
    elif implausible is not None and implausible.status == "implausible":
        out["outside_envelope"] = Finding(t, "outside_envelope", "watch", "window", {"window": implausible.time},
                                          "the window lies beyond the classifier's training set: its regime is "
                                          "not classified; check the asset's data and the meters")
    features = beyond_training(state.windows, t)
    if features is not None and (out["outside_envelope"].severity == "normal" or features.severity == "warning"):
        out["outside_envelope"] = features
    if p is not None and p.hours_to_threshold is not None:
        ev = {"hours_to_threshold": p.hours_to_threshold, "band_hours": p.band_hours, "depth_um": p.depth_um,
              "threshold_um": p.threshold_um, "horizon_h": state.horizon_h}
        if p.hours_to_threshold <= 0:
            out["prognosis"] = Finding(t, "prognosis", "alarm", "reached", ev,
                                       f"the wear has reached {p.threshold_um:g} µm: replace the gear")
        elif p.hours_to_threshold < state.horizon_h:
            out["prognosis"] = Finding(t, "prognosis", "warning", "central", ev,
                                       f"schedule an inspection within {p.band_hours[0]:.0f} hours (the early end "
                                       f"of the band; central estimate {p.hours_to_threshold:.0f} h)")
        elif p.band_hours[0] < state.horizon_h:
            out["prognosis"] = Finding(t, "prognosis", "watch", "band", ev,
                                       f"plan an inspection: the wear may reach {p.threshold_um:g} µm within "
                                       f"{p.band_hours[0]:.0f} hours at the high end of k_w's range")
    return out


def new_findings(state: State, last: dict[str, tuple[str, str]]) -> list[Finding]:
    """The findings to write: each kind whose condition differs from ``last`` (kind → (severity, condition) of its
    last finding); a kind never told before is told only when it is not normal."""
    out = []
    for kind, f in conditions(state).items():
        before = last.get(kind)
        if f is None:
            continue
        if (before is None and f.severity != "normal") or (before is not None and before != (f.severity, f.key)):
            out.append(f)
    return out


def at_least(severity: str, floor: str) -> bool:
    return SEVERITIES.index(severity) >= SEVERITIES.index(floor)
