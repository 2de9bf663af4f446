"""``epg demo``: the whole product in one command, on embedded defaults, with nothing to configure.

The service (a real ``epg serve`` on loopback) with its SQLite store in the demo's folder; one registered asset
per shipped scenario; the virtual ammeter/voltmeter (:class:`monitor.ingest.sensor.ScenarioSender`) streaming
each scenario onto one python-can ``virtual`` bus as its own node; the CAN monitor
(:class:`monitor.ingest.live.Monitor`) classifying every window through the service's REST API
(:class:`monitor.remote.RemoteClassifier`) and recording it in the asset's history (the store's own writer, as
``epg monitor --store`` does); then the windows scored against the simulator's labels
(:func:`monitor.ingest.scoring.score`) and ``report.html`` written (:mod:`epg.report`). Every part is the one a
user would run by hand: nothing here classifies, decodes or stores on its own.
"""

from __future__ import annotations

import argparse
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

#: (asset id, shipped scenario, node id on the bus)
PLAN = (("gearbox-ramp", "ramp-current", 1), ("gearbox-worn", "wear-drift", 2), ("gearbox-hot", "hot-gear", 3))
DEFAULT_OUT = Path("epg-demo")
DEFAULT_SPEED = 2.0
HOP_S = 0.5


def add_commands(sub) -> None:
    """Register ``demo`` on ``sub`` (an argparse subparsers action)."""
    p = sub.add_parser("demo", help="the whole product in one command: service, virtual sensors, CAN monitor, report",
                       description="Start the REST service with its SQLite store in --out, stream the shipped "
                                   "scenarios (a current ramp across the paper's regimes, a worn gear, a hot gear) "
                                   "from virtual ammeters/voltmeters over python-can's virtual bus, classify every "
                                   "window through the service's REST API into each asset's history, and write "
                                   "report.html: regime over time against the simulator's own labels, spectra "
                                   "with the lines that decided, the stored history, the agreement table.")
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"the demo's folder (./{DEFAULT_OUT})")
    p.add_argument("--speed", type=float, default=DEFAULT_SPEED,
                   help=f"stream the scenarios this many times faster than real time ({DEFAULT_SPEED:g})")
    p.add_argument("--scenario", action="append", metavar="NAME|FILE",
                   help="stream these scenarios instead (a shipped name or a JSON/YAML file, docs/scenarios.md; "
                        "repeatable, up to 15), each as asset epg-<name>")
    p.add_argument("--serve", action="store_true", help="keep the service running at the end (Ctrl-C stops it)")
    p.add_argument("--port", type=int, help="the service's port (a free one)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_demo)


@dataclass
class _Keeper:
    """The monitor's classify callable: the service's answer, and the last window of each asset's stretch kept
    for the report's spectra (the monitor calls it, then publishes the result, on one thread)."""

    classify: object
    last: object = None
    kept: dict = field(default_factory=dict)  # (node, stretch index) -> (result, window)

    def __call__(self, window):
        self.last = window
        return self.classify(window)


def _demo(args: argparse.Namespace) -> int:
    from sim.params import ParameterError

    if not args.speed > 0:
        raise ParameterError(f"--speed must be positive, got {args.speed}")
    t0 = time.monotonic()
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    report, summary, service = _run(out, args)
    for line in summary:
        print(line)
    print(f"report: {report}  ({time.monotonic() - t0:.0f} s in all)")
    try:
        if args.serve:
            print(f"the service runs at {service.url} (dashboard at {service.url}/, API docs at {service.url}/docs); "
                  "Ctrl-C stops it")
            while service.proc.poll() is None:
                time.sleep(0.5)
    finally:
        service.stop()
    return 0


def _run(out: Path, args: argparse.Namespace):
    import can
    import httpx
    from tqdm import tqdm

    from epg.report import AssetReport, write_report
    from monitor.ingest.bus import bus_factory
    from monitor.ingest.ingestion import Ingestion
    from monitor.ingest.live import Monitor
    from monitor.ingest.recorder import recorder
    from monitor.ingest.scoring import score
    from monitor.ingest.sensor import ScenarioSender
    from monitor.ingest.settings import IngestSettings
    from monitor.model_card import read_card
    from monitor.models import DEFAULT_MODEL
    from monitor.remote import RemoteClassifier
    from monitor.serving import card_path, card_version, warm_up_window
    from monitor.store import db
    from service.process import ServiceProcess
    from sim.asset import Asset
    from sim.params import ParameterError
    from sim.scenario import load_scenario

    if args.scenario:
        if len(args.scenario) > 15:
            raise ParameterError(f"--scenario: at most 15 (one node id each), got {len(args.scenario)}")
        loaded = [load_scenario(spec) for spec in args.scenario]
        scenarios = [(f"epg-{sc.name}", sc, node) for node, sc in enumerate(loaded, 1)]
        if len({a for a, *_ in scenarios}) < len(scenarios):
            raise ParameterError("--scenario: two scenarios share a name (each is an asset of its own)")
    else:
        scenarios = [(asset_id, load_scenario(name), node) for asset_id, name, node in PLAN]
    card = read_card(card_path(DEFAULT_MODEL))
    window_s = card["window_s"]
    service = ServiceProcess(out, port=args.port, log_path=out / "service.log").start()
    try:
        with httpx.Client(base_url=service.url, timeout=30) as client:
            for asset_id, scenario, _node in scenarios:
                r = client.put(f"/v1/assets/{asset_id}", json={
                    "preset": scenario.preset, "description": f"epg demo: the {scenario.name} scenario"})
                if r.status_code not in (200, 201):
                    raise ParameterError(f"asset {asset_id} (scenario {scenario.name}): the service refused it: "
                                         f"{r.status_code} {r.text[:300]}")
        channel = f"epg-demo-{os.getpid()}"
        asset = Asset.from_dict(card["asset"])
        with RemoteClassifier(service.url, timeout_s=600) as first:  # the service's first call compiles: before
            first.classify(warm_up_window(asset, card["sample_rate_hz"], window_s))  # the stream, not during it
        remote = RemoteClassifier(service.url)
        keeper = _Keeper(remote.classify)
        ingestion = Ingestion(keeper, asset, model_fs_hz=card["sample_rate_hz"],
                              window_s=window_s, hop_s=HOP_S, nodes={node for *_, node in scenarios})
        on_result, ingestion.assets = recorder(db.default_url(out), {node: a for a, _, node in scenarios}, source="can",
                                               window_s=window_s, model_version=card_version(card),
                                               stats=ingestion.stats)
        results: list[dict] = []
        monitor = Monitor(bus_factory(f"virtual:{channel}"), ingestion, IngestSettings(hop_s=HOP_S),
                          emit=results.append, model_hash=card.get("model_hash", ""), stats_line=lambda _: None)

        def publish(result: dict) -> None:
            on_result(result)
            keeper.kept[result["asset"]] = keeper.kept.get(result["asset"], []) + [(result, keeper.last)]

        ingestion.on_result = publish
        thread = threading.Thread(target=monitor.run, name="epg-demo-monitor", daemon=True)
        thread.start()
        buses = [can.Bus(interface="virtual", channel=channel, fd=True) for _ in scenarios]
        senders = [ScenarioSender(bus, scenario, node=node, speed=args.speed).start()
                   for bus, (_, scenario, node) in zip(buses, scenarios, strict=True)]
        total_s = sum(s.scenario.duration_s for s in senders)
        with tqdm(total=round(total_s), unit="s", desc="streaming scenario time",
                  disable=True if args.quiet else None) as bar:  # None: no bar on a non-terminal (a CI log)
            while not all(s.join(0.25) for s in senders):
                bar.n = min(round(sum(s.stats["stream_s"] for s in senders)), bar.total)
                bar.set_postfix(windows=len(results))
                bar.refresh()
            bar.n = bar.total
            bar.refresh()
        time.sleep(0.5)  # the last blocks through the notifier
        monitor.stop_event.set()
        thread.join(600)  # the monitor's clean stop: the queued frames ingested, their windows classified
        if thread.is_alive():
            raise RuntimeError("the CAN monitor did not stop within 600 s of the end of the stream")
        on_result.writer.close()
        for bus in buses:
            bus.shutdown()
        remote.close()
        failed = [s for s in senders if s.error]
        if failed:
            raise RuntimeError("; ".join(f"scenario {s.scenario.name}: {s.error}" for s in failed))
        reports = []
        with httpx.Client(base_url=service.url, timeout=30) as client:
            for (asset_id, scenario, node), sender in zip(scenarios, senders, strict=True):
                timeline = sender.timeline()
                mine = [r for r in results if r["asset"] == node]
                reports.append(AssetReport(
                    asset_id, scenario.name, timeline, _windows(mine), score(mine, timeline, window_s),
                    history=_history(client, asset_id), moments=_moments(asset_id, keeper.kept.get(node, []),
                                                                         timeline)))
        summary = _summary(reports, senders, results, ingestion.stats.line())
        return write_report(out, reports, window_s, summary), summary, service
    except BaseException:
        service.stop()
        raise


def _history(client, asset_id: str) -> list[dict]:
    """The asset's whole stored history, page by page, as the API gives it."""
    rows, cursor = [], None
    while True:
        r = client.get(f"/v1/assets/{asset_id}/history", params={"limit": 1000, **({"cursor": cursor} if cursor
                                                                                     else {})})
        r.raise_for_status()
        page = r.json()
        rows += page["items"]
        cursor = page["next_cursor"]
        if cursor is None:
            return rows


def _windows(results: list[dict]) -> list[tuple[float, str, str]]:
    from monitor.ingest.scoring import window_start_s

    out = []
    for r in results:
        p = r.get("prediction")
        out.append((window_start_s(r), p["label"] if p else "unknown",
                    p["status"] if p else "refused"))
    return out


def _moments(asset_id: str, kept: list, timeline: dict) -> list:
    """The spectrum of the last steady window of each stretch whose label is a regime (one per regime, the
    first stretch that has it): what the monitor saw there and the lines the features read."""
    import numpy as np

    from epg.report import Moment
    from monitor.analysis import current_spectrum, noise_floor_db, window_rows
    from monitor.features import DEFAULT_LINE_RATIOS, line_names
    from monitor.ingest.scoring import SCORED, window_start_s

    chosen, seen = [], set()
    for s in timeline["stretches"]:
        if s.get("regime") not in SCORED or s["regime"] in seen or s.get("holds_from_s") is None:
            continue
        inside = [(r, w) for r, w in kept if w is not None and r.get("prediction")
                  and s["holds_from_s"] <= window_start_s(r) <= s["end_s"] - 1.0]
        if not inside:
            continue
        seen.add(s["regime"])
        r, w = inside[-1]
        spec = current_spectrum(w, window_rows(w))
        level = 10 * np.log10(np.maximum(spec.power_rel.mean(axis=0), 1e-30))
        ev = r["prediction"].get("evidence") or {}
        f0, fm = ev.get("supply_frequency_hz"), ev.get("mesh_frequency_hz")
        lines_hz, lines_db = {}, {}
        if f0 and fm:
            for ratio in DEFAULT_LINE_RATIOS:
                for name, f in zip(line_names(ratio), (abs(f0 - ratio * fm), f0 + ratio * fm), strict=True):
                    if ev.get(name) is not None:
                        lines_hz[name], lines_db[name] = f, ev[name]
        chosen.append(Moment(asset_id, window_start_s(r), s["regime"],
                             r["prediction"]["label"], r["prediction"]["status"],
                             np.arange(level.size) * spec.df_hz, level, lines_hz, lines_db,
                             noise_floor_db(spec, w.fs_hz)))
    return chosen


def _summary(reports: list, senders: list, results: list[dict], counters: str) -> list[str]:
    lines = [f"{len(results)} windows classified through the service from {len(senders)} virtual sensors "
             f"({sum(s.stats['frames'] for s in senders)} CAN frames); monitor counters: {counters}"]
    for a in reports:
        t, e = a.score["total"], a.score.get("evaluate")
        agreement = "-" if t["agreement"] is None else f"{100 * t['agreement']:.1f} %"
        line = (f"{a.asset_id} ({a.scenario}): {t['windows']} windows, {t['covered']} steady and covered, "
                f"agreement with the simulator's labels {agreement}; {t['transient']} transient windows apart")
        if e is not None:
            line += (f"; epg evaluate at {e['snr']}: {100 * e['accuracy_covered']:.1f} % − 2 × "
                     f"{100 * e['bound_std']:.1f} % (folds {100 * e['accuracy_fold_std']:.1f} %, "
                     f"{e['windows']} windows {100 * e['windows_std']:.1f} %) = bound {100 * e['bound']:.1f} %"
                     + ("" if "holds" not in e else (" (holds)" if e["holds"] else " (does NOT hold)")))
        lines.append(line)
    return lines
