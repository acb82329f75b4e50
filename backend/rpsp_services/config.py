"""Settings shared by the API, the worker and the CLI (pydantic-settings; read from the environment).

Nothing here is read at import time: build a :class:`Settings` when needed.
Environment variables: ``REDIS_URL`` (no prefix; unset = embedded mode), ``RPSP_API_TOKEN``,
``RPSP_CORS_ORIGINS`` (comma-separated) and ``RPSP_<FIELD>`` for every other field (e.g. ``RPSP_MAX_POSES``).
"""

from __future__ import annotations

import os

from pydantic import AliasChoices, Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="RPSP_", extra="ignore", frozen=True, populate_by_name=True)

    # ---- deployment -------------------------------------------------------------------------------
    redis_url: str | None = Field(
        None, validation_alias=AliasChoices("REDIS_URL", "RPSP_REDIS_URL"),
        description="Redis URL; unset = embedded mode (memory cache, in-process executor).")
    cache_redis_url: str | None = Field(
        None, validation_alias=AliasChoices("RPSP_CACHE_REDIS_URL", "cache_redis_url"),
        description="Redis URL of the evaluation cache's own instance (bounded, maxmemory-policy allkeys-lru); "
        "unset = the cache shares redis_url's instance with the job store and broker.")
    api_token: str | None = Field(
        None, validation_alias=AliasChoices("RPSP_API_TOKEN"),
        description="If set, every /api/v1 route needs 'Authorization: Bearer <token>'.")
    cors_origins: str = Field(
        "", validation_alias=AliasChoices("RPSP_CORS_ORIGINS"),
        description="Comma-separated origins allowed by CORS ('*' for any).")
    key_prefix: str = Field("rpsp", description="Prefix of every Redis key the service writes.")

    # ---- request limits ---------------------------------------------------------------------------
    max_body_bytes: int = Field(4_000_000, ge=1_000, description="Largest request body (bytes) -> 413.")
    max_poses: int = Field(10_000, ge=1, description="Most poses in one kinematics request.")
    max_trajectory_samples: int = Field(20_000, ge=4, description="Most trajectory samples (n_samples, len(t)).")
    max_t_end: float = Field(10.0, gt=0, description="Longest forward-dynamics simulation (s).")
    max_forward_wall_s: float = Field(10.0, gt=0, description="Wall-time budget of one forward simulation (s).")
    max_n_h: int = Field(64, ge=2, description="Largest workspace grid size along h.")
    max_n_phi: int = Field(64, ge=2, description="Largest workspace grid size along each angle.")
    max_population: int = Field(500, ge=2, description="Largest optimiser population.")
    max_iterations: int = Field(1_000, ge=1, description="Most optimiser iterations.")
    max_evaluations: int = Field(50_000, ge=1, description="Largest population x iterations of one job.")
    max_sweep_designs: int = Field(40_000, ge=1, description="Largest n_a x n_alpha of one sweep.")
    max_batch_designs: int = Field(10_000, ge=1, description="Most designs in one evaluate_batch job.")
    max_jobs_per_client: int = Field(8, ge=1, description="Most queued+running jobs per client -> 429.")

    # ---- cache, jobs, executor --------------------------------------------------------------------
    cache_max_entries: int = Field(100_000, ge=1, description="Memory cache: LRU capacity (entries).")
    cache_ttl_s: int = Field(30 * 24 * 3600, ge=1, description="Redis cache: time to live of an entry (s).")
    job_ttl_s: int = Field(7 * 24 * 3600, ge=60, description="Redis job store: a finished job's lifetime (s).")
    processes: int = Field(default_factory=lambda: max(1, os.cpu_count() or 1), ge=1,
                           description="Embedded mode: size of the process pool that evaluates designs.")
    warm_start: bool = Field(True, description="Compile the kernels and start the process pools before the API "
                             "answers (/health), so the first request is as fast as later ones.")
    chunk_size: int = Field(4, ge=1, description="Designs per sweep/batch chunk (one Celery task each).")
    redis_socket_timeout_s: float = Field(1.0, gt=0, description="Redis socket (connect and I/O) timeout (s).")

    # ---- Celery -----------------------------------------------------------------------------------
    visibility_timeout_s: int = Field(60, ge=5, description="Broker visibility timeout: an unacked task is "
                                      "redelivered after this long (s).")
    chunk_soft_time_limit_s: int = Field(45, ge=1, description="Soft time limit of a chunk task (s).")
    job_soft_time_limit_s: int = Field(6 * 3600, ge=1, description="Soft time limit of an optimize task (s).")
    result_expires_s: int = Field(24 * 3600, ge=60, description="Celery result lifetime (s).")
    lease_ttl_s: int = Field(20, ge=2, description="An optimize job's owner lease (s); renewed while it runs.")
    watchdog_timeout_s: float = Field(
        180.0, ge=1, description="A queued or running job with no progress for this long gets its missing "
        "tasks re-sent (s; doubling after each re-send; Redis mode). At least the chunk hard time limit "
        "(chunk_soft_time_limit_s + 10) plus 1 s, so a chunk that is still running is never sent twice.")
    outage_wait_s: float = Field(
        60.0, ge=0, description="A worker task that meets a Redis outage waits this long for Redis to come "
        "back before handing its message back to the broker (s).")

    @model_validator(mode="after")
    def _watchdog_after_hard_limit(self):
        hard = self.chunk_soft_time_limit_s + 10
        if self.watchdog_timeout_s <= hard:
            raise ValueError(f"watchdog_timeout_s ({self.watchdog_timeout_s} s) must exceed a chunk's hard time "
                             f"limit, chunk_soft_time_limit_s + 10 = {hard} s (a running chunk would be re-sent)")
        return self

    @property
    def mode(self) -> str:
        return "redis" if self.redis_url else "memory"

    @property
    def cors_origin_list(self) -> list[str]:
        return [o.strip() for o in self.cors_origins.split(",") if o.strip()]
