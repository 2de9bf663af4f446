"""From a request to the model's window: the body read within its limit, the JSON or binary samples decoded
(:mod:`monitor.wire`), the window limits checked, the asset resolved, the window cut to the model's rate and
length as ``epg classify`` does (:meth:`monitor.serving.ServedModel.window`)."""

from __future__ import annotations

import math
from typing import TypeVar

import numpy as np
from fastapi import Request
from pydantic import BaseModel, ValidationError
from starlette.concurrency import run_in_threadpool

from monitor.serving import ServedModel
from monitor.window import Window
from monitor.wire import WireError, decode_json_channels
from service.errors import ClientError, validation_details
from service.schemas import AssetData, AssetSpec, WindowRequest
from service.settings import Settings
from sim.asset import Asset
from sim.presets import get_preset

M = TypeVar("M", bound=BaseModel)


async def read_body(request: Request, limit: int) -> bytes:
    """The request body, or 413 as soon as it passes ``limit`` bytes (announced or streamed). Not FastAPI's
    ``max_body_size``: its 413 is plain text from outside the app's exception handlers, where the native routes
    answer JSON naming the limit and the Open Inference Protocol wants ``{"error": ...}``."""
    announced = request.headers.get("content-length")
    if announced is not None and announced.isdigit() and int(announced) > limit:
        raise ClientError(413, ("body",), f"{announced} bytes is over the limit of {limit} bytes", "too_large")
    chunks, size = [], 0
    async for chunk in request.stream():
        size += len(chunk)
        if size > limit:
            raise ClientError(413, ("body",), f"over the limit of {limit} bytes", "too_large")
        chunks.append(chunk)
    return b"".join(chunks)


def parse_json(model: type[M], body: bytes) -> M:
    """``body`` validated as ``model`` (pydantic's JSON parser: malformed JSON and wrong fields alike are 422s
    naming the field)."""
    try:
        return model.model_validate_json(body)
    except ValidationError as exc:
        raise ClientError(422, ("body",), "invalid body", details=validation_details(exc, ("body",))) from None


def resolve_asset(spec: AssetSpec | None, served: ServedModel) -> Asset:
    """A request's asset: a preset's, the data given, or the model card's."""
    if spec is None:
        return served.asset
    return spec.to_asset() if isinstance(spec, AssetData) else Asset.from_preset(get_preset(spec))


def asset_spec(preset: object, asset: object, where: str) -> AssetSpec | None:
    """The asset of a binary or OIP request: ``preset`` (a name) or ``asset`` (its data: JSON text or an object),
    found in ``where`` (query, parameters) for the error's loc; None when neither is given."""
    if preset is not None and asset is not None:
        raise ClientError(422, (where, "asset"), "give preset or asset, not both")
    if asset is not None:
        if not isinstance(asset, str | dict):
            raise ClientError(422, (where, "asset"), "must be the asset's data (an object or its JSON text)")
        try:
            return AssetData.model_validate_json(asset) if isinstance(asset, str) else AssetData.model_validate(asset)
        except ValidationError as exc:
            raise ClientError(422, (where, "asset"), "; ".join(
                f"{'.'.join(str(x) for x in d['loc']) or 'asset'}: {d['msg']}"
                for d in validation_details(exc))) from None
    if preset is None:
        return None
    if not isinstance(preset, str):
        raise ClientError(422, (where, "preset"), "must be a preset's name")
    try:
        get_preset(preset)
    except ValueError as exc:
        raise ClientError(422, (where, "preset"), str(exc)) from None
    return preset


async def model_window(served: ServedModel, settings: Settings, current: np.ndarray, voltage: np.ndarray | None,
                       fs_hz: float, asset: Asset, loc: tuple[str | int, ...] = ("body",)) -> Window:
    """The model's window of the samples after the limits' checks; a faster recording is decimated in a worker
    thread (the event loop stays free), one at the model's rate in place (no thread hop on the fast path)."""
    n = current.shape[0]
    if not (math.isfinite(fs_hz) and fs_hz > 0):
        raise ClientError(422, (*loc, "fs_hz"), f"must be a positive finite sample rate in Hz, got {fs_hz!r}")
    if fs_hz > settings.max_sample_rate_hz:
        raise ClientError(422, (*loc, "fs_hz"), f"{fs_hz:g} Hz is over the limit of {settings.max_sample_rate_hz:g} Hz")
    if n < 2:
        raise ClientError(422, (*loc, "current_a"), f"the window is too short: {n} samples, at least 2 needed")
    if n > settings.max_window_samples or n / fs_hz > settings.max_window_s:
        raise ClientError(422, (*loc, "current_a"), f"the window is too long: {n} samples ({n / fs_hz:g} s), the "
                                                    f"limits are {settings.max_window_samples} samples and "
                                                    f"{settings.max_window_s:g} s")
    try:
        if fs_hz > served.sample_rate_hz:
            return await run_in_threadpool(served.window, current, voltage, fs_hz, asset)
        return served.window(current, voltage, fs_hz, asset)
    except ValueError as exc:
        raise ClientError(422, (*loc, "fs_hz" if "decimate" in str(exc) else "current_a"), str(exc)) from None


async def request_window(served: ServedModel, settings: Settings, req: WindowRequest,
                         loc: tuple[str | int, ...] = ("body",), asset: Asset | None = None) -> Window:
    """The model's window of a JSON window request; ``asset`` (a registered asset's machine) over the request's."""
    try:
        current, voltage = decode_json_channels(req.current_a, req.voltage_v)
    except WireError as exc:
        raise ClientError(422, (*loc, exc.field), exc.message) from None
    return await model_window(served, settings, current, voltage, req.fs_hz, asset or resolve_asset(req.asset, served),
                              loc)
