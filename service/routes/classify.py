"""``POST /v1/classify`` (one window: a JSON or a binary body) and ``POST /v1/classify/batch`` (JSON windows)."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Annotated

from fastapi import APIRouter, Depends, Header, Query, Request
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from monitor.serving import answer
from monitor.wire import BINARY_TYPE, HEADERS, JSON_TYPE, WireError, decode_binary
from service.deps import ModelDep, SettingsDep
from service.errors import ClientError, json_response
from service.schemas import BatchAnswer, BatchRequest, Classification, NativeError, WindowRequest
from service.windows import asset_spec, model_window, parse_json, read_body, request_window, resolve_asset

router = APIRouter(prefix="/v1", tags=["classify"])

_ERRORS = {413: {"model": NativeError, "description": "body over the limit"},
           415: {"model": NativeError, "description": "neither application/json nor application/octet-stream"},
           422: {"model": NativeError, "description": "a field at fault, named in loc"},
           503: {"model": NativeError, "description": "no model is being served"}}


def body_spec(schema: str, binary: bool) -> dict:
    """The OpenAPI requestBody of a route that reads its body itself (the schemas are the app's components)."""
    content = {JSON_TYPE: {"schema": {"$ref": f"#/components/schemas/{schema}"}}}
    if binary:
        content[BINARY_TYPE] = {"schema": {"type": "string", "format": "binary"}}
    return {"requestBody": {"required": True, "content": content}}


@dataclass
class BinaryParams:
    """A binary body's shape, rate and asset (:mod:`monitor.wire`): query parameters, else headers."""

    fs_hz: float | None
    channels: int | None
    samples: int | None
    dtype: str | None
    preset: str | None
    asset: str | None


def binary_params(
        fs_hz: Annotated[float | None, Query(description="binary body: sample rate in Hz")] = None,
        channels: Annotated[int | None, Query(description="binary body: 1, 3, 4 or 6 columns")] = None,
        samples: Annotated[int | None, Query(description="binary body: samples per channel (a check)")] = None,
        dtype: Annotated[str | None, Query(description="binary body: float32 (default) or float64")] = None,
        preset: Annotated[str | None, Query(description="binary body: the asset as a preset's name")] = None,
        asset: Annotated[str | None, Query(description="binary body: the asset's data as JSON")] = None,
        h_fs_hz: Annotated[float | None, Header(alias=HEADERS["fs_hz"])] = None,
        h_channels: Annotated[int | None, Header(alias=HEADERS["channels"])] = None,
        h_samples: Annotated[int | None, Header(alias=HEADERS["samples"])] = None,
        h_dtype: Annotated[str | None, Header(alias=HEADERS["dtype"])] = None,
        h_preset: Annotated[str | None, Header(alias=HEADERS["preset"])] = None,
        h_asset: Annotated[str | None, Header(alias=HEADERS["asset"])] = None) -> BinaryParams:
    def pick(q, h):
        return q if q is not None else h

    return BinaryParams(pick(fs_hz, h_fs_hz), pick(channels, h_channels), pick(samples, h_samples),
                        pick(dtype, h_dtype), pick(preset, h_preset), pick(asset, h_asset))


def media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


@router.post("/classify", response_model=None, openapi_extra=body_spec("WindowRequest", binary=True),
             responses={200: {"model": Classification}, **_ERRORS},
             summary="Classify one window (JSON, or binary little-endian float32 samples)")
async def classify(request: Request, served: ModelDep, settings: SettingsDep,
                   params: Annotated[BinaryParams, Depends(binary_params)]) -> Response:
    started = time.perf_counter()
    kind = media_type(request)
    if kind not in (JSON_TYPE, BINARY_TYPE):
        raise ClientError(415, ("header", "content-type"), f"{kind or 'no content type'}: send {JSON_TYPE} or "
                                                           f"{BINARY_TYPE}", "unsupported_media_type")
    body = await read_body(request, settings.max_body_bytes)
    if kind == JSON_TYPE:
        window = await request_window(served, settings, parse_json(WindowRequest, body))
        return json_response(answer(served, window, started))
    for name in ("fs_hz", "channels"):
        if getattr(params, name) is None:
            raise ClientError(422, ("query", name), f"a binary body needs {name} (query parameter or header "
                                                    f"{HEADERS[name]})", "missing")
    try:
        current, voltage = decode_binary(body, params.channels, params.samples, params.dtype or "float32")
    except WireError as exc:
        raise ClientError(422, ("body" if exc.field == "body" else "query", exc.field), exc.message) from None
    asset = resolve_asset(asset_spec(params.preset, params.asset, "query"), served)
    window = await model_window(served, settings, current, voltage, params.fs_hz, asset, ("query",))
    return json_response(answer(served, window, started))


@router.post("/classify/batch", response_model=None, openapi_extra=body_spec("BatchRequest", binary=False),
             responses={200: {"model": BatchAnswer}, **_ERRORS}, summary="Classify several JSON windows")
async def classify_batch(request: Request, served: ModelDep, settings: SettingsDep) -> Response:
    started = time.perf_counter()
    if media_type(request) != JSON_TYPE:
        raise ClientError(415, ("header", "content-type"), f"send {JSON_TYPE}", "unsupported_media_type")
    batch = parse_json(BatchRequest, await read_body(request, settings.max_body_bytes))
    if len(batch.windows) > settings.max_batch_windows:
        raise ClientError(422, ("body", "windows"), f"{len(batch.windows)} windows, the limit is "
                                                    f"{settings.max_batch_windows}")
    windows = [await request_window(served, settings, w, ("body", "windows", k)) for k, w in enumerate(batch.windows)]
    results = await run_in_threadpool(lambda: [answer(served, w, started) for w in windows])
    return json_response({"results": results})
