"""Suite-wide: with ``EPG_REQUIRE_SYSTEM=1`` (CI), a ``system`` test that skips because its real component cannot
start fails instead, so that a missing component never passes unseen."""

import os

import pytest


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if report.skipped and item.get_closest_marker("system") and os.environ.get("EPG_REQUIRE_SYSTEM") == "1":
        report.outcome = "failed"
        reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
        report.longrepr = f"EPG_REQUIRE_SYSTEM=1 and this system test was skipped: {reason}"
    return report
