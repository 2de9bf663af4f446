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


@pytest.fixture(scope="session")
def postgres_server():
    """One real PostgreSQL for the session (see tests/postgres_server.py); a skip when it cannot start."""
    from postgres_server import CannotStart, PostgresServer

    server = PostgresServer()
    try:
        server.start()
    except CannotStart as e:
        pytest.skip(f"PostgreSQL cannot start: {e}")
    yield server
    server.stop()


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.system)])
def store_url(request, tmp_path):
    """A fresh, empty store database: a SQLite file, then a database on the real PostgreSQL (a ``system`` test).
    Tests marked ``db`` use it, so each runs on both."""
    if request.param == "sqlite":
        return f"sqlite:///{tmp_path / 'epg.sqlite'}"
    return request.getfixturevalue("postgres_server").database()
