"""The model registry over HTTP: ``GET /v1/models[/{id}]``; admin: ``POST /v1/models`` (register an upload or a
server-side file; never activates), ``POST /v1/models/{id}/activate``, ``POST /v1/models/rollback``,
``DELETE /v1/models/{id}`` (archive). Every worker serves an activation within a second
(:class:`service.models.ModelSlot`)."""

from __future__ import annotations

import json
import tempfile
from datetime import datetime
from pathlib import Path as FilePath
from typing import Annotated

from fastapi import APIRouter, File, Form, Path, Query, UploadFile
from fastapi.responses import Response
from pydantic import BaseModel, Field

from monitor.model_card import read_card
from monitor.serving import card_path
from monitor.store import registry
from monitor.store.tables import ActivationRow, ModelRow
from service.deps import AdminDep, SettingsDep, StoreDep
from service.errors import ClientError, json_response
from service.schemas import NativeError

router = APIRouter(prefix="/v1/models", tags=["models"])

ModelId = Annotated[str, Path(description="the model's id: its version, 12 hex digits of its canonical hash",
                              examples=["03bdbbd45f4b"], max_length=64)]
_ERRORS = {404: {"model": NativeError, "description": "no such model"},
           409: {"model": NativeError, "description": "the registry's state forbids it (the reason)"}}
_ADMIN = {401: {"model": NativeError, "description": "no X-API-Key header"},
          403: {"model": NativeError, "description": "wrong key, or no EPG_API_KEY configured"}}


def _links(source: str) -> dict:
    """OpenAPI links from an answer naming a model (``source``: where its id is) to the operations on it."""
    return {name: {"operationId": op, "parameters": {"model_id": source}}
            for name, op in (("GetModel", "getModel"), ("ActivateModel", "activateModel"),
                             ("ArchiveModel", "archiveModel"))}


class RegisteredModel(BaseModel):
    id: str = Field(description="the version every answer names")
    name: str
    sha256: str
    state: str = Field(description="registered or archived")
    active: bool
    created_at: datetime
    sample_rate_hz: float | None
    window_s: float | None


class RegisteredModelDetail(RegisteredModel):
    card: dict
    scores: dict = Field(description="epg score's figures per dataset id, per SNR")
    activations: list[Activation]


class Activation(BaseModel):
    model_id: str
    activated_at: datetime
    reason: str = Field(description="default, activate, rollback or job:<id>")


class RegisteredModels(BaseModel):
    active: str | None
    models: list[RegisteredModel]
    activations: list[Activation] = Field(description="the newest activations, newest first")


RegisteredModelDetail.model_rebuild()


def _info(row: ModelRow, active: str | None) -> dict:
    return {"id": row.id, "name": row.name, "sha256": row.sha256, "state": row.state, "active": row.id == active,
            "created_at": row.created_at, "sample_rate_hz": row.card.get("sample_rate_hz"),
            "window_s": row.card.get("window_s")}


def _activation(a: ActivationRow) -> dict:
    return {"model_id": a.model_id, "activated_at": a.activated_at, "reason": a.reason}


def _refused(exc: registry.RegistryError, loc: tuple[str, ...]) -> ClientError:
    kind = {404: "not_found", 409: "conflict"}.get(exc.status, "value_error")
    return ClientError(exc.status, loc, str(exc), kind)


@router.get("", response_model=RegisteredModels, summary="The registered models, the active one and recent activations")
def list_models(store: StoreDep, archived: Annotated[bool, Query(description="also the archived ones")] = False
                ) -> dict:
    with store() as s:
        active = registry.active_id(s)
        return {"active": active, "models": [_info(r, active) for r in registry.list_models(s, archived=archived)],
                "activations": [_activation(a) for a in registry.history(s, 20)]}


@router.get("/{model_id}", response_model=RegisteredModelDetail, responses=_ERRORS, operation_id="getModel",
            summary="A model: its card, its scores and its activations")
def get_model(model_id: ModelId, store: StoreDep) -> dict:
    with store() as s:
        try:
            row = registry.get(s, model_id)
        except registry.RegistryError as exc:
            raise _refused(exc, ("path", "model_id")) from None
        return {**_info(row, registry.active_id(s)), "card": row.card, "scores": row.scores or {},
                "activations": [_activation(a) for a in registry.history(s) if a.model_id == row.id]}


@router.post("", status_code=201, response_model=RegisteredModel, dependencies=[AdminDep], operation_id="registerModel",
             responses={**_ADMIN, 201: {"links": _links("$response.body#/id")},
                        400: {"model": NativeError, "description": "a malformed multipart body"},
                        200: {"model": RegisteredModel, "description": "this file was registered already",
                              "links": _links("$response.body#/id")},
                        422: {"model": NativeError, "description": "the file or card fails its check (the "
                                                                   "reason); the registry is unchanged"}},
             summary="Register a model (.skops + card): uploaded, or a file in the data folder; never activates")
