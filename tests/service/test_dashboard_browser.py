"""The dashboard in a real browser: Debian's chromium, headless, driven by Playwright, against a real ``epg serve``
on loopback whose store is filled through the API. Screenshots of the main views are saved (the test's tmp dir;
a copy under ``$EPG_DASHBOARD_SHOTS``) and checked for content — the asset's name, its regime word, charts
drawn in the regime's colour — not for pixels; axe-core finds no serious or critical accessibility violation."""

from __future__ import annotations

import re

import pytest
from browser import axe_violations, launch, screenshot
from live_server import Server

pytestmark = [pytest.mark.system, pytest.mark.slow]

VIEWPORT = {"width": 1280, "height": 900}
LOADED = "body[data-loaded=true]"


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError as exc:
        pytest.skip(f"playwright is not installed (pip install playwright): {exc}")
    pw = sync_playwright().start()
    b = launch(pw)
    if isinstance(b, str):
        pw.stop()
        pytest.skip(b)
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def dash() -> Server:
    s = Server(workers=1)
    yield s
    s.stop()


@pytest.fixture
def page(browser):
    """A fresh page; a script error on it fails the test."""
    context = browser.new_context(viewport=VIEWPORT)
    p = context.new_page()
    errors: list[str] = []
    p.on("pageerror", lambda e: errors.append(str(e)))
    yield p
    context.close()
    assert not errors, f"the page threw: {errors}"


def test_without_the_store_routes_the_page_says_so(page, dash, tmp_path):
    """A service that has no asset, model or job routes (answering 404) is shown as such, not as broken."""
    for route in ("/v1/assets**", "/v1/models**", "/v1/jobs**"):
        page.route(f"{dash.url}{route}", lambda r: r.fulfill(status=404, json={"detail": "Not Found"}))
    page.goto(f"{dash.url}/")
    page.wait_for_selector(LOADED)
    assert "keeps no asset history" in page.inner_text("#assets-note")
    assert "no model registry" in page.inner_text("#model-note")
    assert "runs no jobs" in page.inner_text("#jobs-note")
    assert re.search(r"epg \S+ · ready", page.inner_text("#service"))
    assert page.is_hidden("#detail") and page.is_hidden("#findings-panel")
    screenshot(page, tmp_path, "no-store-routes", full_page=True)
    assert axe_violations(page) == []
