"""The CAN path writing the asset history: ``epg replay --store --store-asset`` puts every window of the mapped
nodes into their assets' histories (what the replay printed, window by window, with the analysis' spectrum), on
SQLite and PostgreSQL; bad store arguments are bad input; a live monitor whose store fails keeps classifying,
counts the errors and loses no verdict."""

from __future__ import annotations

import io
import json
import threading
import time
from contextlib import redirect_stdout
from datetime import timedelta

import can
import pytest
import sqlalchemy as sa
from can_streams import Kept, frames, ingestion, signals

from epg.cli import main as epg
from monitor.ingest.bus import bus_factory
from monitor.ingest.ingestion import Ingestion, LocalClassifier
from monitor.ingest.live import Monitor
from monitor.ingest.recorder import StoreRecorder, parse_mapping
from monitor.ingest.samples import LOGS
from monitor.ingest.sensor import ScenarioSender
from monitor.ingest.settings import IngestSettings
from monitor.model_card import read_card
from monitor.models import DEFAULT_MODEL
from monitor.serving import card_path, card_version, load_served
from monitor.store import assets, db, history, readings
from monitor.store.history import HistoryWriter, Retention
from monitor.store.settings import StoreSettings
from sim.params import ParameterError
from sim.scenario import Scenario, Stretch

FD6 = LOGS[0]


def _store(url: str, *ids: str):
    engine = db.engine_for(url)
    db.upgrade(engine)
    sessions = db.sessions(engine)
    with sessions.begin() as s:
        for i in ids:
            assets.put_asset(s, i, assets.preset_spec("paper"))
    return engine, sessions


@pytest.mark.db
@pytest.mark.slow
def test_replay_into_the_store_round_trip(store_url):
    engine, sessions = _store(store_url, "mill-1", "mill-2")
    out = io.StringIO()
    with redirect_stdout(out):
        assert epg(["replay", str(FD6), "--json", "--store", store_url, "--store-asset", "1=mill-1",
                    "--store-asset", "2=mill-2"]) == 0
    summary = json.loads(out.getvalue())
    assert summary["events"]["store_written"] == len(summary["results"]) == 4
    version = card_version(read_card(card_path(DEFAULT_MODEL)))
    with sessions() as s:
        for node, asset_id in ((1, "mill-1"), (2, "mill-2")):
            results = sorted((r for r in summary["results"] if r["asset"] == node), key=lambda r: r["window"])
            rows, _ = history.history(s, asset_id)
            assert [(r.regime, r.status) for r in rows] == [(x["prediction"]["label"], x["prediction"]["status"])
                                                           for x in results]
            assert {r.source for r in rows} == {"replay"} and {r.model_version for r in rows} == {version}
            # the log's own clock, placed at the replay's start: the windows 0.5 s (the hop) apart
            assert rows[1].time - rows[0].time == pytest.approx(timedelta(seconds=0.5), abs=timedelta(seconds=0.02))
            assert all(r.voltage_rms_v is not None and r.current_rms_a > 0 for r in rows)  # six channels: V measured
            spectrum = history.spectrum(s, asset_id)
            assert spectrum.time == rows[-1].time and 0 < len(spectrum.freq_hz) <= history.MAX_SPECTRUM_POINTS
            meters = [x["meters"] for x in results]  # the meter frames beside each window, as readings
            got = readings.readings(s, asset_id)
            assert [r.time for r in got] == [r.time for r in rows]
            assert [r.stator_current_a for r in got] == [[m[f"CurrentRms{p}"] for p in "ABC"] for m in meters]
            assert [r.temperature_rise_c for r in got] == pytest.approx([m["GearTemperature"] - 20.0 for m in meters])
    engine.dispose()


def test_bad_store_arguments_are_bad_input(tmp_path, capsys):
    url = f"sqlite:///{tmp_path / 'epg.sqlite'}"
    engine, _ = _store(url, "mill-1")
    engine.dispose()
    for argv, message in ((["--store", url], "--store-asset NODE=ID"),
                          (["--store", url, "--store-asset", "1=nobody"], "no asset 'nobody'"),
                          (["--store", url, "--store-asset", "16=mill-1"], "node ids are 0-15"),
                          (["--store", url, "--store-asset", "mill-1"], "exactly one --asset-id"),
                          (["--store", f"sqlite:///{tmp_path / 'new.sqlite'}", "--store-asset", "1=mill-1"],
                           "epg db upgrade")):
        assert epg(["replay", str(FD6), *argv]) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert parse_mapping(["mill-1"], [3]) == {3: "mill-1"}
    with pytest.raises(ParameterError, match="NODE must be"):
        parse_mapping(["x=mill-1"], None)


