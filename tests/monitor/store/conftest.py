"""The store tests' fixture: a migrated store on each database of ``store_url``."""

import pytest

from monitor.store import db


@pytest.fixture
def store(store_url):
    """Sessions on a fresh store at this code's schema."""
    engine = db.engine_for(store_url)
    db.upgrade(engine)
    yield db.sessions(engine)
    engine.dispose()
