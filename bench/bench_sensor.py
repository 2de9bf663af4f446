"""The virtual sensor's achieved rate (issue 17; plain printed figures, no assertions).

1. Reference, in this process and this run: the scenario's chunks through the sensor chain alone (the solver at
   20 kHz, the anti-alias filter, noise, ADC; no bus) — the stream seconds it makes per wall second.
2. ``ScenarioSender`` onto python-can's ``virtual`` bus (a second bus end counts what arrives) at each speed
   asked, six channels on CAN FD, no labels: frames/s from the clock's start, the pace it reached (stream s per
   wall s; below the speed asked means the solver fell behind and the clock slipped), the slips, the latest
   frame — and the pace over the reference's.

The sender's two worker processes start by ``spawn`` (a second or two each, more on a loaded host); the figures
are over the sending, from the clock's start. Run: python bench/bench_sensor.py [SCENARIO] [SPEED ...]
(default: ramp-current, first 12 s; speeds 1 4 1000 — 1000: as fast as the solver goes).
"""

from __future__ import annotations

import os
import sys
import time
import uuid

os.environ.setdefault("OMP_NUM_THREADS", "1")

import can  # noqa: E402
import numpy as np  # noqa: E402

from monitor.ingest.sensor import DEFAULT_SENSOR, SIM_RATE_HZ, ScenarioSender, pre_roll_s  # noqa: E402
from sim.scenario import load_scenario, run_chunks  # noqa: E402
from sim.sensor import SensorStream  # noqa: E402

UNTIL_S = 12.0


def reference(scenario) -> float:
    """Stream seconds per wall second of the solver and the sensor chain alone."""
    stream = SensorStream(DEFAULT_SENSOR, SIM_RATE_HZ, np.random.default_rng(0))
    t0, n = time.perf_counter(), 0
    for c in run_chunks(scenario, sample_rate_hz=SIM_RATE_HZ, pre_roll_s=pre_roll_s(), until_s=UNTIL_S):
        n += stream.push(c.current_a, c.voltage_v)[0].shape[0]
    return n / DEFAULT_SENSOR.fs_hz / (time.perf_counter() - t0)


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "ramp-current"
    speeds = [float(x) for x in sys.argv[2:]] or [1.0, 4.0, 1000.0]
    scenario = load_scenario(name)
    list(run_chunks(scenario, until_s=0.01))  # the solver compiled or loaded before anything is timed
    ref = reference(scenario)
    print(f"{name}, first {UNTIL_S:g} s: solver + sensor chain alone {ref:.2f} x real time (the reference)")
    print("| speed asked | frames sent | heard | frames/s | pace reached (x real time) | pace / reference | slips "
          "(s) | latest frame (ms) |")
    print("|---|---|---|---|---|---|---|---|")
    for speed in speeds:
        channel = f"bench-sensor-{uuid.uuid4().hex[:8]}"
        with can.Bus(interface="virtual", channel=channel, fd=True) as tx, \
                can.Bus(interface="virtual", channel=channel, fd=True) as rx:
            heard: list[can.Message] = []
            notifier = can.Notifier(rx, [heard.append], timeout=0.05)
            sender = ScenarioSender(tx, scenario, speed=speed, until_s=UNTIL_S, truth=False)
            s = sender.run()
            time.sleep(0.3)
            notifier.stop()
        pace = s["stream_s"] / s["sending_s"]
        slips = sum(x["wall_s"] for x in sender.slips)
        print(f"| {speed:g} | {s['frames']} | {len(heard)} | {s['frames'] / s['sending_s']:.0f} | {pace:.2f} | "
              f"{pace / ref:.2f} | {len(sender.slips)} ({slips:.2f}) | {s['max_late_s'] * 1e3:.1f} |")


if __name__ == "__main__":
    main()
