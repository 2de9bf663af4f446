"""The asset and history routes' bodies (pydantic v2): what ``/v1/assets`` takes and answers."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from service.schemas import AssetData, PresetName

#: bounds of an asset's own retention (a century; a billion windows): what the store's date and offset arithmetic
#: holds
MAX_AGE_DAYS = 36525.0
MAX_WINDOWS = 10**9


class RetentionPut(BaseModel):
    """An asset's own history limits over the settings' (``EPG_HISTORY_MAX_AGE_DAYS``, ``EPG_HISTORY_MAX_WINDOWS``):
    a key left out keeps the setting, a null one means no limit of that kind."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={
        "examples": [{"max_windows": 5000}, {"max_age_days": 30, "max_windows": None}]})

    max_age_days: float | None = Field(None, gt=0, le=MAX_AGE_DAYS, allow_inf_nan=False,
                                       description="classifications older than this are deleted, in days")
    max_windows: int | None = Field(None, ge=1, le=MAX_WINDOWS, description="most classifications kept, the newest")

    def override(self) -> dict | None:
        """The stored form: only the keys given (None when none is)."""
        return self.model_dump(exclude_unset=True) or None


class RetentionApplied(BaseModel):
    max_age_days: float | None = Field(description="in days; null: kept however old")
    max_windows: int | None = Field(description="null: no limit")


class AssetPut(BaseModel):
    """What a plant knows of a machine: a preset's name, or its nameplate + T-circuit data and tooth counts
    (checked as :mod:`sim.params` checks them)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"preset": "paper", "description": "conveyor 3, north hall"}]})

    preset: PresetName | None = Field(None, description="a preset's name")
    asset: AssetData | None = Field(None, description="the machine's data")
    description: str | None = Field(None, max_length=500, description="free text: where the machine is, what it "
                                                                      "drives")
    retention: RetentionPut | None = Field(None, description="the history's own limits (default: the settings')")

    @model_validator(mode="after")
    def _one(self) -> AssetPut:
        if (self.preset is None) == (self.asset is None):
            raise ValueError("give preset or asset, one of them")
        return self


class AssetOut(BaseModel):
    id: str
    preset: str | None
    description: str | None
    asset: AssetData
    retention: dict[Literal["max_age_days", "max_windows"], int | float | None] | None = Field(
        description="the asset's own history limits, the keys as put (null: none; a null value: no limit)")
    retention_applied: RetentionApplied = Field(description="the limits its history is pruned by: its own over "
                                                            "the settings'")
    created_at: datetime
    updated_at: datetime


class AssetPage(BaseModel):
    items: list[AssetOut]
    next_after: str | None = Field(description="the next page: pass it as ?after=; null on the last page")


class HistoryRow(BaseModel):
    """One classified window: when (UTC), from where, what the classifier said and the operating estimates."""

    id: int
    time: datetime
    source: str = Field(description="rest, can or replay")
    status: str
    regime: str
    probabilities: dict[str, float] | None
    reasons: list[dict[str, str]]
    model_version: str
    current_rms_a: float | None = Field(description="the fundamental's RMS current, A")
    voltage_rms_v: float | None = Field(description="the measured line voltage, V RMS (null: none measured)")
    slip: float | None
    speed_rpm: float | None
    evidence: dict[str, float | None] | None = Field(description="the key evidence: margins over the noise floor "
                                                                 "in dB, supply and mesh frequency in Hz")
    outside_training_range: dict[str, list[float]] | None = Field(
        None, description="the features beyond the model's training range, by name: [value, low, high] (empty: "
                          "all within); null when not checked")


class HistoryPage(BaseModel):
    items: list[HistoryRow]
    next_cursor: str | None = Field(description="the next page: pass it as ?cursor=; null on the last page")


class Verdict(BaseModel):
    regime: str = Field(description="the regime most classified windows gave (unknown: none classified)")
    share: float | None = Field(description="its share of the classified windows")
    windows: int = Field(description="windows looked at (the last N)")
    regimes: dict[str, int]
    statuses: dict[str, int]


class RegimeChange(BaseModel):
    time: datetime = Field(description="the first window of the current regime")
    from_: str = Field(alias="from")
    to: str


class AssetSummary(AssetOut):
    latest: HistoryRow | None
    verdict: Verdict
    last_regime_change: RegimeChange | None


class SpectrumOut(BaseModel):
    time: datetime
    model_version: str
    freq_hz: list[float]
    level_db: list[float] = Field(description="mean phase power in dB re the fundamental, peak-held")
    lines: dict = Field(description="fundamental_hz, noise_floor_db, period, and the f_s ± r f_mesh sidebands the "
                                    "features measured (name, ratio, side, freq_hz, level_db, period)")
