"""An asset's advice, wear prognosis and findings from what the store holds (the service's ``/v1/assets/{id}/advice``,
``/prognosis``, ``/findings`` and the review after each reading or classification; each function works in the
caller's session).

The readings the advice rests on are the newest of each meter (:func:`monitor.store.readings.latest`); a stator
current or a voltage no meter reading gave comes from the newest classified window's operating estimates. The wear
is the prognosis's depth: the last wear reading (0 µm without one) plus the Archard wear of the running hours
recorded since — the estimated wear the advice needs. The temperature has no stand-in: without a temperature
reading there is no advice.
"""

from __future__ import annotations

from datetime import datetime

import sqlalchemy as sa
from sqlalchemy.orm import Session

from monitor.advice import Advice, Readings, advise
from monitor.atlas import Atlas
from monitor.findings import KINDS, State, Window, new_findings
from monitor.prognosis import Prognosis, Sample, prognosis
from monitor.store import assets
from monitor.store import readings as store_readings
from monitor.store.tables import ClassificationRow, FindingRow
from sim.params import ParameterError
from sim.presets import get_preset

#: The classified windows the findings look back over.
RECENT_WINDOWS = 20


class NotAssessable(ValueError):
    """The asset cannot be advised: a missing reading or an atlas for another machine (the message says which)."""


def _preset_name(row) -> str:
    name = row.spec.get("preset")
    if name is None:
        raise NotAssessable(f"asset {row.id!r} was registered with its own machine data, not a preset: the atlas "
                            "holds a preset's regimes (register it with one, or compute an atlas for it)")
    return name


def asset_prognosis(session: Session, asset_id: str, *, threshold_um: float) -> Prognosis:
    row = assets.get_asset(session, asset_id)
    latest = store_readings.latest(session, asset_id)
    c = ClassificationRow
    rows = session.execute(sa.select(c.time, c.current_rms_a, c.voltage_rms_v).where(
        c.asset_id == asset_id, c.current_rms_a.is_not(None)).order_by(c.time, c.id)).all()
    rated = assets.machine(row).motor.rated_voltage_v
    samples = [Sample(t, i, v if v is not None else rated) for t, i, v in rows]
    return prognosis(assets.machine(row), _preset_name(row), samples, wear_um=latest.get("wear_um", 0.0),
                     wear_time=latest.get("wear_um_time"), threshold_um=threshold_um)


def asset_advice(session: Session, asset_id: str, atlas: Atlas, *, threshold_um: float,
                 wear: Prognosis | None = None) -> Advice:
    """The advice at the asset's latest readings (see the module for the stand-ins)."""
    row = assets.get_asset(session, asset_id)
    try:
        atlas.check_preset(get_preset(_preset_name(row)))
    except ParameterError as exc:
        raise NotAssessable(str(exc)) from None
    latest = store_readings.latest(session, asset_id)
    c = ClassificationRow
    est = session.execute(sa.select(c.current_rms_a, c.voltage_rms_v).where(
        c.asset_id == asset_id, c.current_rms_a.is_not(None)).order_by(c.time.desc(), c.id.desc()).limit(1)).first()
    current = latest.get("stator_current_a") or ([est[0]] if est else None)
    if not current:
        raise NotAssessable(f"asset {asset_id!r} has no stator current yet: POST /v1/assets/{asset_id}/readings or "
                            "classify one of its windows")
    if "temperature_rise_c" not in latest:
        raise NotAssessable(f"asset {asset_id!r} has no temperature reading: POST /v1/assets/{asset_id}/readings "
                            "with temperature_rise_c")
    voltage = latest.get("voltage_v") or (est[1] if est and est[1] is not None else None) or \
        assets.machine(row).motor.rated_voltage_v
    wear_um = (wear or asset_prognosis(session, asset_id, threshold_um=threshold_um)).depth_um
    return advise(atlas, assets.machine(row), Readings(voltage_v=voltage, temperature_rise_c=latest[
        "temperature_rise_c"], wear_um=wear_um, stator_current_a=tuple(current)))


def review(session: Session, asset_id: str, atlas: Atlas | None, *, now: datetime, horizon_h: float,
           threshold_um: float) -> list[FindingRow]:
    """Bring the asset's findings up to date with its state at ``now``; the rows written (for delivery)."""
    c = ClassificationRow
    recent = list(session.scalars(sa.select(c).where(c.asset_id == asset_id).order_by(
        c.time.desc(), c.id.desc()).limit(RECENT_WINDOWS)))[::-1]
    windows = [Window(r.time, r.status, r.regime, r.outside_training_range) for r in recent]
    try:
        wear = asset_prognosis(session, asset_id, threshold_um=threshold_um)
    except NotAssessable:
        wear = None
    advice = None
    if atlas is not None:
        try:
            advice = asset_advice(session, asset_id, atlas, threshold_um=threshold_um, wear=wear)
        except NotAssessable:
            advice = None
    state = State(now, windows, advice, wear, horizon_h)
    last = {}
    for kind in KINDS:
        rows = store_readings.findings(session, asset_id, limit=1, kinds=[kind])
        if rows:
            last[kind] = (rows[0].severity, rows[0].evidence.get("condition"))
    return [store_readings.add_finding(session, asset_id, f.to_row()) for f in new_findings(state, last)]
