"""CAN ingestion throughput (issue 15; plain printed figures, no assertions).

1. Frames decoded + reassembled + windowed per second in one process — the FD six-channel set and classic phase a
   alone, 20 s of each, windows handed to a classifier that only counts them — beside cantools' decode of the
   same frames one by one (``Database.decode_message``), timed in the same run: the ratio is the figure to read
   on this shared host, whose speed drifts.
2. The live path at classic CAN's ceiling: a six-channel FD stream with unknown frames added up to 8.75 k
   frames/s in all, for 10 s, sent at its real pace over python-can's ``virtual`` bus to the Monitor: frames
   dropped (the queue's counted drops) and damaged blocks.
3. Replay of a one-hour BLF log of the FD six-channel set (written in a temporary folder) as fast as possible,
   with classification by the shipped model (hop 0.5 s): × real time. ASC the same way, on the log's first
   ``ASC_S`` seconds (an hour of ASC is ~2 GB of text).

Run: python bench/bench_can.py [HOURS_S]  (default 3600; the logs are deleted afterwards)
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
from functools import lru_cache
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import can  # noqa: E402
import numpy as np  # noqa: E402

from monitor.ingest.bus import bus_factory  # noqa: E402
from monitor.ingest.codec import database  # noqa: E402
from monitor.ingest.framing import StreamFramer  # noqa: E402
from monitor.ingest.ingestion import Ingestion, LocalClassifier  # noqa: E402
from monitor.ingest.live import Monitor  # noqa: E402
from monitor.ingest.replay import replay  # noqa: E402
from monitor.ingest.settings import IngestSettings  # noqa: E402
from monitor.model_card import read_card  # noqa: E402
from monitor.models import DEFAULT_MODEL  # noqa: E402
from monitor.serving import load_served  # noqa: E402
from sim.asset import Asset  # noqa: E402
from sim.params import OperatingPoint  # noqa: E402
from sim.sensor import SensorModel  # noqa: E402
from sim.simulate import SolverOptions, simulate  # noqa: E402

FS = 10000.0
ASC_S = 300.0
ASSET = Asset.from_dict(read_card(DEFAULT_MODEL.with_suffix(".card.json"))["asset"])


@lru_cache(maxsize=1)
def _simulated() -> np.ndarray:
    """10 s of a chaotic point (paper preset, ζ 0.02, wear 15 µm) through the sensor model (60 dB, 16-bit ADC):
    (n, 6) currents and line voltages at 10 kHz."""
    run = simulate("paper", OperatingPoint(damping_ratio=0.02, wear_um=15.0), duration_s=10.6, transient_s=0.5,
                   options=SolverOptions(sample_rate_hz=20000.0))
    sensor = SensorModel(window_s=10.0, current_snr_db=60.0, voltage_snr_db=60.0, adc_bits=16)
    sw = sensor.windows(run.i_abc_a, run.v_ll_v, run.fs_hz, np.random.default_rng(0))[0]
    return np.hstack([sw.current_a, sw.voltage_v])


def signals(seconds: float) -> np.ndarray:
    """``seconds`` of the simulated stream, its 10 s repeated (a window across a seam is what it is)."""
    base = _simulated()
    n = round(seconds * FS)
    return np.tile(base, (n // base.shape[0] + 1, 1))[:n]


def counted(window) -> dict:
    return {"label": "periodic", "status": "classified", "probabilities": {"periodic": 1.0}, "period": None}


def ingestion(classify=counted) -> Ingestion:
    return Ingestion(classify, ASSET, model_fs_hz=FS, window_s=1.0, hop_s=0.5)


def throughput() -> None:
    db = database()
    for name, six, fd in (("FD six channels", True, True), ("classic phase a", False, False)):
        data = signals(20.0)
        framer = StreamFramer(1, FS, 0b111111 if six else 0b1, fd)
        frames = framer.frames(data[:, :3] if six else data[:, 0], data[:, 3:] if six else None)
        rates, refs = [], []
        for _ in range(3):
            ing = ingestion()
            t0 = time.perf_counter()
            for k in range(0, len(frames), 1024):
                ing.feed(frames[k:k + 1024])
            ing.flush()
            rates.append(len(frames) / (time.perf_counter() - t0))
            t0 = time.perf_counter()
            for m in frames:
                db.decode_message(m.arbitration_id & ~0xF, m.data)
            refs.append(len(frames) / (time.perf_counter() - t0))
        runs = ", ".join(f"{r / 1e3:.0f}" for r in rates)
        print(f"{name}: {len(frames)} frames, {ing.stats.windows['classified']} windows; ingestion (decode + "
              f"reassembly + windows) best {max(rates) / 1e3:.0f} k frames/s (runs {runs}); cantools frame by frame "
              f"best {max(refs) / 1e3:.1f} k frames/s: {max(rates) / max(refs):.1f} x")


def ceiling() -> None:
    channel = f"bench-{os.getpid()}"
    data = signals(10.6)
    stream = StreamFramer(1, FS, 0b111111, True).frames(data[:, :3], data[:, 3:])
    n_unknown = round(8750 * 10.6) - len(stream)
    rng = np.random.default_rng(1)
    unknown = [can.Message(timestamp=float(t), arbitration_id=int(i), data=bytes(8), is_extended_id=False)
               for t, i in zip(np.sort(rng.uniform(0, 10.6, n_unknown)), rng.integers(0x400, 0x800, n_unknown),
                               strict=True)]
    messages = sorted(stream + unknown, key=lambda m: m.timestamp)
    results = []
    monitor = Monitor(bus_factory(f"virtual:{channel}"), ingestion(), IngestSettings(), emit=results.append,
                      model_hash=None)
    thread = threading.Thread(target=monitor.run, daemon=True)
    with can.Bus(interface="virtual", channel=channel, fd=True) as sensor:
        thread.start()
        while monitor.bus is None:
            time.sleep(0.01)
        t0 = time.perf_counter()
        for m in can.MessageSync(messages, gap=0.0):
            sensor.send(m)
        sent_s = time.perf_counter() - t0
        while monitor.stats.snapshot()["frames"] < len(messages) and time.perf_counter() - t0 < sent_s + 30:
            time.sleep(0.05)
        monitor.stop_event.set()
        thread.join(10)
    s = monitor.stats.snapshot()
    print(f"live virtual bus: {len(messages)} frames in {sent_s:.1f} s ({len(messages) / sent_s:.0f} frames/s, "
          f"{len(stream)} of the stream); heard {s['frames']}; skipped {s['skipped']}; windows "
          f"{len(results)}, refused {sum(r['prediction'] is None for r in results)}")


def write_log(path: Path, seconds: float) -> int:
    framer = StreamFramer(1, FS, 0b111111, True)
    n = 0
    with can.Logger(path) as log:
        for k in range(int(np.ceil(seconds / 10))):
            data = signals(min(10.0, seconds - 10 * k))
            for m in framer.frames(data[:, :3], data[:, 3:]):
                log.on_message_received(m)
                n += 1
    return n


def replays(seconds: float) -> None:
    classify = LocalClassifier(load_served(DEFAULT_MODEL))
    classify.warm_up(ASSET)
    with tempfile.TemporaryDirectory() as tmp:
        for suffix, length in ((".blf", seconds), (".asc", min(seconds, ASC_S))):
            path = Path(tmp) / f"hour{suffix}"
            t0 = time.perf_counter()
            n = write_log(path, length)
            written = time.perf_counter() - t0
            size = path.stat().st_size
            s = replay(path, ingestion(classify))
            t0 = time.perf_counter()
            with can.LogReader(path) as reader:
                read = sum(1 for _ in reader)
            read_s = time.perf_counter() - t0
            print(f"replay {suffix} of {length:g} s ({n} frames, {size / 1e6:.0f} MB, written in {written:.0f} s): "
                  f"{s['wall_s']:.1f} s with classification = {length / s['wall_s']:.0f} x real time; windows "
                  f"{s['windows']}, skipped {s['skipped']}; python-can's reader alone {read} frames in {read_s:.1f} s "
                  f"({length / read_s:.0f} x real time)")
            path.unlink()


if __name__ == "__main__":
    throughput()
    ceiling()
    replays(float(sys.argv[1]) if len(sys.argv) > 1 else 3600.0)
