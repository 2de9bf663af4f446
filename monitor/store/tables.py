"""The store's tables. One schema for the service and the CAN monitor; columns carry SI units in their names.

Status and regime words are the classifier's own vocabulary (``Prediction.to_dict()``), stored verbatim.
"""

from __future__ import annotations

from datetime import datetime

import sqlalchemy as sa
from sqlalchemy.orm import Mapped, mapped_column

from monitor.store.db import Base, utc_now

#: an autoincrementing 64-bit key (SQLite autoincrements only INTEGER PRIMARY KEY)
BigId = sa.BigInteger().with_variant(sa.Integer, "sqlite")

JOB_STATES = ("queued", "running", "succeeded", "failed", "cancelled")
MODEL_STATES = ("registered", "archived")


class AssetRow(Base):
    """A machine a plant registered: ``spec`` is ``{"asset": sim.asset.Asset.to_dict(), "preset": name or None,
    "description": text or None}`` (:func:`monitor.store.assets.spec_of`); ``retention`` its history's own limits
    over the settings' (:class:`monitor.store.history.Retention`: only the keys it sets, ``max_age_days`` and
    ``max_windows``, a null one meaning no limit of that kind; None: the settings' both)."""

    __tablename__ = "assets"
    id: Mapped[str] = mapped_column(sa.String(64), primary_key=True)
    spec: Mapped[dict]
    retention: Mapped[dict | None]
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(default=utc_now, onupdate=utc_now)


