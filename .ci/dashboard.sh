#!/usr/bin/env bash
# CI phase: the dashboard in a real browser (Debian's chromium, headless, driven by Playwright's Python package;
# never `playwright install`) against a real `epg serve`, with the screenshots of its main views copied to
# out/dashboard/ (or $1). Needs the apt package chromium; with EPG_REQUIRE_SYSTEM=1 a browser that cannot start
# fails the phase rather than skipping it.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/dashboard}
command -v chromium >/dev/null || { echo "dashboard: chromium is not installed (apt-get install chromium)" >&2; exit 1; }
mkdir -p "$out"
EPG_REQUIRE_SYSTEM=${EPG_REQUIRE_SYSTEM:-1} EPG_DASHBOARD_SHOTS="$out" \
    python3 -m pytest -q -p no:cacheprovider tests/service/test_dashboard_browser.py tests/service/test_routes_dashboard.py
ls -l "$out"
