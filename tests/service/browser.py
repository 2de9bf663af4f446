"""Debian's chromium, headless, driven by Playwright (the Python package; its own browser download is never
used: the machines have no internet), for the dashboard's tests; and the checks those tests make of a page."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

CHROMIUM = Path("/usr/bin/chromium")
#: no sandbox (root in CI), no GPU, and nothing that reaches for the network
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
AXE = Path(__file__).resolve().parent / "vendor" / "axe-core-4.14.1" / "axe.min.js"
#: where a copy of each screenshot goes when set (the note's docs/dashboard/)
SHOTS_ENV = "EPG_DASHBOARD_SHOTS"

#: the pixels of a chart's plotting area (uPlot's .u-over) that are within ``tol`` of ``rgb`` in each channel, or
#: darker than ``dark`` (luminance 0-255) when no colour is given; the canvas is read at its device pixels
_COUNT = """([selector, rgb, tol, dark]) => {
  const root = document.querySelector(selector);
  const canvas = root && root.querySelector("canvas");
  const over = root && root.querySelector(".u-over");
  if (!canvas || !over) return -1;
  const k = canvas.width / canvas.getBoundingClientRect().width;
  const c = canvas.getBoundingClientRect(), o = over.getBoundingClientRect();
  const x = Math.round((o.left - c.left) * k), y = Math.round((o.top - c.top) * k);
  const w = Math.round(o.width * k), h = Math.round(o.height * k);
  const d = canvas.getContext("2d").getImageData(x, y, w, h).data;
  let n = 0;
  for (let i = 0; i < d.length; i += 4) {
    if (d[i + 3] < 128) continue;
    const near = (j) => Math.abs(d[i + j] - rgb[j]) <= tol;
    if (rgb) { if (near(0) && near(1) && near(2)) n++; }
    else if (0.299 * d[i] + 0.587 * d[i + 1] + 0.114 * d[i + 2] < dark) n++;
  }
  return n;
}"""


def launch(playwright):
    """The browser, or the reason it cannot start (a string)."""
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is not installed (apt-get install chromium)"
    try:
        return playwright.chromium.launch(executable_path=str(CHROMIUM), args=ARGS, timeout=60_000)
    except Exception as exc:  # playwright's Error: the message says why (a missing library, a crash)
        return f"chromium cannot start: {exc}"


def chart_pixels(page, selector: str, rgb: tuple[int, int, int] | None = None, tol: int = 24,
                 dark: int = 110) -> int:
    """How many pixels of the chart under ``selector`` are drawn in ``rgb`` (or are dark, for a trace)."""
    return page.evaluate(_COUNT, [selector, list(rgb) if rgb else None, tol, dark])


def hex_rgb(color: str) -> tuple[int, int, int]:
    return tuple(int(color[i:i + 2], 16) for i in (1, 3, 5))


def axe_violations(page, impacts=("serious", "critical")) -> list[str]:
    """axe-core's violations of ``impacts`` on the page as it stands, one line each (rule, impact, the nodes)."""
    page.add_script_tag(path=str(AXE))
    result = page.evaluate("async () => await axe.run(document, {resultTypes: ['violations']})")
    return [f"{v['id']} ({v['impact']}): {v['help']} at {[n['target'] for n in v['nodes']][:5]}"
            for v in result["violations"] if v["impact"] in impacts]


def screenshot(page, tmp_path: Path, name: str, **kwargs) -> Path:
    """A screenshot under the test's tmp dir, copied to ``$EPG_DASHBOARD_SHOTS`` when set; its path."""
    path = tmp_path / f"{name}.png"
    (kwargs.pop("element", None) or page).screenshot(path=path, **kwargs)
    if os.environ.get(SHOTS_ENV):
        Path(os.environ[SHOTS_ENV]).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(os.environ[SHOTS_ENV]) / path.name)
    return path
