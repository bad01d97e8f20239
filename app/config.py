"""Settings, read from the environment with the prefix ACTFLEX_ (e.g. ACTFLEX_PORT=9000), and
from a `.env` file in the working folder (the environment wins over the file)."""

from __future__ import annotations

import os
from functools import lru_cache
from typing import Any, Literal

from pydantic import Field, SecretStr, field_serializer
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    """Every limit and location the service uses; the defaults run offline on one machine."""

    model_config = SettingsConfigDict(env_prefix="ACTFLEX_", extra="ignore", env_file=".env",
                                      env_file_encoding="utf-8")

    database_url: str = "sqlite:///./actflex.db"
    host: str = "127.0.0.1"
    port: int = 8000
    workers: int = 1  # worker processes the API starts; 0 runs none (use `actflex worker`)
    worker_nice: int = 10  # scheduling niceness added to worker processes
    viser_port: int = 8080  # the 3D view (viser), hosted by the API on `host`; 0 turns it off
    # Log lines on stderr (app/logs.py): "text", or "json" (one object a line, with the job,
    # step, worker and request ids); the level by name.
    log_format: Literal["text", "json"] = "text"
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"

    # Who may reach the API (see app/trust.py). With no API key in the store the service is
    # open, and then only on a loopback address. Host names (besides the loopback ones, this
    # machine's name and the bound address) the Host header may carry; "*" turns the check
    # off. Origins (besides the service's own) that may send state-changing requests.
    allowed_hosts: list[str] = []
    allowed_origins: list[str] = []
    # Admission control: queued jobs in all, and queued or running jobs per API key; past
    # either limit a submission gets a 429 with Retry-After.
    max_queued_jobs: int = 200
    max_jobs_per_key: int = 50

    # Uploads.
    max_upload_bytes: int = 20 * 1024 * 1024
    max_image_pixels: int = 40_000_000

    # Jobs: a worker holds a lease it renews every heartbeat; an expired lease means it died.
    lease_seconds: float = 15.0
    heartbeat_seconds: float = 3.0
    # How often an idle worker looks for a queued job (a read). A job queued on this machine
    # rings the idle workers' doorbells at once (app/store/doorbell.py): the looks are for
    # other machines' submissions (PostgreSQL) and expired leases.
    poll_seconds: float = 0.5
    max_job_attempts: int = 2  # after this many lost workers the job fails with worker_lost
    # The safety stop's flags for local workers (app/store/stop_line.py); empty: a folder of
    # this store's in /dev/shm (or the temporary folder where there is no /dev/shm).
    stop_dir: str = ""
    # Event streams (SSE) one API process holds at once; more answer 503 with Retry-After.
    max_event_streams: int = 1000
    # POST /api/cad/decode: child processes that decode, how many more may wait, and the
    # address space each child may take (a decompression bomb hits it, not the API).
    decode_workers: int = Field(1, ge=1)
    decode_queue: int = Field(3, ge=0)
    decode_memory_mb: int = Field(2048, ge=256)

    # Modules.
    # Reading a drawing's text with tesseract: on ("1"), off ("0"), or "cli" to run the
    # program per drawing instead of loading its library in the process.
    ocr: Literal["1", "0", "true", "false", "on", "off", "yes", "no", "cli"] = "1"
    # How the symbolic decoder finds a drawing's parts: the trained segmenter (learned), the
    # colour-region rules (rules), or the rules checked and completed by the segmenter (both).
    decoder: Literal["learned", "rules", "both"] = "both"
    default_model: str = "symbolic"
    default_models: dict[str, str] = {}  # per-module defaults, e.g. {"perception": "ollama:..."}
    model_retries: int = 2  # re-asks after an invalid answer
    # A goal model's plan against the symbolic decoder's counts of the same drawing
    # (app/pipeline/plan_check.py): one re-ask with the evidence, then a warning.
    goal_check: bool = True

    # Model servers. Keys come from the environment only and never enter the trace.
    ollama_base_url: str = "http://127.0.0.1:11434"
    openai_base_url: str | None = None  # e.g. http://127.0.0.1:8001/v1 (vLLM, LM Studio, cloud)
    openai_api_key: SecretStr | None = None
    # Per model id ("ollama:qwen2.5vl:7b") or provider ("ollama"): see app.llm.base.ModelOptions.
    model_options: dict[str, dict[str, Any]] = {}
    # Per model id or provider, what a million tokens cost: {"openai:gpt-4o-mini": {"input":
    # 0.15, "output": 0.6, "cached_input": 0.075}} (app.llm.base.ModelPrice); each trace row
    # then carries its cost, and a job's result the totals.
    model_prices: dict[str, dict[str, float]] = {}
    model_connect_timeout_s: float = 5.0
    model_read_timeout_s: float = 120.0  # longest silence while waiting for an answer
    model_deadline_s: float = 300.0  # one module call, HTTP retries and backoff included
    model_http_retries: int = 3  # on 429, 5xx and connection errors; never on other 4xx
    model_backoff_s: float = 0.5  # first backoff; doubles per retry, with jitter
    model_backoff_max_s: float = 10.0
    model_max_response_bytes: int = 2 * 1024 * 1024
    model_probe_timeout_s: float = 2.0  # GET /api/models asks each endpoint this long
    sqlite_busy_timeout_ms: int = 10_000

    # Robots: a directory of template files (and their urdf/) read besides robot_templates/;
    # empty: robot_templates/ only. Uploads (POST /api/robots) are kept in the store.
    robot_dir: str = ""
    # Where a process writes uploaded robots' files when it loads them; empty: a folder of
    # this user's in the temporary folder (actflex-robots-<uid>).
    robot_cache: str = ""
    max_urdf_bytes: int = 2 * 1024 * 1024
    max_robot_package_bytes: int = 64 * 1024 * 1024  # an uploaded package, unpacked
    robot_dry_run_timeout_s: float = 300.0  # a robot's dry run (own process) stops after this
    # Where an upload's dry run picks: every corner of the placement grid, or (quick) the
    # first corner only, a few seconds instead of 10-20 per upload.
    robot_dry_run: Literal["corners", "quick"] = "corners"

    # Motion.
    planner: str = "RRTConnect"
    planning_time_s: float = 1.0
    # A step whose motion fails (unreachable, no_path, grip_failed, dropped): "fail" ends the
    # job, "continue" records the failed step and goes on with the next one.
    step_failure_policy: Literal["fail", "continue"] = "fail"
    prompt_timeout_s: float = 3600.0  # an unanswered human prompt then follows the policy
    prompt_timeout_policy: Literal["skip", "fail"] = "fail"
    sim_pace: float = 0.0  # wall seconds per simulated second; 1.0 runs the cell in real time

    @field_serializer("openai_api_key", when_used="json")
    def _reveal_key(self, key: SecretStr | None) -> str | None:
        # The executor hands settings to worker processes as JSON; a masked key would break
        # them. repr() and str() still mask it.
        return key.get_secret_value() if key else None


@lru_cache
def get_settings() -> Settings:
    """The process-wide settings (cached; tests build their own `Settings`)."""
    return Settings()


def fresh_settings() -> Settings:
    """The settings as the environment and `.env` say now, rebuilt only when either changed:
    a decode asks several times, and building them takes ~20 ms."""
    env = tuple(sorted((k, v) for k, v in os.environ.items() if k.upper().startswith("ACTFLEX_")))
    try:
        dotenv = os.stat(".env").st_mtime_ns
    except OSError:
        dotenv = None
    return _settings_for(env, dotenv)


@lru_cache(maxsize=4)
def _settings_for(env: tuple[tuple[str, str], ...], dotenv: int | None) -> Settings:
    """Settings for one state of the environment and `.env` (the key; read by Settings)."""
    return Settings()
