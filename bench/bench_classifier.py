"""Timing of features + prediction for one 1 s window at 10 kHz (issue 6 target: ≤ 3 ms on one core).

Run: .venv/bin/python bench/bench_classifier.py MODEL.skops  (plain printed figures, no assertions). The windows
are simulated ones (paper preset, wear 15 µm; damping 0.05: chaotic, the stages timed on it; damping 0.16:
period 2, which adds the period classifier) through the sensor model at 50 dB SNR, 16-bit ADC; the model any
trained one (``epg train``). This machine's speed drifts by up to 3x within minutes
(shared host): a reference, scipy's rfft of the window's three phases, is timed interleaved with each case and
every figure is also given in units of it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core, as the target says

import numpy as np  # noqa: E402
import scipy.fft  # noqa: E402

from monitor.analysis import current_spectrum, estimate_speed, window_rows  # noqa: E402
from monitor.classifier import classifier_step, classify_window, feature_step, load_model  # noqa: E402
from monitor.features import CurrentFeatures  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402
from monitor.plausibility import plausibility  # noqa: E402
from monitor.quality import assess  # noqa: E402
from monitor.window import Window  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_features import interleaved  # noqa: E402  (the same timing loop as the feature bench)


def _window(damping_ratio: float) -> Window:
    run = simulate("paper", OperatingPoint(damping_ratio=damping_ratio, wear_um=15.0), duration_s=1.2,
                   transient_s=0.5, options=SolverOptions(sample_rate_hz=20000.0))
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0, adc_bits=16)
    sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
    return Window(sw.current_a, sw.voltage_v, sw.fs_hz, Asset.from_preset(run.model.preset))


def main(model_path: Path) -> None:
    model = load_model(model_path)
    w, periodic = _window(0.05), _window(0.16)
    features = feature_step(model)
    row = features.transform([w])
    head = classifier_step(model)
    x = np.ascontiguousarray(w.phases.T)
    spec = current_spectrum(w, window_rows(w))
    speed = estimate_speed(w, spec)
    values = features.analyse(w).features
    cases = {
        "reference: rfft of 3 x 10000 samples": lambda: scipy.fft.rfft(x),
        "  current spectrum": lambda: current_spectrum(w, window_rows(w)),
        "  quality gate (spectrum given)": lambda: assess(w, spec.rows, spec),
        "  speed estimate": lambda: estimate_speed(w, spec),
        "  current features (spectrum, speed given)": lambda: CurrentFeatures().window_features(w, spec, speed),
        "  plausibility (all given)": lambda: plausibility(w, speed, values),
        "features (gate, plausibility, features)": lambda: features.transform([w]),
        "prediction on the feature row": lambda: head.predict_proba(row),
        "features + prediction (Pipeline.predict_proba)": lambda: model.predict_proba([w]),
        "classify_window (+ period, reasons)": lambda: classify_window(model, w),
        "classify_window, the period-2 window": lambda: classify_window(model, periodic),
    }
    print(f"window: {w.n_samples} samples at {w.fs_hz:g} Hz, {row.shape[1]} features; model {model_path}; "
          f"labels {classify_window(model, w).label}, {classify_window(model, periodic).label} "
          f"(period {classify_window(model, periodic).period})")
    times = interleaved(cases)
    ref = np.median(times["reference: rfft of 3 x 10000 samples"])
    for label, t in times.items():
        print(f"{label:48s}: median {np.median(t) * 1e3:.3f} ms, best {np.min(t) * 1e3:.3f} ms "
              f"({np.median(t) / ref:.1f} x the reference)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_MODEL)