def register_model(store: StoreDep, settings: SettingsDep,
                   model: Annotated[UploadFile | None, File(description="the .skops file")] = None,
                   card: Annotated[UploadFile | None, File(description="its .card.json (the card beside a "
                                                                        "server-side file by default)")] = None,
                   path: Annotated[str | None, Form(description="instead of an upload: a .skops file in the "
                                                                "data folder (relative to it)")] = None,
                   name: Annotated[str | None, Form(max_length=128, description="a name (the file's stem)")] = None
                   ) -> Response:
    data_dir = FilePath(settings.data_dir).resolve()
    with tempfile.TemporaryDirectory(dir=_uploads(data_dir)) as tmp:
        if (model is None) == (path is None):
            raise ClientError(422, ("body", "model"), "give either an uploaded model file or a server-side path")
        if model is not None:
            source = FilePath(tmp) / "upload.skops"
            _save(model, source)
            stem = FilePath(model.filename or "upload").stem
        else:
            source = (data_dir / path).resolve()
            if not source.is_relative_to(data_dir) or not source.is_file():
                raise ClientError(422, ("body", "path"), f"{path!r} is not a file inside the data folder")
            stem = source.stem
        card_dict = _card(card, source if model is None else None)
        try:
            row, created = registry.register(store, data_dir, source, card_dict, name=name or stem)
        except registry.RegistryError as exc:
            raise _refused(exc, ("body", "model")) from None
    with store() as s:
        active = registry.active_id(s)
    response = json_response(RegisteredModel(**_info(row, active)).model_dump(mode="json"), 201 if created else 200)
    response.headers["Location"] = f"/v1/models/{row.id}"
    return response


def _uploads(data_dir: FilePath) -> FilePath:
    folder = data_dir / registry.MODELS
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def _save(upload: UploadFile, target: FilePath) -> None:
    with open(target, "wb") as f:
        while block := upload.file.read(1 << 20):
            f.write(block)


def _card(upload: UploadFile | None, beside: FilePath | None) -> dict:
    """The card: the uploaded one, else the one beside a server-side file; 422 when missing or not JSON."""
    try:
        if upload is not None:
            card = json.loads(upload.file.read())
        elif beside is not None and card_path(beside).is_file():
            card = read_card(card_path(beside))
        else:
            raise ClientError(422, ("body", "card"), "no card: upload it, or put it beside the server-side file")
    except (ValueError, UnicodeDecodeError) as exc:
        raise ClientError(422, ("body", "card"), f"the card is not JSON: {exc}") from None
    if not isinstance(card, dict):
        raise ClientError(422, ("body", "card"), "the card must be a JSON object")
    return card


class ActivationAnswer(BaseModel):
    active: str
    previous: str | None
    activated_at: datetime
    reason: str


def _switch(store, change) -> dict:
    with store.begin() as s:
        previous = registry.active_id(s)
        a = change(s)
        return {"active": a.model_id, "previous": previous, "activated_at": a.activated_at, "reason": a.reason}


@router.post("/rollback", response_model=ActivationAnswer, dependencies=[AdminDep], operation_id="rollbackModel",
             responses={**_ADMIN, **_ERRORS, 200: {"links": _links("$response.body#/previous")}},
             summary="Re-activate the model active before the current one")
def rollback(store: StoreDep) -> dict:
    try:
        return _switch(store, registry.rollback)
    except registry.RegistryError as exc:
        raise _refused(exc, ("path",)) from None


@router.post("/{model_id}/activate", response_model=ActivationAnswer, dependencies=[AdminDep],
             operation_id="activateModel",
             responses={**_ADMIN, **_ERRORS, 200: {"links": _links("$response.body#/previous")}},
             summary="Make a model the active one (served by every worker within 1 s)")
def activate(model_id: ModelId, store: StoreDep) -> dict:
    try:
        return _switch(store, lambda s: registry.activate(s, model_id))
    except registry.RegistryError as exc:
        raise _refused(exc, ("path", "model_id")) from None


@router.delete("/{model_id}", response_model=RegisteredModel, dependencies=[AdminDep], operation_id="archiveModel",
               responses={**_ADMIN, **_ERRORS},
               summary="Archive a model (the active one is refused)")
def archive(model_id: ModelId, store: StoreDep) -> dict:
    try:
        with store.begin() as s:
            row = registry.archive(s, model_id)
            return _info(row, registry.active_id(s))
    except registry.RegistryError as exc:
        raise _refused(exc, ("path", "model_id")) from None
