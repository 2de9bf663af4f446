"""Per-stretch agreement of the live chain with the simulator's labels (issue 17's "done when"; printed, no
assertions): ``ScenarioSender`` → python-can ``virtual`` bus → the live ``Monitor`` with the shipped model
(in-process, as ``epg monitor`` runs it), its windows scored against the sensor's own timeline beside
``epg evaluate``'s accuracy at the sensor's SNR (:mod:`monitor.ingest.scoring`).

Run: python bench/sensor_agreement.py [SCENARIO] [CHANNELS] [SPEED]  (default: ramp-current, all six channels
(``all``; or ``currents``, ``phase-a``), real time).
"""

from __future__ import annotations

import sys
import threading
import time
import uuid

import can

from monitor.ingest.bus import bus_factory
from monitor.ingest.ingestion import Ingestion, LocalClassifier
from monitor.ingest.live import Monitor
from monitor.ingest.scoring import lines, score
from monitor.ingest.sensor import ScenarioSender
from monitor.ingest.settings import IngestSettings
from monitor.models import DEFAULT_MODEL
from monitor.serving import load_served
from sim.scenario import load_scenario

CHANNELS = {"all": 0b111111, "currents": 0b000111, "phase-a": 0b000001}


def main() -> None:
    name = sys.argv[1] if len(sys.argv) > 1 else "ramp-current"
    channels = sys.argv[2] if len(sys.argv) > 2 else "all"
    speed = float(sys.argv[3]) if len(sys.argv) > 3 else 1.0
    served = load_served(DEFAULT_MODEL)
    results: list[dict] = []
    classify = LocalClassifier(served)
    ingestion = Ingestion(classify, served.asset, model_fs_hz=served.sample_rate_hz, window_s=served.window_s,
                          hop_s=0.5)
    classify.warm_up(served.asset)
    channel = f"agreement-{uuid.uuid4().hex[:8]}"
    monitor = Monitor(bus_factory(f"virtual:{channel}"), ingestion, IngestSettings(), emit=results.append,
                      model_hash=None)
    thread = threading.Thread(target=monitor.run)
    thread.start()
    time.sleep(0.5)
    t0 = time.perf_counter()
    with can.Bus(interface="virtual", channel=channel, fd=True) as tx:
        sender = ScenarioSender(tx, load_scenario(name), channels=CHANNELS[channels], speed=speed)
        stats = sender.run()
    time.sleep(1.0)
    monitor.stop_event.set()
    thread.join(60)
    print(f"{name}, {channels}, {speed:g} x real time: {stats['frames']} frames, {stats['stream_s']:.2f} s of stream "
          f"in {stats['sending_s']:.2f} s, slips {len(sender.slips)}; {len(results)} windows; "
          f"{time.perf_counter() - t0:.1f} s in all; monitor: {monitor.stats.line()}")
    print("\n".join(lines(score(results, sender.timeline(), served.window_s))))


if __name__ == "__main__":
    main()
