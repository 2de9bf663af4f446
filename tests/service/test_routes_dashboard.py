"""The dashboard's files through TestClient: the page, its modules and the vendored uPlot are served from the
package, the regime colours are the figures' own, and nothing of it enters the API's OpenAPI document."""

from __future__ import annotations

import json
import re

from service.routes.dashboard import STATIC_DIR
from sim.colors import REGIME_COLORS


def test_page_and_its_files_are_served(client):
    page = client.get("/")
    assert page.status_code == 200 and page.headers["content-type"].startswith("text/html")
    linked = re.findall(r'(?:href|src)="(/dashboard/[^"]+)"', page.text)
    assert "/dashboard/js/app.js" in linked
    for path in linked:
        r = client.get(path)
        assert r.status_code == 200, path
    for module in (STATIC_DIR / "js").glob("*.js"):
        for dep in re.findall(r'from "\./([^"]+)"', module.read_text()):
            assert (STATIC_DIR / "js" / dep).is_file(), f"{module.name} imports {dep}"


def test_regime_colours_are_the_figures(client):
    css = client.get("/dashboard/regimes.css").text
    assert dict(re.findall(r"--regime-([\w]+): (#[0-9A-Fa-f]{6});", css)) == REGIME_COLORS


def test_uplot_is_vendored_with_its_version_and_licence(client):
    (folder,) = (STATIC_DIR / "vendor").glob("uplot-*")
    meta = json.loads((folder / "package.json").read_text())
    assert folder.name == f"uplot-{meta['version']}" and meta["license"] == "MIT"
    assert "The MIT License" in (folder / "LICENSE").read_text()
    assert f"(v{meta['version']})" in (folder / "uPlot.esm.js").read_text()[:400]
    assert client.get(f"/dashboard/vendor/{folder.name}/uPlot.esm.js").status_code == 200


def test_a_missing_file_is_a_404_and_no_path_escapes(client):
    assert client.get("/dashboard/js/nope.js").status_code == 404
    assert client.get("/dashboard/../app.py").status_code == 404
    assert client.get("/dashboard/%2e%2e/app.py").status_code == 404


def test_the_page_is_not_in_the_api_document(client):
    paths = client.get("/openapi.json").json()["paths"]
    assert "/" not in paths and not any(p.startswith("/dashboard") for p in paths)
