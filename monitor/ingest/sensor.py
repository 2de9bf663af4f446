"""The virtual ammeter/voltmeter (``epg sensor``): a running scenario measured by the sensor model and sent as a meter
node sends it — waveform blocks and meter frames of ``epg.dbc`` (:class:`monitor.ingest.framing.StreamFramer`:
rolling counters, FirstSample on the asset's sample clock) — in real time or ``speed`` × faster.

Two worker processes keep the solver off the sending thread: one integrates the scenario and runs the sensor
chain (:class:`sim.sensor.SensorStream`: anti-alias filter across chunks, noise, ADC) into a bounded queue of
:data:`LEAD_CHUNKS` chunks of :data:`CHUNK_S` — up to 8 s of stream ahead of the sender — and one labels each
stretch from its start state (:func:`sim.scenario.label_stretch`), in parallel, for the ground-truth timeline.
The sender starts its clock once :data:`START_CHUNKS` chunks wait (or the stream is complete), stamps each frame
with its send time (epoch s) and, if the solver ever falls behind, lets the clock slip and records by how much
(``slips`` in the timeline), so that the stream stays continuous and every window maps to scenario time. A lead-in
(``lead_in_s``) is simulated and measured but not sent — the start's transient kept off the bus — and the stream's
sample 0 is then the scenario's t = ``lead_in_s``; senders of several nodes on one bus share a barrier
(``together``) to start their clocks at once.
"""

from __future__ import annotations

import json
import logging
import multiprocessing as mp
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path

import can
import numpy as np

from monitor.ingest.bus import send_retrying
from monitor.ingest.codec import CHANNEL_SETS
from monitor.ingest.framing import StreamFramer
from sim.params import ParameterError, SolverFailure
from sim.scenario import CHUNK_S, Scenario
from sim.sensor import SensorModel, edge_samples

log = logging.getLogger(__name__)

#: The simulation's rate; the sensor decimates it to its own (10 kHz) through the anti-alias filter.
SIM_RATE_HZ = 20000.0
#: Chunks the producer may run ahead of the sender (the lead: LEAD_CHUNKS × CHUNK_S of stream).
LEAD_CHUNKS = 16
#: Chunks waiting before the sender starts its clock (2 s of stream).
START_CHUNKS = 4
#: A chunk waited for (the queue empty) whose first frame is this late has waited on the solver: the clock slips.
SLIP_S = 0.1
#: Frames due within this much of each other are sent together (s).
SEND_GRANULE_S = 0.002
DEFAULT_SENSOR = SensorModel(current_snr_db=70.0, voltage_snr_db=70.0, adc_bits=16)


def pre_roll_s(sensor: SensorModel = DEFAULT_SENSOR) -> float:
    """What is simulated before the scenario's t = 0 (at its first point): the anti-alias filter's support before
    the stream's sample 0 (3.4 ms at 20 kHz to 10 kHz). ``sim.scenario.label_scenario(s, pre_roll_s=…)`` with it
    runs the chunks the sensor sends."""
    return edge_samples(SIM_RATE_HZ, sensor.fs_hz) * round(SIM_RATE_HZ / sensor.fs_hz) / SIM_RATE_HZ


def _put(q, item, stop) -> bool:
    while not stop.is_set():
        try:
            q.put(item, timeout=0.2)
            return True
        except queue.Full:
            continue
    return False


def _produce(scenario: Scenario, sensor: SensorModel, until_s: float | None, seed: int, lead_in: int, chunks, starts,
             stop, made) -> None:
    """Worker process: the scenario's chunks through the sensor chain into ``chunks``, less the first ``lead_in``
    measured samples (the lead-in, never sent); each stretch's start state and the states its label is checked from
    into ``starts`` (for the labeller; None there at the end); ``made`` set once the last item is queued (the
    process itself lives on until the sender has read the queue's pipe)."""
    from sim.scenario import is_check, run_chunks
    from sim.sensor import SensorStream

    try:
        stream = SensorStream(sensor, SIM_RATE_HZ, np.random.default_rng(seed))
        for c in run_chunks(scenario, chunk_s=CHUNK_S, sample_rate_hz=SIM_RATE_HZ, pre_roll_s=pre_roll_s(sensor),
                            until_s=until_s):
            if starts is not None and (c.first_of_stretch or is_check(scenario, c)):
                starts.put((c.stretch, c.t0_s, c.y0, c.first_of_stretch))
            i, v = stream.push(c.current_a, c.voltage_v)
            drop, lead_in = min(lead_in, i.shape[0]), lead_in - min(lead_in, i.shape[0])
            i, v = i[drop:], v[drop:]
            if i.shape[0] and not _put(chunks, ("chunk", c.stretch, i, v), stop):
                return
        _put(chunks, ("end",), stop)
    except (ParameterError, SolverFailure, FloatingPointError) as exc:
        _put(chunks, ("error", f"{type(exc).__name__}: {exc}"), stop)
    finally:
        made.set()
        if starts is not None:
            starts.put(None)


