"""``POST /v1/classify`` (one window: a JSON or a binary body) and ``POST /v1/classify/batch`` (JSON windows)."""

from __future__ import annotations

import time
from dataclasses import dataclass

from fastapi import APIRouter, Request
from fastapi.responses import Response
from starlette.concurrency import run_in_threadpool

from monitor.wire import BINARY_TYPE, HEADERS, JSON_TYPE, WireError, decode_binary
from service.deps import ModelDep, SettingsDep, StoreDep, serving
from service.errors import ClientError, json_response
from service.history import answers, recorded, stored_asset
from service.routing import RequestRoute
from service.schemas import BatchAnswer, BatchRequest, Classification, NativeError, WindowRequest
from service.windows import asset_spec, model_window, parse_json, read_body, request_window, resolve_asset

router = APIRouter(prefix="/v1", tags=["classify"], route_class=RequestRoute)

_ERRORS = {413: {"model": NativeError, "description": "body over the limit"},
           415: {"model": NativeError, "description": "neither application/json nor application/octet-stream"},
           422: {"model": NativeError, "description": "a field at fault, named in loc"},
           404: {"model": NativeError, "description": "no asset is registered under the asset_id"},
           503: {"model": NativeError, "description": "no model is being served"}}


#: A binary body's parameters (:mod:`monitor.wire`): name -> (type, description); each a query parameter, else
#: its ``X-Epg-*`` header. Read by :func:`binary_params` and documented in the spec from this one table.
BINARY_PARAMS: dict[str, tuple[type, str]] = {
    "fs_hz": (float, "binary body: sample rate in Hz"),
    "channels": (int, "binary body: 1, 3, 4 or 6 columns"),
    "samples": (int, "binary body: samples per channel (a check)"),
    "dtype": (str, "binary body: float32 (default) or float64"),
    "preset": (str, "binary body: the asset as a preset's name"),
    "asset": (str, "binary body: the asset's data as JSON"),
    "asset_id": (str, "binary body: a registered asset, whose history records the answer"),
}
_SCHEMA_TYPES = {float: "number", int: "integer", str: "string"}


def body_spec(schema: str, binary: bool) -> dict:
    """The OpenAPI requestBody of a route that reads its body itself (the schemas are the app's components)."""
    content = {JSON_TYPE: {"schema": {"$ref": f"#/components/schemas/{schema}"}}}
    if binary:
        content[BINARY_TYPE] = {"schema": {"type": "string", "format": "binary"}}
    return {"requestBody": {"required": True, "content": content}}


def _binary_params_spec() -> list[dict]:
    """The OpenAPI parameters of :data:`BINARY_PARAMS`: each as a query parameter and as its header."""
    return [{"name": name if where == "query" else HEADERS[name], "in": where, "required": False,
             "description": text, "schema": {"type": _SCHEMA_TYPES[kind]}}
            for where in ("query", "header") for name, (kind, text) in BINARY_PARAMS.items()]


@dataclass
class BinaryParams:
    """A binary body's shape, rate and asset (:mod:`monitor.wire`): query parameters, else headers."""

    fs_hz: float | None
    channels: int | None
    samples: int | None
    dtype: str | None
    preset: str | None
    asset: str | None
    asset_id: str | None


def binary_params(request: Request) -> BinaryParams:
    """The binary parameters read straight off the query and the headers: FastAPI's own parameter parsing cost
    ~1.5 ms a request for these twelve optional fields, more than the rest of the service's glue together."""
    values: dict[str, object] = {}
    for name, (kind, _) in BINARY_PARAMS.items():
        raw, loc = request.query_params.get(name), ("query", name)
        if raw is None:
            raw, loc = request.headers.get(HEADERS[name]), ("header", HEADERS[name])
        try:
            values[name] = None if raw is None else kind(raw)
        except ValueError:
            raise ClientError(422, loc, f"must be {'an integer' if kind is int else 'a number'}, got {raw!r}",
                              f"{kind.__name__}_parsing") from None
    return BinaryParams(**values)


