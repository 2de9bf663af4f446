"""alembic's environment: the engine comes from :func:`monitor.store.db.upgrade` (never a URL in an ini file)."""

from alembic import context

from monitor.store import tables  # noqa: F401  (the tables register on Base.metadata)
from monitor.store.db import Base

engine = context.config.attributes["engine"]
with engine.begin() as connection:
    context.configure(connection=connection, target_metadata=Base.metadata,
                      render_as_batch=connection.dialect.name == "sqlite")
    context.run_migrations()
