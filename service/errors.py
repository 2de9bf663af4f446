"""Client errors, one shape per protocol: the native routes answer FastAPI's ``{"detail": [{"loc", "msg",
"type"}]}``, the Open Inference Protocol's (``/v2``) ``{"error": "..."}``; nothing a client sends becomes a 5xx."""

from __future__ import annotations

import orjson
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from service.models import ModelNotReady

OIP_PREFIX = "/v2"


class ClientError(Exception):
    """A request the service refuses: HTTP ``status``, the field at fault (``loc``, as pydantic spells it) and
    the reason."""

    def __init__(self, status: int, loc: tuple[str | int, ...], msg: str, kind: str = "value_error",
                 details: list[dict] | None = None):
        super().__init__(msg)
        self.status, self.loc, self.msg, self.kind, self.details = status, loc, msg, kind, details

    def detail(self) -> list[dict]:
        """The errors' list: pydantic's (``details``) when a body failed its schema, else this one."""
        return self.details or [{"loc": list(self.loc), "msg": self.msg, "type": self.kind}]


def validation_details(exc: ValidationError | RequestValidationError, prefix: tuple[str, ...] = ()) -> list[dict]:
    """pydantic's errors without the input (a window's samples) or links: loc, msg, type."""
    errors = exc.errors(include_url=False, include_input=False, include_context=False) \
        if isinstance(exc, ValidationError) else exc.errors()
    return [{"loc": [*prefix, *e["loc"]], "msg": e["msg"], "type": e["type"]} for e in errors]


def json_response(content: object, status: int = 200) -> Response:
    """A JSON response serialised by orjson (NaN as null), without FastAPI's response-model pass: the answers
    are built as dicts already."""
    return Response(orjson.dumps(content), status_code=status, media_type="application/json")


def _respond(request: Request, status: int, detail: list[dict] | str) -> Response:
    if request.url.path.startswith(OIP_PREFIX):
        text = detail if isinstance(detail, str) else "; ".join(
            f"{'.'.join(str(x) for x in d['loc'])}: {d['msg']}" for d in detail)
        return json_response({"error": text}, status)
    return json_response({"detail": detail}, status)


def install(app: FastAPI) -> None:
    """Register the handlers on ``app``."""

    @app.exception_handler(ClientError)
    async def _client(request: Request, exc: ClientError) -> Response:
        return _respond(request, exc.status, exc.detail())

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> Response:
        return _respond(request, 422, [{"loc": list(e["loc"]), "msg": e["msg"], "type": e["type"]}
                                       for e in exc.errors()])

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> Response:
        return _respond(request, exc.status_code, str(exc.detail))

    @app.exception_handler(ModelNotReady)
    async def _not_ready(request: Request, exc: ModelNotReady) -> Response:
        return _respond(request, 503, f"no model is being served: {exc}")
