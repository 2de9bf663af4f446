"""The Open Inference Protocol's server routes: metadata (``GET /v2``), liveness and readiness."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from service import __version__
from service.deps import SlotDep
from service.errors import json_response
from service.oip import BINARY_EXTENSION
from service.schemas import Live, Ready, ServerMetadata

router = APIRouter(prefix="/v2", tags=["health"])


@router.get("", response_model=ServerMetadata, summary="Server metadata")
async def server_metadata() -> dict:
    return {"name": "epg", "version": __version__, "extensions": [BINARY_EXTENSION]}


@router.get("/health/live", response_model=Live, summary="The server process answers")
async def live() -> dict:
    return {"live": True}


@router.get("/health/ready", response_model=Ready, responses={503: {"model": Ready}},
            summary="Ready to classify: a model is loaded (503 with the reason when not)")
async def ready(slot: SlotDep) -> Response:
    if slot.ready:
        return json_response({"ready": True})
    return json_response({"ready": False, "error": slot.error}, 503)
