"""Logging for ``epg serve``: uvicorn's own text format, or JSON lines (python-json-logger) for production log
collectors; one dict config for uvicorn's loggers and the service's."""

from __future__ import annotations

from pythonjsonlogger.core import RESERVED_ATTRS

from service.settings import Settings

_JSON_FIELDS = "%(asctime)s %(levelname)s %(name)s %(message)s"


def log_config(settings: Settings) -> dict:
    """A :func:`logging.config.dictConfig` dict for ``settings.log_format`` and ``settings.log_level``."""
    if settings.log_format == "json":
        formatter = {"()": "pythonjsonlogger.json.JsonFormatter", "fmt": _JSON_FIELDS,
                     "rename_fields": {"asctime": "time", "levelname": "level", "name": "logger"},
                     "reserved_attrs": [*RESERVED_ATTRS, "color_message"]}  # uvicorn's ANSI-coloured copy
        access = formatter
    else:
        formatter = {"()": "uvicorn.logging.DefaultFormatter", "fmt": "%(levelprefix)s %(name)s: %(message)s"}
        access = {"()": "uvicorn.logging.AccessFormatter",
                  "fmt": '%(levelprefix)s %(client_addr)s - "%(request_line)s" %(status_code)s'}
    level = settings.log_level.upper()
    return {
        "version": 1,
        "disable_existing_loggers": False,
        "formatters": {"default": formatter, "access": access},
        "handlers": {"default": {"class": "logging.StreamHandler", "formatter": "default", "stream": "ext://sys.stderr"},
                     "access": {"class": "logging.StreamHandler", "formatter": "access", "stream": "ext://sys.stdout"}},
        "loggers": {"uvicorn": {"handlers": ["default"], "level": level, "propagate": False},
                    "uvicorn.error": {"level": level},
                    "uvicorn.access": {"handlers": ["access"], "level": level, "propagate": False},
                    "service": {"handlers": ["default"], "level": level, "propagate": False}},
    }
