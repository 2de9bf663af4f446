"""The service's settings, in one place: ``EPG_``-prefixed environment variables or a ``.env`` file, overridden by
``epg serve``'s flags."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, SecretStr
from pydantic_settings import SettingsConfigDict

from monitor.models import DEFAULT_MODEL
from monitor.store.settings import StoreSettings


class Settings(StoreSettings):
    """Where the service listens, what it serves and what it accepts (and, from :class:`StoreSettings`, where it
    remembers)."""

    model_config = SettingsConfigDict(env_prefix="EPG_", env_file=".env", extra="ignore", frozen=True)

    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    workers: int = Field(1, ge=1, le=64, description="uvicorn worker processes")
    model_dir: Path = Field(DEFAULT_MODEL.parent, description="folder of the served model files (.skops + card)")
    model_name: str = Field(DEFAULT_MODEL.stem, description="the served model's file stem in model_dir")
    max_body_bytes: int = Field(64 * 2**20, ge=1024, description="request bodies over this are refused with 413")
    max_window_s: float = Field(60.0, gt=0, description="longest window accepted, in s")
    max_window_samples: int = Field(2_000_000, ge=2, description="most samples per channel accepted")
    max_sample_rate_hz: float = Field(1e6, gt=0, description="highest sample rate accepted (decimation cost)")
    max_batch_windows: int = Field(64, ge=1, description="most windows in one /v1/classify/batch request")
    api_key: SecretStr | None = Field(None, description="X-API-Key of the admin routes; none set: they answer 403")
    log_format: Literal["text", "json"] = Field("text", description="json: one JSON object per line")
    log_level: Literal["critical", "error", "warning", "info", "debug"] = "info"
    access_log: bool = True
    job_runner: bool = Field(True, description="epg serve starts a job runner process beside its workers (off: "
                                               "run epg worker elsewhere)")

    @property
    def model_path(self) -> Path:
        return self.model_dir / f"{self.model_name}.skops"
