"""Advice from meter readings: the regime the model expects at the operating point, the nearest regime boundary
along each knob, and the operating window that keeps the gear periodic at the present temperature and wear.

The readings are what a plant has: the RMS stator current of each phase (an ammeter), the line voltage (a
voltmeter), the gear's temperature rise and an estimated wear. The current is mapped to the model's knob, the
paper's referred rotor current I₂′, through the asset's T-circuit (:func:`sim.motor.knob_current_a`); the regime
comes from the atlas (:mod:`monitor.atlas`, whose module text states the interpolation rule). Along a knob the
class changes, by that rule, halfway between two grid values of different decided class, and at an undecided grid
value next to a decided one (whose class holds up to it): a boundary is given there, to within half a grid spacing
(a whole one next to an undecided value). A reading outside the atlas, or a current the motor cannot carry at that
voltage, is "outside the model's range": no regime, no window, never a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from monitor.atlas import ATLAS_KNOBS, UNDECIDED, Atlas, regime_class
from sim import motor as mot
from sim.asset import Asset
from sim.params import KNOBS, ParameterError

OUTSIDE = "outside the model's range"

#: The class the operating window keeps the gear in.
SAFE_CLASS = "periodic"


@dataclass(frozen=True)
class Readings:
    """Meter readings: stator RMS current per phase (A; one value or three), line-line RMS voltage (V), the gear's
    temperature rise (°C) and the estimated tooth wear (µm). ``current_a`` instead gives the paper's knob I₂′
    directly (``epg advise --current``, as in ``epg simulate``)."""

    voltage_v: float
    temperature_rise_c: float
    wear_um: float
    stator_current_a: tuple[float, ...] = ()
    current_a: float | None = None

    def __post_init__(self) -> None:
        if (self.current_a is None) == (not self.stator_current_a):
            raise ParameterError("advice needs exactly one of the stator current (per phase) or the knob I2'")
        if len(self.stator_current_a) not in (0, 1, 3):
            raise ParameterError(f"stator current: one value or three (per phase), got {len(self.stator_current_a)}")
        for name, value, lo in (("voltage_v", self.voltage_v, 0.0), ("temperature_rise_c", self.temperature_rise_c,
                                                                      -100.0), ("wear_um", self.wear_um, 0.0)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= lo):
                raise ParameterError(f"{name} = {value!r} must be a finite number >= {lo:g}")
        for value in (*self.stator_current_a, *([self.current_a] if self.current_a is not None else [])):
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ParameterError(f"current {value!r} A must be a finite number >= 0")

    @property
    def stator_rms_a(self) -> float | None:
        """The mean of the phases' RMS currents (the T-circuit is per phase of a balanced machine)."""
        return float(np.mean(self.stator_current_a)) if self.stator_current_a else None


@dataclass(frozen=True)
class Advice:
    """The advice for one set of readings; :meth:`to_dict` is what ``epg advise --json`` and the service return."""

    readings: Readings
    knobs: dict[str, float] | None
    status: str  # "ok" | "outside"
    reason: str | None
    expected: dict | None = None
    boundaries: dict = field(default_factory=dict)
    window: dict = field(default_factory=dict)
    atlas: dict = field(default_factory=dict)

    @property
    def regime(self) -> str | None:
        return self.expected["regime"] if self.expected else None

    def to_dict(self) -> dict:
        r = self.readings
        return {"status": self.status, "reason": self.reason,
                "readings": {"stator_current_a": list(r.stator_current_a) or None, "stator_rms_a": r.stator_rms_a,
                             "current_a": r.current_a, "voltage_v": r.voltage_v,
                             "temperature_rise_c": r.temperature_rise_c, "wear_um": r.wear_um},
                "operating_point": self.knobs, "expected": self.expected, "boundaries": self.boundaries,
                "window": self.window, "atlas": self.atlas, "summary": summary(self)}


def advise(atlas: Atlas, asset: Asset, readings: Readings) -> Advice:
    """The advice at ``readings`` for ``asset`` (whose T-circuit maps the stator current to I₂′)."""
    m = asset.motor
    about = {"preset": atlas.meta["preset"], "preset_sha256": atlas.meta["preset_sha256"],
             "ranges": {k: list(atlas.range(k)) for k in ATLAS_KNOBS},
             "rule": "the label of the nearest grid point the labeller decided (in grid spacings; equally near: "
                     "the least stable class); 'boundary' when the grid points around disagree; boundaries halfway "
                     "between grid values of different decided class, or at an undecided one"}
    try:
        knob = readings.current_a if readings.current_a is not None else \
            mot.knob_current_a(m, readings.stator_rms_a, readings.voltage_v)
    except mot.UnreachableError as exc:
        return Advice(readings, None, "outside", f"{OUTSIDE}: {exc}", atlas=about)
    point = {"current": knob, "voltage": readings.voltage_v, "temperature-rise": readings.temperature_rise_c,
             "wear": readings.wear_um}
    knobs = {KNOBS[k][0]: float(v) for k, v in point.items()}
    look = atlas.expected(point)
    if not look.in_range:
        what = "; ".join(f"{k} {point[k]:.4g} {KNOBS[k][1]} outside {lo:g}..{hi:g}" for k, (lo, hi)
                         in look.outside.items())
        return Advice(readings, knobs, "outside", f"{OUTSIDE}: {what}", atlas=about)
    if look.regime == "failed":
        return Advice(readings, knobs, "outside", f"{OUTSIDE}: the simulator has no regime there (its run at the "
                      f"nearest grid point {look.nearest} stalled or failed)", atlas=about)
    boundaries = {k: _boundaries(atlas, point, k) for k in ATLAS_KNOBS}
    window = {"current": _current_window(atlas, point, m), "voltage": _voltage_window(atlas, point)}
    return Advice(readings, knobs, "ok", None, look.to_dict(), boundaries, window, about)


