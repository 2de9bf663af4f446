"""The CAN monitor's settings, in one place: defaults here, overridden by ``EPG_CAN_*`` environment variables,
then by the command line."""

from __future__ import annotations

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class IngestSettings(BaseSettings):
    """``hop_s``: window hop (s); ``queue_frames``: frames the bus thread may queue before it drops (counted);
    ``stats_every_s``: a counters line every so many seconds (0: none); ``reopen_*``: the back-off between bus
    reopenings after a bus error; ``send_timeout_s``: how long a verdict frame's send is retried (ENOBUFS);
    ``skip_s``: in paced replay, silences longer than this are skipped (and reported)."""

    model_config = SettingsConfigDict(env_prefix="EPG_CAN_")

    hop_s: float = Field(0.5, gt=0)
    queue_frames: int = Field(200_000, ge=1)
    stats_every_s: float = Field(0.0, ge=0)
    reopen_first_s: float = Field(0.5, gt=0)
    reopen_max_s: float = Field(10.0, gt=0)
    send_timeout_s: float = Field(0.05, gt=0)
    skip_s: float = Field(5.0, gt=0)
    metrics_addr: str = "127.0.0.1"
