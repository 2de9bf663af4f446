"""Is a window plausibly the stator current of an induction motor of the given asset? (issue 6, ``unknown``)

A classifier trained on simulated motor–gear windows has no class for white noise, DC, a square wave or another
supply; this check names what makes a window unlike the asset's motor, from features the classifier also sees
(:mod:`monitor.features`) and the T-circuit:

- ``not_sinusoidal``: the fundamental carries under ``min_fundamental_share`` of the AC power (noise, DC);
- ``harmonic_distortion``: THD above ``max_thd_db`` (a square wave: −6.9 dB up to the 15th harmonic, all odd);
- ``supply_frequency_off``: the fundamental further than ``max_frequency_deviation_hz`` from the nominal supply;
- ``current_out_of_range``: the fundamental's RMS current outside what the asset's circuit draws between no
  load and breakdown at the measured (else rated) voltage, widened by ``current_margin``;
- ``circuit_mismatch`` (voltage measured): the impedance V/I fits the T-circuit at no slip between
  ``min_slip`` and breakdown, or only with a rotor leakage reactance off by more than ``reactance_ratio_range``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from monitor.analysis import SpeedEstimate
from monitor.features import SUPPLY_FEATURES
from monitor.quality import Reason, Verdict
from monitor.window import Window
from sim import motor as mot

PLAUSIBILITY_CODES = ("not_sinusoidal", "harmonic_distortion", "supply_frequency_off", "current_out_of_range",
                      "circuit_mismatch")

#: Where the supply features stand in every feature row (its first columns).
_INDEX = {name: i for i, name in enumerate(SUPPLY_FEATURES)}


@dataclass(frozen=True)
class PlausibilityLimits:
    min_fundamental_share: float = 0.95
    max_thd_db: float = -20.0
    max_frequency_deviation_hz: float = 1.0
    current_margin: float = 0.2
    min_slip: float = -0.01
    reactance_ratio_range: tuple[float, float] = (0.5, 2.0)


DEFAULT_PLAUSIBILITY = PlausibilityLimits()


def plausibility(window: Window, speed: SpeedEstimate, features: np.ndarray,
                 limits: PlausibilityLimits = DEFAULT_PLAUSIBILITY) -> Verdict:
    """The reasons (if any) why ``window`` is unlike a current of ``window.asset``'s motor, from its speed
    estimate and its feature row (:meth:`monitor.features.CurrentFeatures.window_features`: the supply
    features lead it)."""
    x = features
    share, thd_db = x[_INDEX["fundamental_power_share"]], x[_INDEX["thd_db"]]
    deviation, current = x[_INDEX["supply_frequency_deviation_hz"]], x[_INDEX["current_rms_a"]]
    reasons: list[Reason] = []
    if not share >= limits.min_fundamental_share:
        reasons.append(Reason("not_sinusoidal", f"the fundamental carries {share:.1%} of the AC power (a motor "
                                                f"current: >= {limits.min_fundamental_share:.0%})"))
    if not thd_db <= limits.max_thd_db:
        odd = x[_INDEX["odd_harmonic_share"]]
        reasons.append(Reason("harmonic_distortion", f"THD {thd_db:.1f} dB (limit {limits.max_thd_db:g} dB), "
                                                     f"{odd:.0%} of it in odd harmonics"))
    if not abs(deviation) <= limits.max_frequency_deviation_hz:
        reasons.append(Reason("supply_frequency_off", f"fundamental {x[_INDEX['supply_frequency_hz']]:.2f} Hz, the "
                                                      f"asset's supply {window.asset.motor.supply_frequency_hz:g} Hz "
                                                      f"± {limits.max_frequency_deviation_hz:g} Hz"))
    motor = mot.at_frequency(window.asset.motor, round(float(x[_INDEX["supply_frequency_hz"]]), 3))
    voltage = speed.voltage_v
    if voltage > 0 and math.isfinite(voltage):
        s_max = mot.breakdown_slip(motor, voltage)
        lo = mot.circuit(motor, 0.0, voltage).stator_current_a * (1 - limits.current_margin)
        hi = mot.circuit(motor, s_max, voltage).stator_current_a * (1 + limits.current_margin)
        if not lo <= current <= hi:
            reasons.append(Reason("current_out_of_range", f"fundamental current {current:.3g} A RMS, the asset "
                                                          f"draws {lo:.3g} to {hi:.3g} A at {voltage:.0f} V"))
        r_lo, r_hi = limits.reactance_ratio_range
        if speed.source == "power" and not (limits.min_slip <= speed.slip <= s_max
                                            and r_lo <= speed.reactance_ratio <= r_hi):
            reasons.append(Reason("circuit_mismatch", f"V/I fits the asset's T-circuit at slip {speed.slip:.3g} "
                                                      f"(motoring: {limits.min_slip:g} to {s_max:.3g}) with rotor "
                                                      f"reactance x{speed.reactance_ratio:.3g} (allowed {r_lo:g} "
                                                      f"to {r_hi:g})"))
    return Verdict(tuple(reasons))

