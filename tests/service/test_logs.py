"""``--log-format json``: one JSON object per line, uvicorn's records included, without its coloured copy."""

from __future__ import annotations

import json
import logging
import logging.config

from service.logs import log_config
from service.settings import Settings


def test_json_lines(capsys):
    names = ("uvicorn", "uvicorn.error", "uvicorn.access", "service")
    saved = {n: (logging.getLogger(n).handlers[:], logging.getLogger(n).level, logging.getLogger(n).propagate)
             for n in names}
    try:
        logging.config.dictConfig(log_config(Settings(log_format="json")))
        logging.getLogger("uvicorn.error").info("Started server process [%d]", 7, extra={"color_message": "\x1b[36m"})
        logging.getLogger("service.models").warning("model %s", "x")
        lines = [json.loads(line) for line in capsys.readouterr().err.splitlines()]
    finally:
        for n, (handlers, level, propagate) in saved.items():
            logger = logging.getLogger(n)
            logger.handlers[:], logger.level, logger.propagate = handlers, level, propagate
    assert [(r["logger"], r["level"], r["message"]) for r in lines] == [
        ("uvicorn.error", "INFO", "Started server process [7]"), ("service.models", "WARNING", "model x")]
    assert all("color_message" not in r and "time" in r for r in lines)