class ClassificationRow(Base):
    """One classified window of an asset: when (the window's end, UTC), by which model, what it said and the
    operating estimates it rested on."""

    __tablename__ = "classifications"
    __table_args__ = (sa.Index("ix_classifications_asset_time", "asset_id", "time"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    asset_id: Mapped[str] = mapped_column(sa.ForeignKey("assets.id", ondelete="CASCADE"))
    time: Mapped[datetime]
    source: Mapped[str] = mapped_column(sa.String(16))  # rest | can | replay
    status: Mapped[str] = mapped_column(sa.String(16))  # classified | abstained | implausible | refused
    regime: Mapped[str] = mapped_column(sa.String(16))  # periodic | quasi-periodic | chaotic | unknown
    probabilities: Mapped[dict | None]
    reasons: Mapped[list]
    model_version: Mapped[str] = mapped_column(sa.String(64))
    current_rms_a: Mapped[float | None]
    voltage_rms_v: Mapped[float | None]
    slip: Mapped[float | None]
    speed_rpm: Mapped[float | None]
    evidence: Mapped[dict | None]
    #: the features beyond the model's training range (name → [value, low, high]); None: not checked
    outside_training_range: Mapped[dict | None]


class SpectrumRow(Base):
    """The latest window's current spectrum per asset (≤ 2 k points, for the dashboard) and its decisive lines."""

    __tablename__ = "spectra"
    asset_id: Mapped[str] = mapped_column(sa.ForeignKey("assets.id", ondelete="CASCADE"), primary_key=True)
    time: Mapped[datetime]
    model_version: Mapped[str] = mapped_column(sa.String(64))
    freq_hz: Mapped[list]
    level_db: Mapped[list]
    lines: Mapped[dict | None]


class ModelRow(Base):
    """A registered classifier: its ``.skops`` file (in the data folder's ``models/``, by content hash) and card.
    ``id`` is the version every answer names (the model's canonical hash, ``card["model_hash"]``, first 12 hex
    digits); ``sha256`` the file's."""

    __tablename__ = "models"
    id: Mapped[str] = mapped_column(sa.String(64), primary_key=True)
    name: Mapped[str] = mapped_column(sa.String(128))
    sha256: Mapped[str] = mapped_column(sa.String(64), unique=True)
    path: Mapped[str] = mapped_column(sa.String(512))
    card: Mapped[dict]
    scores: Mapped[dict | None]
    state: Mapped[str] = mapped_column(sa.String(16), default="registered")
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class ActivationRow(Base):
    """The activation history: the active model is the newest row; a rollback appends the one before it."""

    __tablename__ = "model_activations"
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    model_id: Mapped[str] = mapped_column(sa.ForeignKey("models.id"))
    activated_at: Mapped[datetime] = mapped_column(default=utc_now)
    reason: Mapped[str] = mapped_column(sa.String(64))  # activate | rollback | default | job:<id>


class DatasetRow(Base):
    """A simulated dataset on the server (``epg dataset`` output folder), by the spec that made it."""

    __tablename__ = "datasets"
    id: Mapped[str] = mapped_column(sa.String(64), primary_key=True)
    spec: Mapped[dict]
    path: Mapped[str] = mapped_column(sa.String(512))
    points: Mapped[int | None]
    job_id: Mapped[str | None] = mapped_column(sa.String(36))
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class JobRow(Base):
    """A dataset and/or training job. Exactly one runner holds it: ``lease_owner`` set by an atomic update while
    ``lease_expires_at`` is past or empty, renewed by the runner's heartbeat; an expired lease is reclaimable."""

    __tablename__ = "jobs"
    __table_args__ = (sa.Index("ix_jobs_state_created", "state", "created_at"),)
    id: Mapped[str] = mapped_column(sa.String(36), primary_key=True)
    kind: Mapped[str] = mapped_column(sa.String(16))  # dataset | train | retrain
    spec: Mapped[dict]
    state: Mapped[str] = mapped_column(sa.String(16), default="queued")
    progress: Mapped[float] = mapped_column(default=0.0)
    log_tail: Mapped[str] = mapped_column(sa.Text, default="")
    result: Mapped[dict | None]
    error: Mapped[str | None] = mapped_column(sa.Text)
    cancel_requested: Mapped[bool] = mapped_column(default=False)
    attempts: Mapped[int] = mapped_column(default=0)
    lease_owner: Mapped[str | None] = mapped_column(sa.String(128))
    lease_expires_at: Mapped[datetime | None]
    heartbeat_at: Mapped[datetime | None]
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    started_at: Mapped[datetime | None]
    finished_at: Mapped[datetime | None]


class ReadingRow(Base):
    """A meter reading of an asset (``POST /v1/assets/{id}/readings``, or the CAN monitor's meter frames): the
    stator RMS current per phase, the line voltage, the gear temperature rise, an estimated wear; any may be
    missing (a plant with an ammeter and no thermometer), the advice then takes the latest one known."""

    __tablename__ = "readings"
    __table_args__ = (sa.Index("ix_readings_asset_time", "asset_id", "time"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    asset_id: Mapped[str] = mapped_column(sa.ForeignKey("assets.id", ondelete="CASCADE"))
    time: Mapped[datetime]
    source: Mapped[str] = mapped_column(sa.String(16))  # rest | can
    stator_current_a: Mapped[list | None]
    voltage_v: Mapped[float | None]
    temperature_rise_c: Mapped[float | None]
    wear_um: Mapped[float | None]


class FindingRow(Base):
    """Something worth telling about an asset (:mod:`monitor.findings`): when, what kind, how severe (ISO
    13374-style advisory levels), the evidence, the recommendation, and where it was sent."""

    __tablename__ = "findings"
    __table_args__ = (sa.Index("ix_findings_asset_time", "asset_id", "time"),)
    id: Mapped[int] = mapped_column(BigId, primary_key=True, autoincrement=True)
    asset_id: Mapped[str] = mapped_column(sa.ForeignKey("assets.id", ondelete="CASCADE"))
    time: Mapped[datetime]
    kind: Mapped[str] = mapped_column(sa.String(32))
    severity: Mapped[str] = mapped_column(sa.String(16))  # normal | watch | warning | alarm
    evidence: Mapped[dict]
    recommendation: Mapped[str] = mapped_column(sa.Text)
    delivered: Mapped[dict | None]
