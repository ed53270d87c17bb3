"""Service settings (pydantic-settings; environment variables with the prefix ``FLEETPLAN_``).

Built explicitly by the caller (``Settings()`` reads the environment at that moment); never at import.
"""

from __future__ import annotations

import ipaddress
import socket
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

from pydantic import Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict

__all__ = ["AllowedHosts", "Settings", "host_name", "is_loopback"]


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
    allowed_hosts: list[str] = Field(
        default_factory=list,
        description="Host headers the API and the scene answer (JSON list; `*.example.com` for subdomains, `*` for "
        "any); loopback names are always allowed. Unset: loopback names only on a loopback host, else the machine's "
        "own names and IP addresses (no DNS rebinding: a page of another site reaches the server under its own name)",
    )
    max_saved_scenarios: int = Field(1000, ge=1, description="most saved scenarios (429 beyond)")
    max_saved_bytes: int = Field(
        256 * 1024 * 1024, ge=1024, description="most bytes the saved scenarios' documents hold together (413 beyond)"
    )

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

    def host_rule(self) -> AllowedHosts:
        """Which ``Host`` headers these settings answer (the API's middleware and the scene's handshake share it)."""
        if self.allowed_hosts:
            return AllowedHosts(frozenset(n.strip().lower().rstrip(".") for n in self.allowed_hosts), False)
        if self.loopback:
            return AllowedHosts(frozenset(), False)
        names = {socket.gethostname().lower(), socket.getfqdn().lower()}
        return AllowedHosts(frozenset(n for n in names if n), True)

    def token_value(self) -> str | None:
        token = self.token
        return token.get_secret_value() if isinstance(token, SecretStr) else token  # (model_copy does not validate)


@dataclass(frozen=True)
class AllowedHosts:
    """The ``Host`` names a server answers, against DNS rebinding (a page of another site whose name the attacker
    points at this server's address: its requests carry the attacker's name as ``Host``).

    Loopback names (``localhost``, ``127.0.0.0/8``, ``[::1]``) are always allowed: a rebound name is never one.
    ``names`` are exact names or ``*.suffix`` patterns (``*`` allows any); ``ip_literals`` allows any IP address
    as the ``Host`` (an address names no DNS entry, so nothing can be rebound to it).
    """

    names: frozenset[str]
    ip_literals: bool

    def allows(self, host_header: str | None) -> bool:
        host = host_name(host_header)
        if host is None:
            return False
        if is_loopback(host) or "*" in self.names or host in self.names:
            return True
        if any(n.startswith("*.") and host.endswith(n[1:]) for n in self.names):
            return True
        if self.ip_literals:
            try:
                ipaddress.ip_address(host)
                return True
            except ValueError:
                return False
        return False


def host_name(host_header: str | None) -> str | None:
    """The lower-case host of a ``Host`` header (``"[::1]:8000"`` → ``"::1"``), None when it has none."""
    if not host_header or any(c in host_header for c in "/?#@ \t"):
        return None
    try:
        host = urlsplit(f"//{host_header}").hostname
    except ValueError:
        return None
    return host.rstrip(".") if host else None


def is_loopback(host: str) -> bool:
    """``127.0.0.0/8``, ``::1`` or ``localhost``; anything else (``0.0.0.0`` too) can be reached from outside."""
    if host.strip("[]").lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False