def media_type(request: Request) -> str:
    return request.headers.get("content-type", "").split(";")[0].strip().lower()


@router.post("/classify", response_model=None,
             openapi_extra={**body_spec("WindowRequest", binary=True), "parameters": _binary_params_spec()},
             responses={200: {"model": Classification}, **_ERRORS},
             summary="Classify one window (JSON, or binary little-endian float32 samples)")
async def classify(request: Request) -> Response:
    # only the request as a parameter (service.deps.serving, binary_params): the route every window takes, kept
    # free of FastAPI's per-request parameter and dependency passes
    started = time.perf_counter()
    served, settings, store = serving(request)
    kind = media_type(request)
    if kind not in (JSON_TYPE, BINARY_TYPE):
        raise ClientError(415, ("header", "content-type"), f"{kind or 'no content type'}: send {JSON_TYPE} or "
                                                           f"{BINARY_TYPE}", "unsupported_media_type")
    body = await read_body(request, settings.max_body_bytes)
    if kind == JSON_TYPE:
        req = parse_json(WindowRequest, body)
        window = await request_window(served, settings, req, asset=await _asset(store, req, ("body",)))
        return json_response((await recorded(store, settings, served, answers(served, [window], started),
                                             [req.asset_id]))[0])
    params = binary_params(request)
    for name in ("fs_hz", "channels"):
        if getattr(params, name) is None:
            raise ClientError(422, ("query", name), f"a binary body needs {name} (query parameter or header "
                                                    f"{HEADERS[name]})", "missing")
    try:
        current, voltage = decode_binary(body, params.channels, params.samples, params.dtype or "float32")
    except WireError as exc:
        raise ClientError(422, ("body" if exc.field == "body" else "query", exc.field), exc.message) from None
    if params.asset_id is not None:
        if params.preset is not None or params.asset is not None:
            raise ClientError(422, ("query", "asset_id"), "give asset_id or preset/asset, not both")
        asset = await stored_asset(store, params.asset_id, ("query", "asset_id"))
    else:
        asset = resolve_asset(asset_spec(params.preset, params.asset, "query"), served)
    window = await model_window(served, settings, current, voltage, params.fs_hz, asset, ("query",))
    return json_response((await recorded(store, settings, served, answers(served, [window], started),
                                         [params.asset_id]))[0])


@router.post("/classify/batch", response_model=None, openapi_extra=body_spec("BatchRequest", binary=False),
             responses={200: {"model": BatchAnswer}, **_ERRORS}, summary="Classify several JSON windows")
async def classify_batch(request: Request, served: ModelDep, settings: SettingsDep, store: StoreDep) -> Response:
    started = time.perf_counter()
    if media_type(request) != JSON_TYPE:
        raise ClientError(415, ("header", "content-type"), f"send {JSON_TYPE}", "unsupported_media_type")
    batch = parse_json(BatchRequest, await read_body(request, settings.max_body_bytes))
    if len(batch.windows) > settings.max_batch_windows:
        raise ClientError(422, ("body", "windows"), f"{len(batch.windows)} windows, the limit is "
                                                    f"{settings.max_batch_windows}")
    windows = [await request_window(served, settings, w, loc, await _asset(store, w, loc))
               for k, w in enumerate(batch.windows) for loc in [("body", "windows", k)]]
    results = await run_in_threadpool(answers, served, windows, started)
    return json_response({"results": await recorded(store, settings, served, results,
                                                    [w.asset_id for w in batch.windows])})


async def _asset(store, req: WindowRequest, loc: tuple[str | int, ...]):
    """A JSON window's registered asset (None: no asset_id, the request's own or the card's)."""
    if req.asset_id is None:
        return None
    if req.asset is not None:
        raise ClientError(422, (*loc, "asset_id"), "give asset_id or asset, not both")
    return await stored_asset(store, req.asset_id, (*loc, "asset_id"))
