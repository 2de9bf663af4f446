"""The routes' dependencies (FastAPI ``Annotated`` forms): the settings and the active model, both held by the
app's state, so tests and part 2's registry swap them without touching a route.

All ``async def``: FastAPI runs a plain ``def`` dependency in its thread pool, a hop of a few tenths of a
millisecond each that these reads of the app's state do not need (four per classify request before)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from monitor.serving import ServedModel
from service.models import ModelSlot
from service.settings import Settings


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


async def get_slot(request: Request) -> ModelSlot:
    return request.app.state.models


async def get_model(slot: Annotated[ModelSlot, Depends(get_slot)]) -> ServedModel:
    """The active model; :class:`service.models.ModelNotReady` (→ 503) when there is none."""
    return slot.active()


SettingsDep = Annotated[Settings, Depends(get_settings)]
SlotDep = Annotated[ModelSlot, Depends(get_slot)]
ModelDep = Annotated[ServedModel, Depends(get_model)]
