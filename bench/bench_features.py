"""Timing of feature extraction for one 1 s window at 10 kHz (issue 6 target: ≤ 2 ms on one core).

Run: .venv/bin/python bench/bench_features.py  (plain printed figures, no assertions). The window is a
simulated one (paper preset, default operating point) through the sensor model at 50 dB SNR, 16-bit ADC.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target says

import numpy as np  # noqa: E402

from monitor.analysis import current_spectrum, estimate_speed, window_rows  # noqa: E402
from monitor.features import CurrentFeatures  # noqa: E402
from monitor.plausibility import plausibility  # noqa: E402
from monitor.quality import assess  # noqa: E402
from monitor.window import Window  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402


def interleaved(cases: dict, repeats: int = 300, before: Callable[[], object] | None = None) -> dict[str, np.ndarray]:
    """Wall times (s) of every case, the cases taking turns (so a drift of the machine's speed hits them all
    alike), after 10 warm-up calls each; ``before``, if given, runs untimed ahead of every timed call (a
    window's analysis, say, to leave the caches as serving finds them)."""
    for fn in cases.values():
        for _ in range(10):
            fn()
    out = {label: np.empty(repeats) for label in cases}
    for i in range(repeats):
        for label, fn in cases.items():
            if before is not None:
                before()
            t0 = time.perf_counter()
            fn()
            out[label][i] = time.perf_counter() - t0
    return out


def main() -> None:
    run = simulate("paper", OperatingPoint(), duration_s=1.2, transient_s=0.5,
                   options=SolverOptions(sample_rate_hz=20000.0))
    asset = Asset.from_preset(run.model.preset)
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0, adc_bits=16)
    sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
    fe = CurrentFeatures()
    cases = {
        "three phases + voltage": Window(sw.current_a, sw.voltage_v, sw.fs_hz, asset),
        "three phases, no voltage": Window(sw.current_a, None, sw.fs_hz, asset),
        "phase a alone": Window(sw.current_a[:, 0], None, sw.fs_hz, asset),
    }
    print(f"window: {sw.current_a.shape[0]} samples at {sw.fs_hz:g} Hz, {fe.get_feature_names_out().size} features")
    w = cases["three phases + voltage"]
    spec = current_spectrum(w, window_rows(w))
    speed = estimate_speed(w, spec)
    values = fe.window_features(w, spec, speed)
    timed = {**{f"features, {label}": (lambda w=w: fe.transform([w])) for label, w in cases.items()},
             "  current_spectrum": lambda: current_spectrum(w, window_rows(w)),
             "  estimate_speed (power)": lambda: estimate_speed(w, spec),
             "  quality gate assess (rows, spectrum given)": lambda: assess(w, spec.rows, spec),
             "  plausibility (speed, features given)": lambda: plausibility(w, speed, values)}
    for label, t in interleaved(timed).items():
        print(f"{label:45s}: median {np.median(t) * 1e3:.3f} ms, best {np.min(t) * 1e3:.3f} ms")


if __name__ == "__main__":
    main()
