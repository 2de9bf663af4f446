"""The store: what the service and the CAN monitor remember — assets, their classification history and latest
spectrum, the model registry and its activations, datasets and jobs — in SQLAlchemy 2 over SQLite (WAL, the
default, one file in the data folder) or PostgreSQL (by URL, for several replicas); the schema moves only by
alembic migrations (``epg db upgrade``). It lives below ``service/`` because the CAN monitor writes the same
history."""
