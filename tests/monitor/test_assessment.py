"""Findings and the wear prognosis on scripted histories in a real store (SQLite): a ramp into chaos, a slow wear
drift, a temperature step — each must give the expected findings in order (monitor.assessment.review after each
reading and window, as the service does)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest
from scripted_atlas import write_scripted_atlas

from monitor import assessment
from monitor.atlas import Atlas
from monitor.prognosis import K_W_FACTOR, MAX_GAP_S, wear_rate_um_per_h
from monitor.store import assets, db, history
from monitor.store import readings as store_readings
from sim import motor as mot
from sim.presets import get_preset

MOTOR = get_preset("paper").motor
T0 = datetime(2026, 12, 1, tzinfo=UTC)


@pytest.fixture(scope="module")
def atlas(tmp_path_factory):
    return Atlas.load(write_scripted_atlas(tmp_path_factory.mktemp("atlas") / "atlas.parquet"))


@pytest.fixture
def store(tmp_path):
    engine = db.engine_for(f"sqlite:///{tmp_path / 'epg.sqlite'}")
    db.upgrade(engine)
    sessions = db.sessions(engine)
    with sessions.begin() as s:
        assets.put_asset(s, "gear-1", assets.preset_spec("paper"))
    yield sessions
    engine.dispose()


class Script:
    """Readings and windows in time order, each followed by a review; the findings as (kind, severity)."""

    def __init__(self, store, atlas, horizon_h: float = 100.0):
        """``horizon_h``: 100 h by default, so that the prognosis of new flanks (760 h at 30 A) is no finding."""
        self.store, self.atlas, self.horizon_h, self.t = store, atlas, horizon_h, T0

    def _review(self) -> None:
        with self.store.begin() as s:
            assessment.review(s, "gear-1", self.atlas, now=self.t, horizon_h=self.horizon_h, threshold_um=38.0)

    def reading(self, **values) -> None:
        with self.store.begin() as s:
            store_readings.add_reading(s, "gear-1", self.t, "rest", **values)
        self._review()

    def window(self, regime: str, current_a: float, *, status: str = "classified", step_s: float = 60.0,
               outside: dict | None = None) -> None:
        """A classified window at the knob I2' = ``current_a`` (its stator current at 380 V), ``step_s`` later;
        ``outside``: its features beyond the training range (None: not checked)."""
        self.t += timedelta(seconds=step_s)
        o = history.Observation(self.t, "rest", status, regime, None, [], "test",
                                current_rms_a=mot.stator_current_for_knob(MOTOR, current_a, 380.0), voltage_rms_v=380.0,
                                outside_training_range=outside)
        with self.store.begin() as s:
            history.record(s, "gear-1", [o], history.Retention(None, None))
        self._review()

    def findings(self) -> list:
        with self.store() as s:
            return store_readings.findings(s, "gear-1", limit=1000)[::-1]


@pytest.mark.slow  # the wear rate at five loads
def test_a_ramp_into_chaos(store, atlas):
    run = Script(store, atlas)
    run.reading(temperature_rise_c=50.0, wear_um=0.0, voltage_v=380.0)
    for current in (25, 30, 35, 40):
        run.window("periodic", current)
    for current in (45, 50, 50):
        run.window("chaotic", current)
    found = run.findings()
    assert [(f.kind, f.severity) for f in found] == [("regime_change", "warning")]
    f = found[0]
    assert f.evidence["regime"] == "chaotic" and f.time == run.t
    low, high = (round(mot.stator_current_for_knob(MOTOR, v, 380.0), 1) for v in (15.0, 45.0))
    assert f"stator currents {low}–{high} A" in f.recommendation


def test_a_temperature_step(store, atlas):
    run = Script(store, atlas)
    run.reading(temperature_rise_c=50.0, wear_um=0.0, voltage_v=380.0)
    for _ in range(3):
        run.window("periodic", 30)
    assert run.findings() == []
    run.reading(temperature_rise_c=100.0)  # the atlas now expects chaos, the spectra still say periodic
    for _ in range(3):
        run.window("periodic", 30)
    for _ in range(3):
        run.window("chaotic", 30)
    found = [(f.kind, f.severity, f.evidence["condition"]) for f in run.findings()]
    assert found == [("disagreement", "watch", "periodic/chaotic"), ("regime_change", "warning", "chaotic"),
                     ("disagreement", "normal", "clear")]


def test_a_slow_wear_drift(store, atlas):
    rate = wear_rate_um_per_h("paper", 30.0)
    horizon = 0.5 * 38.0 / rate  # new flanks: central 2 horizons, the band's early end 2/√10 of one
    run = Script(store, atlas, horizon_h=horizon)
    for wear in (0.0, 10.0, 25.0, 39.0):
        run.reading(temperature_rise_c=50.0, wear_um=wear, voltage_v=380.0)
        for _ in range(6):
            run.window("periodic", 30, step_s=MAX_GAP_S)
    found = run.findings()
    assert [(f.kind, f.severity) for f in found] == [("prognosis", "watch"), ("prognosis", "warning"),
                                                     ("prognosis", "alarm")]
    watch, warning, alarm = (f.evidence for f in found)
    assert watch["hours_to_threshold"] == pytest.approx(2 * horizon, rel=0.01)
    assert watch["band_hours"] == pytest.approx([2 * horizon / K_W_FACTOR, 2 * horizon * K_W_FACTOR], rel=0.01)
    assert warning["depth_um"] == pytest.approx(25.0 + rate * MAX_GAP_S / 3600, rel=1e-6)  # told at once
    assert alarm["hours_to_threshold"] == 0 and "replace the gear" in found[2].recommendation
    with store() as s:
        p = assessment.asset_prognosis(s, "gear-1", threshold_um=38.0)
    assert p.running_hours == pytest.approx(6 * MAX_GAP_S / 3600) and list(p.duty) == [30.0]  # from the reading on


def test_outside_the_envelope_is_told_and_cleared(store, atlas):
    run = Script(store, atlas)
    run.reading(temperature_rise_c=120.0, wear_um=0.0, voltage_v=380.0)
    run.window("periodic", 30)
    run.reading(temperature_rise_c=50.0)
    run.window("unknown", 30, status="implausible")
    run.window("periodic", 30)
    found = [(f.kind, f.severity, f.evidence["condition"]) for f in run.findings()]
    assert found == [("outside_envelope", "watch", "advice"), ("outside_envelope", "normal", "clear"),
                     ("outside_envelope", "watch", "window"), ("outside_envelope", "normal", "clear")]


def test_features_beyond_the_training_range(store, atlas):
    """Inside: nothing; one feature beyond for the settled windows: watch; several: warning, the features named with
    their values and ranges; back inside: cleared. Windows of a card without ranges (None) are no finding."""
    one = {"floor_noise_db": [-61.0, -140.0, -70.0]}
    several = {**one, "thd_db": [-10.0, -80.0, -20.0], "spectral_entropy": [0.99, 0.1, 0.9]}
    run = Script(store, atlas)
    run.reading(temperature_rise_c=50.0, wear_um=0.0, voltage_v=380.0)
    for outside in [{}, {}, {}, one, None, one, one, several, several, several, {}]:
        run.window("periodic", 30, outside=outside)
    found = [(f.kind, f.severity, f.evidence["condition"]) for f in run.findings()]
    assert found == [("outside_envelope", "watch", "features"), ("outside_envelope", "warning", "features"),
                     ("outside_envelope", "normal", "clear")]
    watch, warning = run.findings()[:2]
    assert watch.evidence["features"] == {"floor_noise_db": {"value": -61.0, "range": [-140.0, -70.0]}}
    assert set(warning.evidence["features"]) == set(several) and warning.evidence["percentiles"] == [0.5, 99.5]
    assert "floor_noise_db, thd_db, spectral_entropy lie beyond the training set's 0.5–99.5 % range" in \
        warning.recommendation


def test_an_old_card_gives_no_feature_finding(store, atlas):
    run = Script(store, atlas)
    run.reading(temperature_rise_c=50.0, wear_um=0.0, voltage_v=380.0)
    for _ in range(5):
        run.window("periodic", 30, outside=None)
    assert run.findings() == []


def test_advice_needs_a_temperature_and_a_preset(store, atlas):
    with store() as s:
        with pytest.raises(assessment.NotAssessable, match="no stator current"):
            assessment.asset_advice(s, "gear-1", atlas, threshold_um=38.0)
    with store.begin() as s:
        store_readings.add_reading(s, "gear-1", T0, "rest", stator_current_a=[12.0, 12.0, 12.0])
    with store() as s:
        with pytest.raises(assessment.NotAssessable, match="no temperature reading"):
            assessment.asset_advice(s, "gear-1", atlas, threshold_um=38.0)
    with store.begin() as s:
        store_readings.add_reading(s, "gear-1", T0 + timedelta(seconds=1), "rest", temperature_rise_c=50.0)
    with store() as s:
        a = assessment.asset_advice(s, "gear-1", atlas, threshold_um=38.0)
    assert a.status == "ok" and a.readings.wear_um == 0.0 and a.readings.voltage_v == 380.0


def test_an_undecided_atlas_point_is_no_disagreement(store, atlas):
    run = Script(store, atlas)
    run.reading(temperature_rise_c=50.0, wear_um=0.0, voltage_v=380.0)
    for _ in range(3):
        run.window("chaotic", 0)
    assert [(f.kind, f.severity) for f in run.findings()] == [("regime_change", "warning")]
