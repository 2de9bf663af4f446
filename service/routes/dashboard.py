"""The dashboard: ``GET /`` (the page) and its files under ``/dashboard/`` (plain HTML, ES modules, CSS and the
vendored uPlot, package data in ``service/static/``; no build step, no CDN). The page reads the same public API
as any client; ``/dashboard/regimes.css`` gives it the figures' colours (:data:`sim.colors.REGIME_COLORS`) as
CSS custom properties, so the palette has one home."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, Response
from fastapi.staticfiles import StaticFiles

from sim.colors import REGIME_COLORS

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
#: the page's files, mounted by the app at :data:`PREFIX`
PREFIX = "/dashboard"
static = StaticFiles(directory=STATIC_DIR)
router = APIRouter(include_in_schema=False)


def regimes_css() -> str:
    """``--regime-<word>: <colour>`` per regime, the classifier's words (``quasi_periodic``)."""
    return ":root {\n" + "".join(f"  --regime-{word}: {color};\n" for word, color in REGIME_COLORS.items()) + "}\n"


_CSS = regimes_css()


@router.get("/")
async def page() -> FileResponse:
    return FileResponse(STATIC_DIR / "index.html", media_type="text/html")


@router.get(f"{PREFIX}/regimes.css")
async def regime_colours() -> Response:
    return Response(_CSS, media_type="text/css", headers={"Cache-Control": "max-age=3600"})