def test_a_failing_store_never_stops_the_bus_loop(tmp_path):
    engine, sessions = _store(f"sqlite:///{tmp_path / 'epg.sqlite'}", "mill-1")
    channel = f"epg-store-{time.monotonic_ns()}"
    results = []
    ing = ingestion(Kept())
    writer = HistoryWriter(sessions, Retention(), count=ing.stats.count)
    ing.on_result = StoreRecorder(writer, {1: "mill-1"}, source="can", window_s=1.0, model_version="v1")
    monitor = Monitor(bus_factory(f"virtual:{channel}"), ing, IngestSettings(), emit=results.append,
                      model_hash="fb381e22" + "0" * 56)
    messages = frames(signals(6.0), t0_s=time.time())
    with can.Bus(interface="virtual", channel=channel, fd=True) as sensor:
        thread = threading.Thread(target=monitor.run, daemon=True)
        thread.start()
        while monitor.bus is None:
            time.sleep(0.01)
        half = len(messages) // 2
        for m in messages[:half]:
            sensor.send(m)
        deadline = time.monotonic() + 30
        while ing.stats.snapshot()["events"].get("store_written", 0) < 1:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        with engine.begin() as c:  # the store breaks under the monitor
            c.execute(sa.text("ALTER TABLE classifications RENAME TO broken"))
        for m in messages[half:]:
            sensor.send(m)
        while ing.stats.snapshot()["events"].get("store_errors", 0) < 1:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        with engine.begin() as c:  # ... and comes back: what was queued meanwhile goes in
            c.execute(sa.text("ALTER TABLE broken RENAME TO classifications"))
        while len(results) < 9:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        monitor.stop_event.set()
        thread.join(30)
    writer.close()
    events = ing.stats.snapshot()["events"]
    assert events["verdicts_sent"] == len(results) and "store_dropped" not in events
    with sessions() as s:
        assert len(history.history(s, "mill-1", limit=100)[0]) == len(results) == events["store_written"]
    engine.dispose()


@pytest.mark.slow
def test_the_sensor_sends_each_stretch_temperature_and_the_monitor_stores_its_rise(tmp_path):
    """``epg sensor``'s meter frames carry the ambient plus each stretch's temperature rise; the CAN monitor's
    store, subtracting the same setting (EPG_AMBIENT_TEMPERATURE_C, 25 °C here), keeps the stretch's rise as each
    window's reading: a real virtual bus between a ScenarioSender and the live monitor with the shipped model."""
    settings = StoreSettings(data_dir=tmp_path, ambient_temperature_c=25.0)
    engine, sessions = _store(settings.store_url, "gear-1")
    served = load_served(DEFAULT_MODEL)
    ing = Ingestion(LocalClassifier(served), served.asset, model_fs_hz=served.sample_rate_hz,
                    window_s=served.window_s, hop_s=0.5)
    writer = HistoryWriter(sessions, Retention(), count=ing.stats.count)
    ing.on_result = StoreRecorder(writer, {1: "gear-1"}, source="can", window_s=served.window_s,
                                  model_version=served.version, ambient_c=settings.ambient_temperature_c)
    channel = f"epg-temperature-{time.monotonic_ns()}"
    results: list[dict] = []
    monitor = Monitor(bus_factory(f"virtual:{channel}"), ing, IngestSettings(), emit=results.append, model_hash=None)
    scenario = Scenario("warming", (Stretch(2.5, current_a=20.0, temperature_rise_c=30.0),
                                    Stretch(2.5, temperature_rise_c=70.0)))
    thread = threading.Thread(target=monitor.run, daemon=True)
    thread.start()
    while monitor.bus is None:
        time.sleep(0.01)
    with can.Bus(interface="virtual", channel=channel, fd=True) as tx:
        sender = ScenarioSender(tx, scenario, truth=False, speed=2.0, lead_s=scenario.duration_s + 1.0,
                                ambient_c=settings.ambient_temperature_c)
        sender.run()
    deadline = time.monotonic() + 30
    while len(results) < 8:  # 5 s of stream: windows of 1 s every 0.5 s
        assert time.monotonic() < deadline, (len(results), sender.error)
        time.sleep(0.05)
    monitor.stop_event.set()
    thread.join(30)
    writer.close()
    assert sender.error is None and sender.gear_temperature_c == [55.0, 95.0]
    with sessions() as s:
        rises = [r.temperature_rise_c for r in readings.readings(s, "gear-1")]
    engine.dispose()
    # each window's reading is the latest meter frame's: the first stretch's rise, then the second's (a window
    # ending at the change may have either)
    assert len(rises) == len(results) >= 8 and rises[0] == pytest.approx(30.0) and rises[-1] == pytest.approx(70.0)
    assert all(r == pytest.approx(30.0) or r == pytest.approx(70.0) for r in rises)
    assert rises == sorted(rises)
