"""The FastAPI app: ``create_app(settings)``; its lifespan opens the store and its active model; the routers are
one per resource.

``/docs`` and ``/redoc`` are served with their scripts from the ``fastapi-offline`` package (no CDN). The routes
that read their own bodies (JSON or binary on one path, parsed with pydantic's JSON parser straight from bytes)
name their request schemas in the OpenAPI document's components, which :func:`openapi` adds.
"""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi_offline import FastAPIOffline
from pydantic.json_schema import models_json_schema

from monitor import wire
from monitor.store import db
from service import __version__, errors, metrics
from service.models import ModelSlot
from service.routes import advice, assets, classify, dashboard, health, inference, jobs, models
from service.schemas import BatchRequest, InferRequest, WindowRequest
from service.settings import Settings

DESCRIPTION = ("Regime classification of motor-driven planetary gearboxes from stator current and voltage "
               "windows: the native API under /v1, the Open Inference Protocol (KServe v2) under /v2. Every "
               "classification goes through monitor.classifier.classify_window, as `epg classify` does.")
#: Request bodies the routes parse themselves; their schemas join the document's components.
BODY_MODELS = (WindowRequest, BatchRequest, InferRequest)


def create_app(settings: Settings | None = None) -> FastAPI:
    """The service for ``settings`` (default: from the ``EPG_`` environment and ``.env``, which is how uvicorn's
    worker processes get what ``epg serve`` was given)."""
    settings = settings or Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        engine = db.engine_for(settings.store_url)
        db.check_current(engine)  # a store behind this code is refused at start-up (epg serve migrates first)
        app.state.store = db.sessions(engine)
        # loads the active model and warms it up before the worker takes requests: its first answer is not ~1 s late
        app.state.models.attach(app.state.store, settings.model_path)
        wire.warm_up()
        watcher = asyncio.create_task(app.state.models.watch())  # hot-swap: the store's active version
        yield
        watcher.cancel()
        engine.dispose()
        metrics.worker_exit()

    app = FastAPIOffline(title="epg", version=__version__, description=DESCRIPTION, lifespan=lifespan)
    app.state.settings = settings
    app.state.models = ModelSlot(settings.data_dir, settings.model_name)
    errors.install(app)
    for module in (classify, inference, health, assets, advice, models, jobs, metrics, dashboard):
        app.include_router(module.router)
    app.mount(dashboard.PREFIX, dashboard.static, name="dashboard")
    app.add_middleware(metrics.MetricsMiddleware)
    app.openapi = lambda: openapi(app)
    return app


def openapi(app: FastAPI) -> dict:
    """The OpenAPI document (cached on the app), with :data:`BODY_MODELS`' schemas in its components."""
    if app.openapi_schema is None:
        doc = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        _, defs = models_json_schema([(m, "validation") for m in BODY_MODELS],
                                     ref_template="#/components/schemas/{model}")
        doc.setdefault("components", {}).setdefault("schemas", {}).update(defs["$defs"])
        app.openapi_schema = doc
    return app.openapi_schema
