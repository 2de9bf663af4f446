"""The service's ``epg`` commands: ``serve`` (uvicorn, one or more workers) and ``api-spec`` (the OpenAPI document
written to a file, or checked against it); registered by :mod:`epg.cli`."""

from __future__ import annotations

import argparse
import json
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from sim.params import ParameterError

SPEC_PATH = Path("api-spec/openapi.json")
#: epg serve's flags that override a setting, by setting name.
_SERVE_FLAGS = ("host", "port", "workers", "model_dir", "model_name", "data_dir", "database_url", "log_format")


def add_commands(sub) -> None:
    """Register ``serve`` and ``api-spec`` on ``sub`` (an argparse subparsers action)."""
    p = sub.add_parser("serve", help="serve the classifier over HTTP (REST /v1 and Open Inference Protocol /v2)",
                       description="Start the REST service (FastAPI on uvicorn). Settings come from EPG_* "
                                   "environment variables or .env (EPG_HOST, EPG_PORT, EPG_WORKERS, EPG_MODEL_DIR, "
                                   "EPG_MODEL_NAME, EPG_DATA_DIR, EPG_DATABASE_URL, EPG_API_KEY, EPG_MAX_BODY_BYTES, "
                                   "EPG_MAX_WINDOW_S, EPG_LOG_FORMAT, ...); "
                                   "these flags override them. API documentation at /docs and /redoc.")
    p.add_argument("--host", help="interface to listen on (127.0.0.1)")
    p.add_argument("--port", type=int, help="TCP port (8000)")
    p.add_argument("--workers", type=int, help="worker processes (1)")
    p.add_argument("--model-dir", type=Path, help="folder of the model files (the shipped model's)")
    p.add_argument("--model-name", help="model file stem in --model-dir (default)")
    p.add_argument("--data-dir", type=Path, help="the store's folder: SQLite file, model and dataset files (./data)")
    p.add_argument("--database-url", help="the store's SQLAlchemy URL (default: SQLite in --data-dir)")
    p.add_argument("--log-format", choices=("text", "json"), help="json: one JSON object per line (text)")
    p.set_defaults(func=_serve)

    p = sub.add_parser("api-spec", help="write the service's OpenAPI document (api-spec/openapi.json)",
                       description="Generate the OpenAPI document from the app, as /openapi.json serves it.")
    p.add_argument("--out", type=Path, default=SPEC_PATH, help=f"output file ({SPEC_PATH})")
    p.add_argument("--check", action="store_true", help="write nothing; exit 2 if --out differs from the app's")
    p.set_defaults(func=_api_spec)


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from monitor.cli import load_settings
    from service.logs import log_config
    from service.settings import Settings

    overrides = {k: getattr(args, k) for k in _SERVE_FLAGS if getattr(args, k) is not None}
    settings = load_settings(Settings, "EPG_", **overrides)
    if not settings.model_path.exists():
        raise ParameterError(f"model {settings.model_path}: no such file (--model-dir, --model-name)")
    _migrate(settings.store_url)
    # uvicorn's workers build the app from the environment: hand them the flags the same way
    os.environ.update({f"EPG_{k.upper()}": str(v) for k, v in overrides.items()})
    with _metrics_folder(settings.workers):
        try:
            uvicorn.run("service.app:create_app", factory=True, host=settings.host, port=settings.port,
                        workers=settings.workers, log_config=log_config(settings), access_log=settings.access_log)
        except KeyboardInterrupt:  # SIGTERM/Ctrl-C after uvicorn's graceful shutdown: a normal stop
            pass
    return 0


@contextmanager
def _metrics_folder(workers: int) -> Iterator[None]:
    """With several workers, prometheus-client's multiprocess mode: a temporary folder for the workers' metric
    files (set before they start, removed when the server stops); one the environment names already is kept."""
    from service.metrics import MULTIPROC_ENV

    if workers < 2 or os.environ.get(MULTIPROC_ENV):
        yield
        return
    with tempfile.TemporaryDirectory(prefix="epg-metrics-") as folder:
        os.environ[MULTIPROC_ENV] = folder
        try:
            yield
        finally:
            del os.environ[MULTIPROC_ENV]


def spec_text() -> str:
    """The OpenAPI document of an app with default settings, as the committed file holds it."""
    from service.app import create_app

    return json.dumps(create_app().openapi(), indent=1, sort_keys=True) + "\n"


def _migrate(url: str) -> None:
    """Bring the store to this code's schema once, here, before uvicorn starts its workers (each worker only
    checks it: several processes migrating one SQLite file at once would race)."""
    import sqlalchemy.exc

    from monitor.store import db

    try:
        engine = db.engine_for(url)
        db.upgrade(engine)
        engine.dispose()
    except (sqlalchemy.exc.ArgumentError, sqlalchemy.exc.OperationalError) as exc:
        raise ParameterError(f"store {url}: {exc}") from None


def _api_spec(args: argparse.Namespace) -> int:
    text = spec_text()
    if args.check:
        if not args.out.exists() or args.out.read_text() != text:
            raise ParameterError(f"{args.out} differs from the app's OpenAPI document: run epg api-spec")
        print(f"{args.out} is up to date")
        return 0
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0
