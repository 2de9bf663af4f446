"""Per-stretch agreement of the live chain with the simulator's labels (issue 17's "done when"; printed, no
assertions): ``ScenarioSender`` → python-can ``virtual`` bus → the live ``Monitor`` with the shipped model
(in-process, as ``epg monitor`` runs it), its windows scored against the sensor's own timeline beside
``epg evaluate``'s accuracy at the sensor's SNR (:mod:`monitor.ingest.scoring`).

Run: python bench/sensor_agreement.py [SCENARIO] [CHANNELS] [SPEED] [--freeze AT_S:FOR_S]  (default:
ramp-current, all six channels (``all``; or ``currents``, ``phase-a``), real time). ``--freeze`` stops the sensor's
worker processes (SIGSTOP) ``AT_S`` s after the sender starts, for ``FOR_S`` s: once its lead of chunks is sent
the sender waits for its solver and lets its clock slip, as on a loaded machine.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import signal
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
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", nargs="?", default="ramp-current")
    parser.add_argument("channels", nargs="?", default="all", choices=sorted(CHANNELS))
    parser.add_argument("speed", nargs="?", type=float, default=1.0)
    parser.add_argument("--freeze", metavar="AT_S:FOR_S", help="stop the sensor's solver for FOR_S s at AT_S s")
    args = parser.parse_args()
    name, channels, speed = args.scenario, args.channels, args.speed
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
        if args.freeze:
            at_s, for_s = (float(x) for x in args.freeze.split(":"))
            threading.Thread(target=_freeze, args=(sender, at_s, for_s), daemon=True).start()
        stats = sender.run()
    time.sleep(1.0)
    monitor.stop_event.set()
    thread.join(60)
    print(f"{name}, {channels}, {speed:g} x real time: {stats['frames']} frames, {stats['stream_s']:.2f} s of stream "
          f"in {stats['sending_s']:.2f} s, slips {len(sender.slips)}; {len(results)} windows; "
          f"{time.perf_counter() - t0:.1f} s in all; monitor: {monitor.stats.line()}")
    print("\n".join(lines(score(results, sender.timeline(), served.window_s))))


def _freeze(sender: ScenarioSender, at_s: float, for_s: float) -> None:
    """SIGSTOP the sender's worker processes ``at_s`` s after its clock starts, SIGCONT them ``for_s`` s later."""
    while sender.wall_start_s is None:
        time.sleep(0.05)
    time.sleep(max(0.0, sender.wall_start_s + at_s - time.time()))
    workers = [p.pid for p in mp.active_children()]
    for pid in workers:
        os.kill(pid, signal.SIGSTOP)
    print(f"froze the sensor's workers {workers} for {for_s:g} s at {at_s:g} s", flush=True)
    time.sleep(for_s)
    for pid in workers:
        os.kill(pid, signal.SIGCONT)


if __name__ == "__main__":
    main()
