"""``epg monitor`` (a live bus) and ``epg replay`` (a recorded log): one ingestion path, registered by
:mod:`epg.cli` (which owns exit codes: bad input 2, SIGTERM/Ctrl-C 130 after the clean stop)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from monitor.models import DEFAULT_MODEL
from sim.params import ParameterError
from sim.presets import PRESETS


def add_commands(sub) -> None:
    """Register ``monitor``, ``replay``, ``sensor`` and ``record`` on ``sub`` (an argparse subparsers action)."""
    _add_monitor(sub)
    _add_replay(sub)
    _add_sensor(sub)
    _add_record(sub)


def _settings():
    """The settings (defaults, then ``EPG_CAN_*``); a bad variable is bad input."""
    from monitor.cli import load_settings
    from monitor.ingest.settings import IngestSettings

    return load_settings(IngestSettings, "EPG_CAN_")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--model", type=Path, default=DEFAULT_MODEL,
                   help="model file (.skops, its .card.json beside it; the shipped default model)")
    p.add_argument("--service", metavar="URL", help="classify through the epg serve at URL instead of in-process")
    p.add_argument("--preset", choices=sorted(PRESETS), help="the assets' machine data from this preset (default: "
                                                             "the card's)")
    p.add_argument("--asset-id", type=int, action="append", metavar="A",
                   help="ingest only asset (node id) A, 0-15; repeatable (default: every asset on the bus)")
    p.add_argument("--hop", type=float, metavar="S", help="window hop in s (0.5; EPG_CAN_HOP_S)")
    p.add_argument("--json", action="store_true", help="print JSON (one object per window live; the summary in "
                                                       "replay)")
    p.add_argument("--truth", type=Path, metavar="TIMELINE",
                   help="score the windows per stretch against the ground-truth timeline epg sensor --truth wrote "
                        "(read at the end)")
    p.add_argument("--evaluation", type=Path, default=None, metavar="JSON",
                   help="epg evaluate's evaluation.json to compare with (docs/classifier/evaluation/)")
    p.add_argument("--store", nargs="?", const="", metavar="URL",
                   help="record the windows of the --store-asset nodes in the store's asset history (URL: "
                        "EPG_DATABASE_URL, else the SQLite file in EPG_DATA_DIR)")
    p.add_argument("--store-asset", action="append", metavar="[NODE=]ID", default=[],
                   help="node NODE's windows into registered asset ID's history (its machine data for them); "
                        "repeatable; a bare ID for the one --asset-id")


def _add_monitor(sub) -> None:
    p = sub.add_parser("monitor", help="classify the waveform streams of a live CAN bus",
                       description="Reads meter and waveform frames (monitor/ingest/epg.dbc) from a python-can bus "
                                   "opened for CAN FD, reassembles windows per asset, classifies them and sends "
                                   "each verdict back as an EPG_Verdict frame. Without --bus, python-can's own "
                                   "configuration (can.rc, CAN_INTERFACE/CAN_CHANNEL) names the bus.")
    p.add_argument("--bus", metavar="IFACE:CHANNEL", help="python-can interface and channel, e.g. socketcan:vcan0")
    p.add_argument("--bitrate", type=int, help="nominal bitrate (bit/s), for interfaces that set it")
    p.add_argument("--data-bitrate", type=int, help="CAN FD data-phase bitrate (bit/s), for interfaces that set it")
    p.add_argument("--no-verdict", action="store_true", help="do not send verdict frames")
    p.add_argument("--stats", type=float, metavar="N",
                   help="print the counters every N s (0, only at the end; EPG_CAN_STATS_EVERY_S)")
    p.add_argument("--metrics-port", type=int, metavar="PORT", help="serve the counters for Prometheus on PORT")
    _common(p)
    p.set_defaults(func=_monitor)


def _add_replay(sub) -> None:
    p = sub.add_parser("replay", help="classify the waveform streams of a recorded CAN log",
                       description="The same ingestion as epg monitor, on a log python-can reads (.asc .blf .log "
                                   ".trc .csv; .mf4 with the mf4 extra); a summary of frames, skips, windows and "
                                   "regimes over time. Sample logs: monitor/ingest/samples/.")
    p.add_argument("log", type=Path)
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--fast", action="store_true", help="as fast as possible (the default)")
    pace.add_argument("--realtime", action="store_true", help="at the recorded pace (MessageSync)")
    pace.add_argument("--speed", type=float, metavar="X", help="X times the recorded pace")
    p.add_argument("--skip", type=float, metavar="S",
                   help="paced: skip silences longer than S s, and say so (5; EPG_CAN_SKIP_S)")
    _common(p)
    p.set_defaults(func=_replay)


def _ingestion(args: argparse.Namespace, settings, source: str):
    """The ingestion for the arguments, the model hash for the verdict frames and the history's writer (None
    without --store; closed by the caller, which writes what it holds)."""
    from monitor.cli import model_card_only, served_model
    from monitor.ingest.ingestion import Ingestion, LocalClassifier
    from monitor.serving import card_version
    from sim.asset import Asset
    from sim.presets import get_preset

    if args.service:
        from monitor.remote import RemoteClassifier  # httpx, only when classifying through a service

        card = model_card_only(args.model)
        classify = RemoteClassifier(args.service).classify
    else:
        served = served_model(args.model)
        card, classify = served.card, LocalClassifier(served)
    for a in args.asset_id or ():
        if not 0 <= a <= 15:
            raise ParameterError(f"--asset-id {a}: node ids are 0-15")
    hop = settings.hop_s if args.hop is None else args.hop
    if not hop > 0:
        raise ParameterError(f"--hop must be positive, got {hop}")
    asset = Asset.from_preset(get_preset(args.preset)) if args.preset else Asset.from_dict(card["asset"])
    ingestion = Ingestion(classify, asset, model_fs_hz=card["sample_rate_hz"], window_s=card["window_s"],
                          hop_s=hop, nodes=set(args.asset_id) if args.asset_id else None)
    writer = None
    if args.store is not None or args.store_asset:
        from monitor.ingest.recorder import parse_mapping, recorder

        mapping = parse_mapping(args.store_asset, args.asset_id)
        if not mapping:
            raise ParameterError("--store: name the nodes to record with --store-asset NODE=ID")
        ingestion.on_result, ingestion.assets = recorder(args.store or None, mapping, source=source,
                                                         window_s=card["window_s"], model_version=card_version(card),
                                                         stats=ingestion.stats)
        writer = ingestion.on_result.writer
    return ingestion, card.get("model_hash", ""), writer


def line(result: dict) -> str:
    """One log line per window."""
    head = f"asset {result['asset']} window {result['window']} t {result['t_start_s']:.3f} s: "
    p = result["prediction"]
    if result.get("error"):
        return head + f"error: {result['error']}"
    if p is None:
        return (head + "refused: " + "; ".join(f"{r['code']}: {r['message']}" for r in result["refused"])
                + _verdict_text(result.get("verdict")))
    prob = p["probabilities"].get(p["label"])
    extra = f" p {prob:.2f}" if prob is not None else ""
    period = f" period {p['period']}" if p.get("period") else ""
    reasons = "" if p["status"] == "classified" else " (" + "; ".join(r["code"] for r in p["reasons"]) + ")"
    return head + f"{p['label']} {p['status']}{extra}{period}{reasons}" + _verdict_text(result.get("verdict"))


def _verdict_text(v: dict | None) -> str:
    """The asset's sequential verdict after a window (monitor.sequential), as a line's tail."""
    if not v:
        return ""
    if v["verdict"] is None:
        return f"; evidence: no confident verdict after {v['windows']} windows"
    change = v["change"]
    if change is not None:
        return (f"; CHANGE {change['from']} -> {change['to']} at {change['t_s']:.2f} s "
                f"(confident after {v['confident_after_s']:.1f} s)")
    return f"; verdict {v['verdict']} (confident after {v['confident_after_s']:.1f} s)"


def _replay(args: argparse.Namespace) -> int:
    from monitor.ingest.replay import replay

    if args.speed is not None and not args.speed > 0:
        raise ParameterError(f"--speed must be positive, got {args.speed}")
    settings = _settings()
    skip = settings.skip_s if args.skip is None else args.skip
    if not skip > 0:
        raise ParameterError(f"--skip must be positive, got {skip}")
    _read_truth(args)
    ingestion, _, writer = _ingestion(args, settings, "replay")
    speed = 1.0 if args.realtime else args.speed
    try:
        s = replay(args.log, ingestion, speed=speed, skip_s=skip)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None
    finally:
        if writer is not None:
            writer.close()
    s = {**s, **ingestion.stats.snapshot()}  # the store's counts, written by now
    if args.json:
        print(json.dumps(s, indent=1, default=float))
        _print_score(args, s["results"], ingestion.window_s)  # with --truth, one more JSON line, as the monitor's
        return 0
    for r in s["results"]:
        print(line(r))
    print(f"{s['log']}: {s['frames']} frames in {s['wall_s']:.2f} s")
    for key in ("skipped", "windows", "regimes", "events"):
        if s[key]:
            print(f"{key}: " + ", ".join(f"{k} {v}" for k, v in sorted(s[key].items())))
    for g in s["silences_skipped"]:
        print(f"silence of {g['silence_s']:.1f} s skipped after t = {g['after_s']:.3f} s")
    for t in s["timeline"]:
        print(f"asset {t['asset']}: {t['from_s']:.2f}-{t['to_s']:.2f} s {t['label']} ({t['windows']} windows)")
    if "read_error" in s:
        print(f"the log ends unreadable: {s['read_error']}")
    _print_score(args, s["results"], ingestion.window_s)
    return 0


def _read_truth(args: argparse.Namespace):
    """The ``--truth`` timeline, checked before any frame is read (a bad file is exit 2 at once)."""
    if args.truth is None:
        return None
    from monitor.ingest.scoring import read_timeline

    return read_timeline(args.truth)


def _print_score(args: argparse.Namespace, results: list[dict], window_s: float) -> None:
    """With ``--truth``: the windows scored per stretch, and the sequential verdicts' delays and false changes (the
    timeline read again: a live sensor writes its last labels when it ends)."""
    if args.truth is None:
        return
    from monitor.ingest.scoring import lines, read_timeline, score, verdict_lines, verdict_score

    timeline = read_timeline(args.truth)
    s = score(results, timeline, window_s, args.evaluation)
    v = verdict_score(results, timeline)
    if args.json:
        print(json.dumps({"score": s, "verdict": v}, default=float))
    else:
        print("\n".join(lines(s) + verdict_lines(v)))


def _monitor(args: argparse.Namespace) -> int:
    import can

    from monitor.ingest.bus import bus_factory
    from monitor.ingest.live import Monitor
    from monitor.ingest.stats import serve_metrics

    results: list[dict] = []

    def emit(result: dict) -> None:
        if args.truth is not None:
            results.append(result)
        print(json.dumps(result, default=float) if args.json else line(result), flush=True)

    settings = _settings()
    if args.stats is not None:
        if args.stats < 0:
            raise ParameterError(f"--stats must be 0 or more seconds, got {args.stats}")
        settings = settings.model_copy(update={"stats_every_s": args.stats})
    if args.truth is not None and not args.truth.parent.is_dir():
        raise ParameterError(f"--truth {args.truth}: no such folder")
    ingestion, model_hash, writer = _ingestion(args, settings, "can")
    if hasattr(ingestion.classify, "warm_up"):
        ingestion.classify.warm_up(ingestion.asset)
    kwargs = {k: v for k, v in (("bitrate", args.bitrate), ("data_bitrate", args.data_bitrate)) if v}
    open_bus = bus_factory(args.bus, **kwargs)
    monitor = Monitor(open_bus, ingestion, settings, emit=emit, model_hash=None if args.no_verdict else model_hash,
                      stats_line=lambda s: print(f"stats: {s}", file=sys.stderr, flush=True))
    try:
        monitor.bus = open_bus()  # the first opening's error is the user's: a bad --bus is exit 2
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise ParameterError(f"--bus {args.bus or '(python-can configuration)'}: cannot open ({exc})") from None
    monitor.bus.shutdown()
    monitor.bus = None
    if args.metrics_port is not None:
        serve_metrics(ingestion.stats, args.metrics_port, settings.metrics_addr)
    interrupted = _stop_on_signals(monitor.stop_event)
    try:
        monitor.run()
    finally:
        interrupted.restore()
        if writer is not None:
            writer.close()
        print(f"stats: {ingestion.stats.line()}", file=sys.stderr, flush=True)
    try:
        _print_score(args, results, ingestion.window_s)
    except ParameterError as exc:  # the windows are published; a timeline that never came is said, not an exit 2
        print(f"epg monitor: no score: {exc}", file=sys.stderr)
    if interrupted.signalled:
        raise KeyboardInterrupt  # the face's exit 130, after the clean stop
    return 0


def _add_sensor(sub) -> None:
    from sim.cli.options import add_op_flags

    p = sub.add_parser("sensor", help="a virtual ammeter/voltmeter: a simulated machine streamed onto a CAN bus",
                       description="Simulates an operating point or a scenario (--scenario: a shipped name, "
                                   "or a .json/.yaml file; docs/scenarios.md), measures it with the sensor model "
                                   "(anti-alias filter, noise at --snr-db, 16-bit ADC at ±100 A / ±1000 V) and "
                                   "sends the meter frames and waveform blocks of monitor/ingest/epg.dbc in real "
                                   "time (or --speed X), the simulation running ahead in a worker process. "
                                   "--truth writes the ground-truth timeline (each stretch's label from the "
                                   "simulator's labeller) that epg monitor/replay --truth score against. The meter "
                                   "frames' GearTemperature is EPG_AMBIENT_TEMPERATURE_C (20 °C) plus each "
                                   "stretch's temperature rise: what epg monitor --store subtracts again.")
    p.add_argument("--bus", metavar="IFACE:CHANNEL", help="python-can interface and channel, e.g. socketcan:vcan0 "
                                                          "(default: python-can's configuration)")
    fd = p.add_mutually_exclusive_group()
    fd.add_argument("--fd", dest="fd", action="store_true", default=True, help="CAN FD blocks, 31 samples (default)")
    fd.add_argument("--classic", dest="fd", action="store_false", help="classic CAN blocks, 3 samples")
    p.add_argument("--channels", choices=("phase-a", "currents", "all"), default="all",
                   help="phase a alone, three currents, or currents and line voltages (all)")
    p.add_argument("--node", type=int, default=1, help="the asset's node id, 0-15 (1)")
    p.add_argument("--scenario", metavar="NAME|FILE",
                   help="a scenario instead of the operating-point flags (shipped: ramp-current, wear-drift, hot-gear)")
    add_op_flags(p)
    p.add_argument("--speed", type=float, default=1.0, metavar="X", help="X times real time (1)")
    p.add_argument("--duration", type=float, metavar="S",
                   help="stop after S s of stream (default: the scenario's length; an operating point: 3600 s)")
    p.add_argument("--lead", type=float, metavar="S",
                   help="seconds of stream made before sending starts (2; more on a host too loaded for the solver "
                        "to keep up: the clock then slips, and a pause is a gap to a monitor)")
    p.add_argument("--lead-in", type=float, default=0.0, metavar="S",
                   help="seconds of the scenario simulated and measured before the first frame, never sent (the "
                        "start's transient off the bus; the timeline's lead_in_s; part of --duration)")
    p.add_argument("--snr-db", type=float, default=70.0, metavar="DB",
                   help="the sensor's SNR, fundamental over broadband noise (70)")
    p.add_argument("--truth", type=Path, metavar="TIMELINE.json", help="write the ground-truth timeline here")
    p.add_argument("--no-labels", action="store_true",
                   help="do not label the stretches (no labeller process; the timeline has no truths)")
    p.add_argument("--quiet", action="store_true", help="no line per stretch label")
    p.set_defaults(func=_sensor)


def _sensor_scenario(args: argparse.Namespace):
    """The scenario: ``--scenario`` (``--seed`` overriding its seed), or the operating-point flags as one stretch
    of ``--duration`` (an hour by default: stop it with Ctrl-C)."""
    from dataclasses import replace

    from sim.cli.options import op_from_args
    from sim.params import OperatingPoint
    from sim.presets import DEFAULT_PRESET
    from sim.scenario import MAX_STRETCH_S, Scenario, Stretch, load_scenario

    op = op_from_args(args, {})
    if args.scenario:
        if op != OperatingPoint() or args.preset:
            raise ParameterError("--scenario and the operating-point flags exclude each other (the scenario's "
                                 "file holds its points and preset)")
        scenario = load_scenario(args.scenario)
        return scenario if args.seed is None else replace(scenario, seed=args.seed)
    duration = MAX_STRETCH_S if args.duration is None else min(args.duration, MAX_STRETCH_S)
    return Scenario("operating point", (Stretch(duration),), args.preset or DEFAULT_PRESET, args.seed or 0, op)


def _sensor(args: argparse.Namespace) -> int:
    from dataclasses import replace

    import can

    from monitor.cli import load_settings
    from monitor.ingest.bus import bus_factory
    from monitor.ingest.codec import CHANNEL_SETS
    from monitor.ingest.sensor import DEFAULT_SENSOR, ScenarioSender, write_timeline
    from monitor.store.settings import StoreSettings

    if args.duration is not None and not args.duration > 0:
        raise ParameterError(f"--duration must be positive, got {args.duration}")
    if not args.speed > 0:
        raise ParameterError(f"--speed must be positive, got {args.speed}")
    scenario = _sensor_scenario(args)
    if args.truth is not None and not args.truth.parent.is_dir():
        raise ParameterError(f"--truth {args.truth}: no such folder")
    sensor = replace(DEFAULT_SENSOR, current_snr_db=args.snr_db, voltage_snr_db=args.snr_db)
    ambient_c = load_settings(StoreSettings, "EPG_").ambient_temperature_c  # what the monitor subtracts again
    channels = {"phase-a": 0b000001, "currents": 0b000111, "all": 0b111111}[args.channels]
    try:
        bus = bus_factory(args.bus)()
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise ParameterError(f"--bus {args.bus or '(python-can configuration)'}: cannot open ({exc})") from None

    def on_truth(t: dict) -> None:
        if not args.quiet:
            held = t.get("holds_from_s")
            what = t.get("error") or (f"{t['regime']}{' ' + str(t['period']) if t.get('period') else ''}, holds "
                                      f"from {'never' if held is None else f'{held:.2f} s'}")
            print(f"stretch {t['index'] + 1}: {what}", flush=True)
        if args.truth is not None:
            write_timeline(sender.timeline(), args.truth)

    sender = ScenarioSender(bus, scenario, sensor=sensor, node=args.node, fd=args.fd, channels=channels,
                            speed=args.speed, until_s=args.duration, truth=not args.no_labels,
                            seed=scenario.seed, lead_s=args.lead, lead_in_s=args.lead_in, on_truth=on_truth,
                            ambient_c=ambient_c)
    print(f"epg sensor: {scenario.name!r} ({len(scenario.stretches)} stretches, "
          f"{sender.timeline()['duration_s']:g} s) as node {args.node} on {args.bus or 'the configured bus'}, "
          f"{'CAN FD' if args.fd else 'classic CAN'}, {CHANNEL_SETS[channels]}, {args.speed:g} x real time",
          flush=True)
    interrupted = _stop_on_signals(sender.stop_event)
    try:
        stats = sender.run()
    finally:
        interrupted.restore()
        bus.shutdown()
        if args.truth is not None and sender.wall_start_s is not None:
            write_timeline(sender.timeline(), args.truth)
    busy = stats["sending_s"]
    rate = stats["frames"] / busy if busy else 0.0
    pace = stats["stream_s"] / busy if busy else 0.0
    slips = sum(s["wall_s"] for s in sender.slips)
    print(f"sent {stats['frames']} frames ({stats['send_failures']} failed): {stats['stream_s']:.2f} s of stream in "
          f"{busy:.2f} s from the clock's start ({rate:.0f} frames/s, {pace:.2f} x real time; {stats['wall_s']:.1f} s "
          f"in all); clock slips {len(sender.slips)} ({slips:.2f} s), latest frame {stats['max_late_s'] * 1e3:.1f} ms "
          "late", flush=True)
    if sender.error:
        from sim.params import SolverFailure

        raise SolverFailure(f"the stream ended early: {sender.error}")
    if interrupted.signalled:
        raise KeyboardInterrupt
    return 0


def _add_record(sub) -> None:
    p = sub.add_parser("record", help="record what a CAN bus carries to a log file",
                       description="Writes every frame heard with python-can's Logger (the format from the suffix: "
                                   ".blf .asc .log .trc .csv, .mf4 with the mf4 extra) until --duration or "
                                   "SIGTERM/Ctrl-C, then prints the counts.")
    p.add_argument("--bus", metavar="IFACE:CHANNEL", help="python-can interface and channel, e.g. socketcan:vcan0")
    p.add_argument("--out", type=Path, required=True, metavar="LOG", help="the log file")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S s (default: until stopped)")
    p.add_argument("--idle", type=float, metavar="S",
                   help="stop once the bus has been silent for S s after the first frame")
    p.set_defaults(func=_record)


def _record(args: argparse.Namespace) -> int:
    import can

    from monitor.ingest.bus import bus_factory
    from monitor.ingest.record import record

    for name in ("duration", "idle"):
        value = getattr(args, name)
        if value is not None and not value > 0:
            raise ParameterError(f"--{name} must be positive, got {value}")
    if not args.out.parent.is_dir():
        raise ParameterError(f"--out {args.out}: no such folder")
    try:
        bus = bus_factory(args.bus)()
    except (can.CanError, OSError, ValueError, ImportError) as exc:
        raise ParameterError(f"--bus {args.bus or '(python-can configuration)'}: cannot open ({exc})") from None
    stop = threading.Event()
    interrupted = _stop_on_signals(stop)
    try:
        counts = record(bus, args.out, stop, duration_s=args.duration, idle_s=args.idle)
    except ValueError as exc:
        raise ParameterError(f"--out {args.out}: {exc}") from None
    finally:
        interrupted.restore()
        bus.shutdown()
    print(f"{args.out}: " + ", ".join(f"{k} {v}" for k, v in counts.items()), flush=True)
    if interrupted.signalled:
        raise KeyboardInterrupt
    return 0


class _stop_on_signals:
    """SIGTERM and SIGINT set ``event`` (so the monitor stops between batches, cleanly) while installed."""

    def __init__(self, event: threading.Event) -> None:
        self.signalled = False
        self._main = threading.current_thread() is threading.main_thread()
        self._previous = {}
        if self._main:
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, self._handle(event))

    def _handle(self, event: threading.Event):
        def handler(signum, frame) -> None:
            self.signalled = True
            event.set()
        return handler

    def restore(self) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)
