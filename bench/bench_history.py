"""What recording a classified window in its asset's history costs, beside classifying it (the reference), in one
process on one window: a simulated 1 s window at 10 kHz, three currents and three line voltages.

Run: python3 bench/bench_history.py [--windows 200] [--url URL]  (plain printed figures, no assertions).

Timed per window, median over ``--windows``: ``classify_window`` (the reference); building the history's
observation from the prediction (operating estimates, key evidence, the spectrum peak-held to <= 2000 points);
``record`` of one window in a transaction of its own (what the service does per request; SQLite in WAL with
synchronous=NORMAL by default, or ``--url``) with the retention by count applied as it writes (an asset at its
limit deletes a row per row added); and ``record`` of 64 windows in one transaction (the CAN path's writer's
batches), per window. Ratios to the classification are printed beside each.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from monitor.classifier import classify_window  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402
from monitor.serving import load_served  # noqa: E402
from monitor.store import assets, db, history  # noqa: E402
from monitor.store.history import Observation, Retention  # noqa: E402
from monitor.window import Window  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402


def _median_s(fn, n: int) -> float:
    times = []
    for k in range(n):
        t = time.perf_counter()
        fn(k)
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--windows", type=int, default=200)
    parser.add_argument("--url", help="the store (default: a SQLite file in a temporary folder)")
    args = parser.parse_args()
    n = args.windows

    run = simulate("paper", OperatingPoint(damping_ratio=0.02, wear_um=15.0), duration_s=1.2, transient_s=0.5,
                   options=SolverOptions(sample_rate_hz=10000.0))
    sw = SensorModel(current_snr_db=50.0, voltage_snr_db=50.0).windows(run.i_abc_a, run.v_ll_v, run.fs_hz,
                                                                        np.random.default_rng(0))[0]
    window = Window(sw.current_a, sw.voltage_v, sw.fs_hz, Asset.from_preset(run.model.preset))
    served = load_served(DEFAULT_MODEL)
    p = classify_window(served.model, window)

    folder = tempfile.TemporaryDirectory(prefix="epg-bench-history-")
    engine = db.engine_for(args.url or db.default_url(Path(folder.name)))
    db.upgrade(engine)
    sessions = db.sessions(engine)
    with sessions.begin() as s:
        assets.put_asset(s, "bench-1", assets.preset_spec("paper"))
        assets.put_asset(s, "bench-2", assets.preset_spec("paper"))
    t0 = datetime.now(UTC)

    def observation(k: int) -> Observation:
        return Observation.of_prediction(p, time=t0 + timedelta(milliseconds=k), source="rest",
                                         model_version=served.version)

    limit = Retention(max_windows=n // 2)  # reached half-way: the second half deletes a row per row written

    def record_one(k: int) -> None:
        with sessions.begin() as s:
            history.record(s, "bench-1", [observation(k)], limit)

    batch = [observation(k) for k in range(64)]

    def record_batch(_: int) -> None:
        with sessions.begin() as s:
            history.record(s, "bench-2", batch, Retention(max_windows=10 * 64))

    classify = _median_s(lambda _: classify_window(served.model, window), n)
    build = _median_s(observation, n)
    one = _median_s(record_one, n)
    batched = _median_s(record_batch, max(n // 16, 5)) / len(batch)
    print(f"store: {engine.url.render_as_string(hide_password=True)}; {n} windows; load average "
          f"{os.getloadavg()[0]:.1f}")
    print(f"{'step':<52} {'median ms':>10} {'x classify':>11}")
    for name, t in (("classify_window (reference)", classify),
                    ("observation of the prediction (estimates, spectrum)", build),
                    ("record, one window per transaction, retention on", one),
                    ("record, 64 windows per transaction, per window", batched)):
        print(f"{name:<52} {t * 1e3:>10.3f} {t / classify:>11.3f}")
    engine.dispose()
    folder.cleanup()


if __name__ == "__main__":
    main()