def _label(scenario: Scenario, starts, truths) -> None:
    """Worker process: each stretch's ground truth from its start state, checked from the stream's states along
    it (:func:`sim.scenario.confirmed`); put once the stretch's last check is done."""
    from sim.scenario import SCORED, check_stretch, confirmed, label_stretch

    truth, checks = None, []
    while True:
        item = starts.get()
        if truth is not None and (item is None or item[3]):
            truths.put(confirmed(truth, checks).to_dict())
            truth, checks = None, []
        if item is None:
            return
        k, t_s, y0, first = item
        try:
            if first:
                truth = label_stretch(scenario, k, y0)
            elif truth is not None and truth.regime in SCORED and truth.holds_from_s is not None \
                    and t_s >= truth.holds_from_s:
                checks.append(check_stretch(scenario, k, t_s, y0))
        except (FloatingPointError, ParameterError) as exc:  # the labeller's "no label": the stretch goes unscored
            if first:
                truths.put({"index": k, "error": f"{type(exc).__name__}: {exc}"})


class ScenarioSender:
    """Stream ``scenario`` onto ``bus`` as asset ``node``: :meth:`run` (blocking) or :meth:`start` (a thread);
    :meth:`stop` ends it cleanly (workers stopped, the bus left to its owner). ``lead_s``: stream made before the
    clock starts (default START_CHUNKS × CHUNK_S; more, on a host too loaded for the solver to keep up, so that
    the clock does not slip — a pause longer than a counter wrap is a gap to a monitor). ``channels``: a
    :data:`monitor.ingest.codec.CHANNEL_SETS` mask; ``until_s`` cuts the scenario short; ``truth`` False skips
    the labels; ``on_truth(dict)`` is called with each stretch's truth as it comes. ``lead_in_s``: scenario time
    simulated and measured before the first frame, never sent (the stream's sample 0 is the scenario's t =
    ``lead_in_s``, the timeline says so); ``together``: a barrier the senders of several nodes share, so that
    their clocks start at once (each waits for its own lead first). ``ambient_c``: the ambient the meter frames'
    GearTemperature adds each stretch's temperature rise to (what a monitor subtracts again:
    ``EPG_AMBIENT_TEMPERATURE_C``)."""

    def __init__(self, bus: can.BusABC, scenario: Scenario, *, sensor: SensorModel = DEFAULT_SENSOR, node: int = 1,
                 fd: bool = True, channels: int = 0b111111, speed: float = 1.0, until_s: float | None = None,
                 truth: bool = True, seed: int = 0, send_timeout_s: float = 0.05, lead_s: float | None = None,
                 lead_in_s: float = 0.0, together: threading.Barrier | None = None,
                 on_truth: Callable[[dict], None] | None = None, ambient_c: float = 20.0) -> None:
        if not speed > 0:
            raise ParameterError(f"the speed must be positive, got {speed}")
        if until_s is not None and not until_s > 0:
            raise ParameterError(f"the duration must be positive, got {until_s} s")
        if channels not in CHANNEL_SETS:
            raise ParameterError(f"channel set {channels:#08b} is none of {sorted(CHANNEL_SETS)}")
        if not 0 <= node <= 15:
            raise ParameterError(f"node id {node} is outside 0-15")
        self.bus, self.scenario, self.sensor, self.node, self.fd = bus, scenario, sensor, node, fd
        self.channels, self.speed, self.until_s, self.truth, self.seed = channels, speed, until_s, truth, seed
        self.send_timeout_s, self.on_truth = send_timeout_s, on_truth
        if lead_s is not None and not lead_s > 0:
            raise ParameterError(f"the lead must be positive, got {lead_s} s")
        end_s = scenario.duration_s if until_s is None else min(until_s, scenario.duration_s)
        if not 0 <= lead_in_s < end_s:
            raise ParameterError(f"the lead-in must be in [0, {end_s:g}) s (the stream's length), got {lead_in_s} s")
        self.lead_in_s, self.together = lead_in_s, together
        self.ambient_c = ambient_c
        #: each stretch's gear temperature (°C) in its meter frames: the ambient plus its temperature rise
        self.gear_temperature_c = [ambient_c + op.temperature_rise_c for op in scenario.operating_points()]
        self.start_chunks = START_CHUNKS if lead_s is None else max(1, round(lead_s / CHUNK_S))
        self.stop_event = threading.Event()
        self.truths: list[dict] = []
        self.slips: list[dict] = []
        self.stats = {"frames": 0, "send_failures": 0, "chunks": 0, "max_late_s": 0.0, "wall_s": 0.0,
                      "stream_s": 0.0, "sending_s": 0.0}
        self.wall_start_s: float | None = None
        self.error: str | None = None
        self._thread: threading.Thread | None = None
        self._mono0 = 0.0

    # -- the API ---------------------------------------------------------------------------------------------
    def start(self) -> ScenarioSender:
        self._thread = threading.Thread(target=self.run, name="epg-sensor", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self.stop_event.set()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for a :meth:`start`-ed sender; True when it has finished."""
        if self._thread is not None:
            self._thread.join(timeout)
            return not self._thread.is_alive()
        return True

    def timeline(self) -> dict:
        """The ground-truth timeline of what was sent (JSON-friendly): the scenario, the sensor, the stream's
        clock (``wall_start_s``: the epoch time of the stream's sample 0, scenario t = ``lead_in_s``; ``slips``) and
        each stretch's truth."""
        return {"scenario": self.scenario.to_dict(), "sensor": asdict(self.sensor), "node": self.node, "fd": self.fd,
                "ambient_c": self.ambient_c,
                "channels": CHANNEL_SETS[self.channels], "fs_hz": self.sensor.fs_hz, "speed": self.speed,
                "duration_s": self.scenario.duration_s if self.until_s is None
                else min(self.until_s, self.scenario.duration_s),
                "lead_in_s": self.lead_in_s, "wall_start_s": self.wall_start_s, "slips": list(self.slips),
                "stretches": sorted(self.truths, key=lambda t: t["index"]), "stats": dict(self.stats),
                **({"error": self.error} if self.error else {})}

    # -- the loop ----------------------------------------------------------------------------------------------
    def run(self) -> dict:
        """Until the scenario is sent (its labels waited for) or :meth:`stop`; returns :attr:`stats`: frames sent
        and failed, chunks, ``stream_s`` of stream in ``sending_s`` from the clock's start (the achieved pace),
        ``wall_s`` in all (the workers' start-up and the last labels too), the latest frame's lateness. A solver
        failure ends the stream early, said in :attr:`error`."""
        ctx = mp.get_context("spawn")  # never fork a process that holds a bus and threads
        chunks, truths, stop, made = (ctx.Queue(maxsize=max(LEAD_CHUNKS, self.start_chunks)), ctx.Queue(),
                                      ctx.Event(), ctx.Event())
        starts = ctx.Queue() if self.truth else None
        lead_in = round(self.lead_in_s * self.sensor.fs_hz)
        workers = [ctx.Process(target=_produce, args=(self.scenario, self.sensor, self.until_s, self.seed, lead_in,
                                                      chunks, starts, stop, made), daemon=True,
                               name="epg-sensor-stream")]
        if self.truth:
            workers.append(ctx.Process(target=_label, args=(self.scenario, starts, truths), daemon=True,
                                       name="epg-sensor-labels"))
        for w in workers:
            w.start()
        t_run = time.monotonic()
        try:
            if self._stream(chunks, truths, workers[0], made):  # sent to the end: the last labels are waited for
                while self.truth and workers[-1].is_alive() and not self.stop_event.is_set():
                    self._collect(truths, timeout_s=0.2)
            self._collect(truths, timeout_s=0)
        finally:
            if self.together is not None:
                self.together.abort()  # a sender that never reached the barrier must not hold the others
            stop.set()
            for w in workers:
                w.join(2.0)
                if w.is_alive():
                    w.terminate()
                    w.join(2.0)
            self.stats["wall_s"] = time.monotonic() - t_run
        return self.stats

    def _collect(self, truths, timeout_s: float) -> None:
        try:
            while True:
                t = truths.get(timeout=timeout_s) if timeout_s else truths.get_nowait()
                self.truths.append(t)
                if self.on_truth is not None:
                    self.on_truth(t)
                timeout_s = 0
        except queue.Empty:
            return

    def _stream(self, chunks, truths, producer, made) -> bool:
        """Send the chunks as they come, once the lead waits or the whole stream does; True when the stream ended as
        it should (not stopped, no error)."""
        framer = StreamFramer(self.node, self.sensor.fs_hz, self.channels, self.fd, 0.0)
        while (chunks.qsize() < self.start_chunks and not made.is_set() and producer.is_alive()
               and not self.stop_event.is_set()):
            self._collect(truths, timeout_s=0.05)
        if self.together is not None and not self.stop_event.is_set():
            try:
                self.together.wait()
            except threading.BrokenBarrierError:  # another sender ended before its start: go on alone
                pass
        self._mono0, self.wall_start_s, shift = time.monotonic(), time.time(), 0.0
        waited = False
        while not self.stop_event.is_set():
            self._collect(truths, timeout_s=0)
            asked = time.monotonic()
            try:
                item = chunks.get_nowait()
                # a chunk the solver is still writing into the pipe blocks the read: waited on it too
                waited = waited or time.monotonic() - asked > SLIP_S
            except queue.Empty:
                waited = True  # the solver is behind: this chunk's frames may be late through no fault of ours
                try:
                    item = chunks.get(timeout=0.05)
                except queue.Empty:
                    if not producer.is_alive() and chunks.empty():
                        self.error = f"the stream's worker ended unexpectedly (exit code {producer.exitcode})"
                        return False
                    continue
            if item[0] == "end":
                return True
            if item[0] == "error":
                self.error = item[1]
                log.error("sensor stream ended early: %s", item[1])
                return False
            _, stretch, current, voltage = item
            framer.gear_temperature_c = self.gear_temperature_c[stretch]
            cur = current[:, 0] if self.channels == 0b000001 else current
            frames = framer.frames(cur, voltage if self.channels >> 3 else None)
            self.stats["chunks"] += 1
            self.stats["stream_s"] += current.shape[0] / self.sensor.fs_hz
            if frames:
                late = time.monotonic() - (self._mono0 + shift + frames[0].timestamp / self.speed)
                if waited and late > SLIP_S:  # waited on the solver: the clock slips, and the timeline says so
                    self.slips.append({"at_s": frames[0].timestamp, "wall_s": late})
                    shift += late
            waited = False  # a late sender with chunks waiting catches up in a burst instead (no pause)
            sent = self._send(frames, shift)
            self.stats["sending_s"] = time.monotonic() - self._mono0
            if not sent:
                return False
        return False

    def _send(self, frames: list[can.Message], shift: float) -> bool:
        """Each frame at its due time (scenario time ÷ speed after the clock's start and its slips, ``shift``),
        stamped with that time (epoch s)."""
        mono0, epoch0 = self._mono0 + shift, self.wall_start_s + shift
        k, n = 0, len(frames)
        while k < n:
            if self.stop_event.is_set():
                return False
            due = frames[k].timestamp / self.speed
            wait = mono0 + due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            else:
                self.stats["max_late_s"] = max(self.stats["max_late_s"], -wait)
            limit = due + SEND_GRANULE_S
            while k < n and frames[k].timestamp / self.speed <= limit:
                m = frames[k]
                m.timestamp = epoch0 + m.timestamp / self.speed
                if send_retrying(self.bus, m, self.send_timeout_s) is None:
                    self.stats["frames"] += 1
                else:
                    self.stats["send_failures"] += 1
                k += 1
        return True


def stream_scenario(bus: can.BusABC, scenario: Scenario, speed: float = 1.0, **kwargs) -> ScenarioSender:
    """Start streaming ``scenario`` onto ``bus`` in a thread (the demo's in-process sensor); the sender's
    :meth:`~ScenarioSender.join`, :meth:`~ScenarioSender.stop` and :meth:`~ScenarioSender.timeline` follow it."""
    return ScenarioSender(bus, scenario, speed=speed, **kwargs).start()


def write_timeline(timeline: dict, path: Path) -> Path:
    """Write the timeline atomically (a monitor may be reading it)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(timeline, indent=1, default=float) + "\n", encoding="utf-8")
    tmp.replace(path)
    return path
