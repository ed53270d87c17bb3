"""Service settings (pydantic-settings; environment variables with the prefix ``FLEETPLAN_``).

Built explicitly by the caller (``Settings()`` reads the environment at that moment); never at import.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["Settings", "is_loopback"]


class Settings(BaseSettings):
    """Every knob of ``fleetplan serve``; e.g. ``FLEETPLAN_WORKERS=4``, ``FLEETPLAN_DB_PATH=/data/s.sqlite3``."""

    model_config = SettingsConfigDict(env_prefix="FLEETPLAN_", extra="ignore")

    host: str = Field("127.0.0.1", description="interface the REST API binds to")
    port: int = Field(8000, ge=0, le=65535, description="REST API port")
    viz_port: int = Field(8080, ge=0, le=65535, description="viser 3D scene port (0 picks a free one)")
    viz: bool = Field(True, description="start the viser scene beside the API")
    default_scenario: str = Field("crossing", description="shipped scenario the scene opens with")
    db_path: Path = Field(Path("var/fleetplan.sqlite3"), description="SQLite file of saved scenarios")
    recordings_dir: Path = Field(Path("var/recordings"), description="where the scene writes recordings and snapshots")
    map_dirs: list[Path] = Field(default_factory=list, description="extra folders to look up map files in")

    workers: int = Field(2, ge=1, le=64, description="planning worker processes")
    queue_size: int = Field(8, ge=0, le=10_000, description="jobs that may wait for a worker")
    candidate_workers: int = Field(1, ge=1, le=64, description="processes per job for candidates (1: in the job)")
    job_history: int = Field(2000, ge=1, description="most finished jobs kept for GET /api/plans/{id}")
    job_ttl_s: float = Field(600.0, gt=0, description="a finished job is kept this long (s), within job_history")
    job_history_cells: int = Field(
        64 * 1024 * 1024, ge=1, description="most map cells the kept finished jobs' scenarios hold together"
    )
    job_history_bytes: int = Field(
        192 * 1024 * 1024,
        ge=1,
        description="most bytes the kept finished jobs' maps and plans hold together (the newest is always kept)",
    )
    stop_grace_s: float = Field(
        1.0, ge=0, description="a job past its time limit by more than max(10 %, this) is killed (its best plan kept)"
    )

    max_cells: int = Field(1_048_576, ge=1, description="largest map (cells) a request may plan on")
    max_robots: int = Field(512, ge=1, description="most robots in one request")
    max_hidden_obstacles: int = Field(65_536, ge=0, description="most hidden obstacle cells in one request")
    max_body_bytes: int = Field(4 * 1024 * 1024, ge=1024, description="largest request body (413 beyond)")
    max_inflight_body_bytes: int = Field(
        12 * 1024 * 1024,
        ge=1024,
        description="request bodies read and parsed at once, in bytes together (at least one max_body_bytes); "
        "more wait their turn, then 429",
    )
    max_time_limit_s: float = Field(60.0, gt=0, description="cap on a request's time_limit_s")
    retry_after_s: int = Field(2, ge=1, description="Retry-After of a 429/503 when the queue is full")
    sync_wait_slack_s: float = Field(
        5.0, ge=0, description="POST /api/plan waits at most 1.1 × the capped time limit plus this (queueing)"
    )

    dask_scheduler: str | None = Field(None, description="tcp://host:8786 to run jobs and candidates on Dask")

    token: SecretStr | None = Field(
        None,
        min_length=16,
        description="API token: REST requests send `Authorization: Bearer <token>`, the scene `?token=<token>`; "
        "required when host is not a loopback address",
    )
    cors_origins: list[str] = Field(default_factory=list, description="origins allowed to call the API (CORS off)")

    @property
    def loopback(self) -> bool:
        """Whether ``host`` is a loopback address (then no token is required)."""
        return is_loopback(self.host)

    def exposure_error(self) -> str | None:
        """Why these settings must not serve (a non-loopback address without a token), or None."""
        if self.token is None and not self.loopback:
            return (
                f"host {self.host} can be reached from other machines: set FLEETPLAN_TOKEN (16 characters or more) "
                "to serve there, or bind 127.0.0.1"
            )
        return None

    def token_value(self) -> str | None:
        token = self.token
        return token.get_secret_value() if isinstance(token, SecretStr) else token  # (model_copy does not validate)


def is_loopback(host: str) -> bool:
    """``127.0.0.0/8``, ``::1`` or ``localhost``; anything else (``0.0.0.0`` too) can be reached from outside."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
