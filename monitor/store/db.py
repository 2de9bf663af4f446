"""Engines, sessions and migrations: the one place that knows which database the store runs on.

SQLite gets WAL (readers never block the writer), foreign keys and a busy timeout, so several uvicorn workers and
a job runner can share one file; PostgreSQL gets pre-pinged pooled connections. The schema is alembic's
(:func:`upgrade`), never ``create_all``, so a database made by one version is moved, not replaced, by the next.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import orjson
import sqlalchemy as sa
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.orm import DeclarativeBase, Session, sessionmaker

MIGRATIONS = Path(__file__).with_name("migrations")
SQLITE_FILE = "epg.sqlite"


class UtcDateTime(sa.types.TypeDecorator):
    """A UTC instant: stored naive (SQLite keeps no zone), always handed back zone-aware in UTC."""

    impl = sa.DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError(f"naive datetime {value!r}: give the store UTC-aware times")
        return value.astimezone(UTC).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect) -> datetime | None:
        return None if value is None else value.replace(tzinfo=UTC)


def utc_now() -> datetime:
    return datetime.now(UTC)


class Base(DeclarativeBase):
    """The store's tables (:mod:`monitor.store.tables`) share this metadata; alembic compares against it."""

    metadata = sa.MetaData(naming_convention={  # named constraints: alembic can alter them on SQLite too
        "ix": "ix_%(column_0_label)s", "uq": "uq_%(table_name)s_%(column_0_name)s",
        "ck": "ck_%(table_name)s_%(constraint_name)s",
        "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s", "pk": "pk_%(table_name)s"})
    type_annotation_map = {datetime: UtcDateTime, dict: sa.JSON, list: sa.JSON}


def default_url(data_dir: Path) -> str:
    """The SQLite file in ``data_dir``, the store when no URL is given."""
    return f"sqlite:///{Path(data_dir).resolve() / SQLITE_FILE}"


def _json(value: object) -> str:
    """JSON columns by orjson: a history row's spectrum is thousands of floats, which the stdlib encoder takes
    several times longer to write."""
    return orjson.dumps(value, option=orjson.OPT_SERIALIZE_NUMPY).decode()


def engine_for(url: str) -> Engine:
    """An engine for ``url`` (``sqlite:///PATH`` or ``postgresql+psycopg://...``), its folder made for SQLite."""
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        if parsed.database and parsed.database != ":memory:":
            Path(parsed.database).parent.mkdir(parents=True, exist_ok=True)
        engine = sa.create_engine(parsed, connect_args={"timeout": 30}, json_serializer=_json,
                                  json_deserializer=orjson.loads)
        sa.event.listen(engine, "connect", _sqlite_pragmas)
        return engine
    return sa.create_engine(parsed, pool_pre_ping=True, json_serializer=_json, json_deserializer=orjson.loads)


def _sqlite_pragmas(dbapi_connection, _record) -> None:
    cursor = dbapi_connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA busy_timeout=30000")
    cursor.close()


def sessions(engine: Engine) -> sessionmaker[Session]:
    """Session factory; objects stay readable after commit (the routes return them after the transaction)."""
    return sessionmaker(engine, expire_on_commit=False)


def _alembic_config(engine: Engine):
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS))
    config.attributes["engine"] = engine
    return config


def upgrade(engine: Engine, revision: str = "head") -> None:
    """Move the schema to ``revision`` (alembic); a no-op on a current database."""
    from alembic import command

    command.upgrade(_alembic_config(engine), revision)


def downgrade(engine: Engine, revision: str) -> None:
    from alembic import command

    command.downgrade(_alembic_config(engine), revision)


def revision_of(engine: Engine) -> str | None:
    """The database's schema revision (None: never migrated)."""
    from alembic.runtime.migration import MigrationContext

    with engine.connect() as connection:
        return MigrationContext.configure(connection).get_current_revision()


def head_revision() -> str:
    """The newest revision this code knows."""
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(_alembic_config(None)).get_current_head()


class SchemaOutOfDate(RuntimeError):
    """The database is behind (or ahead of) this code's schema: run ``epg db upgrade``."""


def check_current(engine: Engine) -> None:
    """Refuse to serve on a database whose schema is not this code's (data would be misread)."""
    have, want = revision_of(engine), head_revision()
    if have != want:
        raise SchemaOutOfDate(f"store {engine.url.render_as_string(hide_password=True)} is at schema revision "
                              f"{have or 'none'}, this code needs {want}: run `epg db upgrade`")
