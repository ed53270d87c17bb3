"""What the planning service raises: a full queue, a service that cannot take work, an unknown job."""

from __future__ import annotations

from planner import FleetplanError

from ..errors import NotFound

__all__ = ["QueueFull", "ServiceUnavailable", "UnknownJob"]


class QueueFull(FleetplanError):
    """Too much work queued; try again after ``retry_after`` seconds."""

    def __init__(self, message: str, *, retry_after: float) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class ServiceUnavailable(FleetplanError):
    """The service cannot take work now (not started, or stopping); try again after ``retry_after`` seconds."""

    def __init__(self, message: str, *, retry_after: float) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class UnknownJob(NotFound):
    what = "planning job"
