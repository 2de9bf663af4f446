"""Write the sample logs.

``fd6.blf`` and ``classic.blf``: simulated runs at three operating points of distinct regimes (labelled by
``sim.labels.label_run``), measured by the sensor model (60 dB SNR, a 16-bit ADC at ±100 A / ±1000 V, whose codes
the waveform blocks carry unchanged), framed by :class:`monitor.ingest.framing.StreamFramer` and written with
python-can's ``Logger`` (about half a minute).

The shipped scenarios: the virtual sensor (:class:`monitor.ingest.sensor.ScenarioSender`, what ``epg sensor``
runs) streams each onto a python-can ``virtual`` bus at twice real time, and ``epg record``'s loop
(:func:`monitor.ingest.record.record`) writes what the bus carries; the sensor's ground-truth timeline beside it
(a few minutes: the scenarios' length at twice real time, and their labels). ``--scenarios-only`` skips the first
part."""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import asdict

import can
import numpy as np

from monitor.ingest.framing import frames_of
from monitor.ingest.record import record
from monitor.ingest.samples import SAMPLES, SCENARIO_LOGS
from monitor.ingest.sensor import ScenarioSender, write_timeline
from sim.labels import LabelOptions, label_run
from sim.params import OperatingPoint
from sim.scenario import load_scenario
from sim.sensor import SensorModel

#: (log, node, FD?, six channels?, operating point): damping at 15 µm wear crosses chaos, quasi-periodic, period 2.
STREAMS = (("fd6.blf", 1, True, True, OperatingPoint(damping_ratio=0.02, wear_um=15.0)),
           ("fd6.blf", 2, True, True, OperatingPoint(damping_ratio=0.16, wear_um=15.0)),
           ("classic.blf", 3, False, False, OperatingPoint(damping_ratio=0.115, wear_um=15.0)))
DURATION_S = 1.6
SENSOR = SensorModel(window_s=DURATION_S, current_snr_db=60.0, voltage_snr_db=60.0, adc_bits=16)
OPTIONS = LabelOptions(section_points=1100, lyapunov_returns=0, transient_s=0.3, transient_mesh_periods=300)


#: The scenario logs: phase a on CAN FD (the smallest stream the model reads: ~25 kB per second of log).
SCENARIO_CHANNELS = 0b000001
SCENARIO_SPEED = 2.0


def scenario_log(name: str) -> None:
    """Stream shipped scenario ``name`` onto a virtual bus and record it; its timeline beside the log."""
    log_path, truth_path = SCENARIO_LOGS[name]
    channel = f"epg-samples-{name}"
    stop = threading.Event()
    counts: dict = {}
    with can.Bus(interface="virtual", channel=channel, fd=True) as rx, \
            can.Bus(interface="virtual", channel=channel, fd=True) as tx:
        recorder = threading.Thread(target=lambda: counts.update(record(rx, log_path, stop)))
        recorder.start()
        sender = ScenarioSender(tx, load_scenario(name), channels=SCENARIO_CHANNELS, speed=SCENARIO_SPEED)
        stats = sender.run()
        time.sleep(0.5)
        stop.set()
        recorder.join()
    if sender.error or counts.get("frames") != stats["frames"]:
        raise SystemExit(f"{name}: sent {stats['frames']}, recorded {counts.get('frames')} ({sender.error})")
    write_timeline(sender.timeline(), truth_path)
    truths = ", ".join(f"{t.get('regime', 'error')}" for t in sender.timeline()["stretches"])
    print(f"wrote {log_path}: {counts['frames']} frames, {log_path.stat().st_size} bytes; truth: {truths}")


def main() -> None:
    if "--scenarios-only" not in sys.argv:
        part_one()
    for name in SCENARIO_LOGS:
        scenario_log(name)


def part_one() -> None:
    logs: dict[str, list[can.Message]] = {}
    made = []
    for k, (name, node, fd, six, op) in enumerate(STREAMS):
        run = label_run("paper", op, options=OPTIONS, seed=0)
        r = run.result
        sw = SENSOR.windows(r.i_abc_a, r.v_ll_v, r.fs_hz, np.random.default_rng(k))[0]
        current = sw.current_a if six else sw.current_a[:, 0]
        logs.setdefault(name, []).extend(frames_of(node, sw.fs_hz, current, sw.voltage_v if six else None, fd=fd,
                                                   t0_s=0.01 * node))
        made.append({"log": name, "node": node, "fd": fd, "channels": "currents and voltages" if six else "phase a",
                     "operating_point": asdict(op), "regime": run.regime.regime, "period": run.regime.period,
                     "draws": sw.draws})
        print(f"node {node}: {run.regime.regime} (period {run.regime.period}) -> {name}")
    for name, messages in logs.items():
        messages.sort(key=lambda m: m.timestamp)
        with can.Logger(SAMPLES / name) as log:
            for m in messages:
                log.on_message_received(m)
        print(f"wrote {SAMPLES / name}: {len(messages)} frames, {(SAMPLES / name).stat().st_size} bytes")
    info = {"sensor": asdict(SENSOR), "labels": asdict(OPTIONS), "duration_s": DURATION_S, "streams": made}
    (SAMPLES / "samples.json").write_text(json.dumps(info, indent=1) + "\n")


if __name__ == "__main__":
    main()