def _axis_labels(atlas: Atlas, point: dict[str, float], knob: str) -> list[str]:
    """The expected class at each grid value of ``knob``, the other knobs at the point's values."""
    return [regime_class(atlas.expected({**point, knob: float(v)}).regime) for v in atlas.axes[knob]]


def _boundaries(atlas: Atlas, point: dict[str, float], knob: str) -> dict:
    """The nearest change of class below and above the point along ``knob`` (:func:`runs`): where it lies, the class
    beyond it and how far the point is from it."""
    spans, x = runs(atlas.axes[knob], _axis_labels(atlas, point, knob)), point[knob]
    changes = [(lo, before, cls) for (_, _, before), (lo, _, cls) in zip(spans, spans[1:], strict=False)]
    below = [c for c in changes if c[0] <= x]
    above = [c for c in changes if c[0] > x]
    return {"below": {"at": below[-1][0], "regime": below[-1][1], "distance": x - below[-1][0]} if below else None,
            "above": {"at": above[0][0], "regime": above[0][2], "distance": above[0][0] - x} if above else None}


def runs(a: np.ndarray, labels: list[str]) -> list[tuple[float, float, str]]:
    """The axis ``a`` cut into runs of one class, (low, high, class), from the classes ``labels`` at its values, by
    the atlas's rule in one dimension: between two values of one class, that class; next to an undecided value, the
    decided neighbour's class up to it; between two decided classes, each up to halfway."""
    pieces = []
    for lo, hi, left, right in zip(a[:-1], a[1:], labels[:-1], labels[1:], strict=True):
        lo, hi = float(lo), float(hi)
        if left == right or UNDECIDED in (left, right):
            pieces.append((lo, hi, right if left == UNDECIDED else left))
        else:
            pieces += [(lo, (lo + hi) / 2, left), ((lo + hi) / 2, hi, right)]
    out: list[tuple[float, float, str]] = []
    for lo, hi, cls in pieces:
        if out and out[-1][2] == cls:
            out[-1] = (out[-1][0], hi, cls)
        else:
            out.append((lo, hi, cls))
    return out


def _periodic_intervals(a: np.ndarray, labels: list[str]) -> list[tuple[float, float]]:
    """The runs of the safe class (:func:`runs`)."""
    return [(lo, hi) for lo, hi, cls in runs(a, labels) if cls == SAFE_CLASS]


def _current_window(atlas: Atlas, point: dict[str, float], m) -> dict:
    """Where along the current the gear stays periodic, at the point's voltage, temperature and wear: in I₂′ and in
    the stator current an ammeter reads at that voltage (None where the motor cannot carry that load there)."""
    runs = _periodic_intervals(atlas.axes["current"], _axis_labels(atlas, point, "current"))

    def stator(i2: float) -> float | None:
        try:
            return round(mot.stator_current_for_knob(m, i2, point["voltage"]), 3)
        except mot.UnreachableError:
            return None

    return {"periodic_current_a": [list(r) for r in runs],
            "periodic_stator_current_a": [[stator(lo), stator(hi)] for lo, hi in runs],
            "at_voltage_v": point["voltage"]}


def _voltage_window(atlas: Atlas, point: dict[str, float]) -> dict:
    runs = _periodic_intervals(atlas.axes["voltage"], _axis_labels(atlas, point, "voltage"))
    return {"periodic_voltage_v": [list(r) for r in runs], "at_current_a": point["current"]}


def summary(advice: Advice) -> str:
    """One paragraph for an operator."""
    if advice.status != "ok":
        return advice.reason or OUTSIDE
    e, w = advice.expected, advice.window["current"]
    k = advice.knobs
    lines = [f"expected regime: {e['regime']}" + (f" (a boundary crosses this cell: {', '.join(e['cell'])})"
                                                 if e["boundary"] else "")
             + f" at I2' {k['current_a']:.2f} A, {k['voltage_v']:g} V, {k['temperature_rise_c']:g} °C, "
               f"{k['wear_um']:g} µm"]
    if w["periodic_current_a"]:
        spans = [f"I2' {lo:g}–{hi:g} A (stator {_a(slo)}–{_a(shi)} A)" for (lo, hi), (slo, shi)
                 in zip(w["periodic_current_a"], w["periodic_stator_current_a"], strict=True)]
        lines.append(f"periodic at {w['at_voltage_v']:g} V for " + ", ".join(spans))
    else:
        lines.append(f"no current keeps the gear periodic at {w['at_voltage_v']:g} V, this temperature and wear")
    for knob, b in advice.boundaries.items():
        near = [f"{side} at {v['at']:g} {KNOBS[knob][1]} ({v['regime']})" for side, v in b.items() if v]
        if near:
            lines.append(f"{knob}: boundary " + ", ".join(near))
    return "; ".join(lines)


def _a(v: float | None) -> str:
    return "?" if v is None else f"{v:.1f}"
