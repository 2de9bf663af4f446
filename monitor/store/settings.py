"""Where the store is: ``EPG_DATA_DIR`` / ``EPG_DATABASE_URL`` (the service's settings extend these, so the
service, the CAN monitor and ``epg db`` read one definition)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from monitor.store.db import default_url


class StoreSettings(BaseSettings):
    """``database_url`` empty: the SQLite file ``epg.sqlite`` in ``data_dir``."""

    model_config = SettingsConfigDict(env_prefix="EPG_", env_file=".env", extra="ignore", frozen=True)

    data_dir: Path = Field(Path("data"), description="the store's folder: the SQLite file, model and dataset files")
    database_url: str | None = Field(None, description="SQLAlchemy URL, e.g. postgresql+psycopg://u:p@host/epg")
    history_max_age_days: float | None = Field(90.0, gt=0, description="an asset's classifications older than this "
                                                                       "are deleted as new ones are written "
                                                                       "(none: kept however old)")
    history_max_windows: int | None = Field(100_000, ge=1, description="most classifications kept per asset, the "
                                                                       "newest (none: no limit)")
    summary_windows: int = Field(20, ge=1, le=10_000, description="windows the asset summary's verdict is over")

    @property
    def store_url(self) -> str:
        return self.database_url or default_url(self.data_dir)
