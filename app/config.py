"""Settings, read from the environment with the prefix ACTFLEX_ (e.g. ACTFLEX_PORT=9000)."""

from __future__ import annotations

from functools import lru_cache

from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Every limit and location the service uses; the defaults run offline on one machine."""

    model_config = SettingsConfigDict(env_prefix="ACTFLEX_", extra="ignore")

    database_url: str = "sqlite:///./actflex.db"
    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = 1  # worker processes the API starts; 0 runs none (use `actflex worker`)

    # Uploads.
    max_upload_bytes: int = 20 * 1024 * 1024
    max_image_pixels: int = 40_000_000

    # Jobs: a worker holds a lease it renews every heartbeat; an expired lease means it died.
    lease_seconds: float = 15.0
    heartbeat_seconds: float = 3.0
    poll_seconds: float = 0.2  # how often an idle worker looks for a queued job
    max_job_attempts: int = 2  # after this many lost workers the job fails with worker_lost

    # Modules.
    default_model: str = "symbolic"
    model_retries: int = 2  # re-asks after an invalid answer
    sqlite_busy_timeout_ms: int = 10_000

    # Motion.
    planner: str = "RRTConnect"
    planning_time_s: float = 1.0


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached; tests build their own `Settings`)."""
    return Settings()
