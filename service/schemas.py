"""Request and response models (pydantic v2): the JSON bodies' validation and the OpenAPI spec's schemas.

Sample arrays are validated for type here and for length in the handlers (the window limits are settings, and a
schema with them would not stay generatable for schemathesis)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from sim.asset import Asset
from sim.params import GearParams, MotorParams
from sim.presets import PRESETS

PresetName = Literal[tuple(sorted(PRESETS))]  # type: ignore[valid-type]
Status = Literal["classified", "abstained", "implausible", "refused"]
Label = Literal["periodic", "quasi_periodic", "chaotic", "unknown"]


class AssetData(BaseModel):
    """A machine as a plant knows it: the motor's T-circuit/nameplate data and the star gear's tooth counts,
    checked as :mod:`sim.params` checks them (ranges, ring = sun + 2 planets, equally spaced planets)."""

    model_config = ConfigDict(extra="forbid")

    motor: MotorParams = Field(default_factory=MotorParams)
    sun_teeth: int
    planet_teeth: int
    ring_teeth: int
    planets: int

    @model_validator(mode="after")
    def _gear(self) -> AssetData:
        GearParams(sun_teeth=self.sun_teeth, planet_teeth=self.planet_teeth, ring_teeth=self.ring_teeth,
                   planets=self.planets)  # raises ParameterError (a ValueError: a 422 naming the field)
        return self

    def to_asset(self) -> Asset:
        return Asset(self.motor, self.sun_teeth, self.planet_teeth, self.ring_teeth, self.planets)


AssetSpec = PresetName | AssetData


class WindowRequest(BaseModel):
    """One window as JSON: one array of samples per channel (channel-major)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"examples": [
        {"current_a": [[0.0, 14.1, 0.0, -14.1, 0.0, 14.1, 0.0, -14.1]], "fs_hz": 200.0, "asset": "paper"}]})

    current_a: list[list[float]] = Field(description="stator current in A: [i_a] or [i_a, i_b, i_c], each an "
                                                     "array of samples", min_length=1, max_length=3)
    voltage_v: list[list[float]] | None = Field(None, description="line voltages in V: [v_ab, v_bc, v_ca], as "
                                                                  "many samples as the current", min_length=3,
                                                max_length=3)
    fs_hz: float = Field(gt=0, allow_inf_nan=False, description="sample rate in Hz (decimated to the model's "
                                                                "when higher)")
    asset: AssetSpec | None = Field(None, description="a preset's name or the asset's data; default: the model "
                                                      "card's asset")
    asset_id: str | None = Field(None, description="a registered asset (PUT /v1/assets/{id}): its machine data, "
                                                   "and its history records the answer; not with asset",
                                 max_length=64)


class BatchRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    windows: list[WindowRequest] = Field(min_length=1)


class ReasonOut(BaseModel):
    code: str
    message: str


class VerdictOut(BaseModel):
    ok: bool
    reasons: list[ReasonOut]


class ModelInfo(BaseModel):
    name: str
    version: str
    hash: str = Field(description="SHA-256 of the fitted model's canonical form (the card's model_hash)")


class Classification(BaseModel):
    """The answer for one window: :meth:`monitor.classifier.Prediction.to_dict`'s content, the evidence, the model
    and the server-side latency."""

    label: Label
    status: Status
    probabilities: dict[str, float]
    period: int | None = Field(description="period n, where its evidence stands above the noise floor")
    quality: VerdictOut
    plausibility: VerdictOut
    reasons: list[ReasonOut]
    evidence: dict[str, float | None] = Field(description="the named features: lines at f_s ± r f_mesh and "
                                                          "floors in dB re the fundamental, margins over the noise "
                                                          "floor in dB, octave margins, the incommensurate line; "
                                                          "empty for a refused or implausible window")
    outside_training_range: dict[str, list[float]] | None = Field(
        None, description="the features beyond the training set's 0.5–99.5 % range, by name: [value, low, high] "
                          "(empty: all within; its label is an extrapolation otherwise); null when not checked "
                          "(a refused or implausible window, or a model whose card holds no ranges)")
    model: ModelInfo
    latency_ms: float = Field(description="server-side time from the request's arrival to its answer, in ms")
    sequential: dict | None = Field(None, description="for a registered asset (asset_id): its verdict over the "
                                                      "windows answered so far (monitor.sequential: posterior, "
                                                      "confident verdict, time it took, changes), in this server "
                                                      "process's memory")


class BatchAnswer(BaseModel):
    results: list[Classification]


class ErrorDetail(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class NativeError(BaseModel):
    detail: list[ErrorDetail] | str


# Open Inference Protocol (KServe v2) -------------------------------------------------------------------------

Parameters = dict[str, Any]


class InferInput(BaseModel):
    name: str
    shape: list[int]
    datatype: str
    parameters: Parameters | None = None
    data: list[Any] | None = None


class InferRequestedOutput(BaseModel):
    name: str
    parameters: Parameters | None = None


class InferRequest(BaseModel):
    id: str | None = None
    parameters: Parameters | None = None
    inputs: list[InferInput]
    outputs: list[InferRequestedOutput] | None = None


class InferOutput(BaseModel):
    name: str
    shape: list[int]
    datatype: str
    parameters: Parameters | None = None
    data: list[Any] | None = None


class InferResponse(BaseModel):
    model_name: str
    model_version: str | None = None
    id: str | None = None
    parameters: Parameters | None = None
    outputs: list[InferOutput]


class TensorMetadata(BaseModel):
    name: str
    datatype: str
    shape: list[int]


class ModelMetadata(BaseModel):
    name: str
    versions: list[str]
    platform: str
    inputs: list[TensorMetadata]
    outputs: list[TensorMetadata]


class ServerMetadata(BaseModel):
    name: str
    version: str
    extensions: list[str]


class Live(BaseModel):
    live: bool


class Ready(BaseModel):
    ready: bool
    error: str | None = None


class ModelReady(BaseModel):
    name: str
    ready: bool


class OipError(BaseModel):
    error: str
