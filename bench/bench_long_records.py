"""Serving cost per second of signal (issue 23): ``classify_window`` of one record of T s (1, 4, 16, 64 s) against
today's way of covering T s, T windows of 1 s each classified, in one run.

Run: python3 bench/bench_long_records.py [MODEL.skops]  (the shipped model by default; plain printed figures, no
assertions). The record is simulated (paper preset, its defaults: periodic) through the sensor model at 50 dB,
16-bit ADC, three phases and the line voltages, 10 kHz. The cases take turns (bench_features.interleaved), so a
drift of this shared machine's speed hits them alike; the reference is the 1 s window's classification, timed in
the same run (the record of 1 s), and every figure is given per second of signal and as a ratio to it and to the
16 windows of 1 s (the same 16 s of signal as today's serving would cover it).
The run starts 3 s after the motor's start.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from monitor.classifier import classify_window, load_model  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402
from monitor.window import Window  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_features import interleaved  # noqa: E402

RECORDS_S = (1, 4, 16, 64)


def main(model_path: Path) -> None:
    model = load_model(model_path)
    t0 = time.perf_counter()
    run = simulate("paper", OperatingPoint(), duration_s=max(RECORDS_S) + 0.5, transient_s=3.0,
                   options=SolverOptions(sample_rate_hz=20000.0))
    sensor = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0, adc_bits=16, window_s=float(max(RECORDS_S)))
    sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
    asset = Asset.from_preset(run.model.preset)
    print(f"simulated {max(RECORDS_S)} s in {time.perf_counter() - t0:.1f} s; 10 kHz, three phases + voltage, 50 dB")
    fs = int(sw.fs_hz)

    def record(t_s: int) -> Window:
        return Window(sw.current_a[: t_s * fs], sw.voltage_v[: t_s * fs], sw.fs_hz, asset)

    ones = [Window(sw.current_a[k * fs: (k + 1) * fs], sw.voltage_v[k * fs: (k + 1) * fs], sw.fs_hz, asset)
            for k in range(16)]
    records = {t: record(t) for t in RECORDS_S}
    # The reference, one 1 s window, is the record of 1 s (a separate case of the same window read right after the
    # 64 s record measured 1.7 times its cost: the caches that record flushed).
    cases = {"16 windows of 1 s, one after another": lambda: [classify_window(model, w) for w in ones]}
    cases |= {f"one record of {t} s": (lambda w=w: classify_window(model, w)) for t, w in records.items()}
    for t, w in records.items():
        print(f"record of {t} s: {classify_window(model, w).label}")
    seconds = {"16 windows of 1 s, one after another": 16}
    seconds |= {f"one record of {t} s": t for t in RECORDS_S}
    times = interleaved(cases, repeats=int(os.environ.get("REPEATS", "30")))
    ref = np.median(times["one record of 1 s"])
    ones_ref = np.median(times["16 windows of 1 s, one after another"]) / 16
    print(f"{'case':40s} {'median ms':>10s} {'ms per s of signal':>19s} {'per s / one 1 s window':>23s} "
          f"{'per s / 16 x 1 s':>17s}")
    for label, t in times.items():
        med = np.median(t)
        per_s = med / seconds[label]
        print(f"{label:40s} {med * 1e3:10.2f} {per_s * 1e3:19.2f} {per_s / ref:23.2f} {per_s / ones_ref:17.2f}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_MODEL)
