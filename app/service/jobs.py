"""The job model: a planning request and its life (:class:`Job`), its states, and the snapshot readers get.

A finished job keeps its summary, its result and its scenario (plan repair starts from it); the rest of the
request (path hints, a repair problem, the best plan so far) is let go when it becomes final. How much the
service keeps is bounded by age, count and the total map cells of the kept scenarios (``app/service/service.py``).
"""

from __future__ import annotations

import contextlib
import enum
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from planner import PlanResult, Scenario

__all__ = ["FINAL", "MAX_ERROR", "Job", "JobState", "JobView", "cut"]

MAX_ERROR = 1000  # characters of a job's error kept (a planner's exception text may hold a whole input)


def cut(text: str, limit: int = MAX_ERROR) -> str:
    """``text`` cut to ``limit`` characters, its start and end kept."""
    if len(text) <= limit:
        return text
    half = (limit - 9) // 2
    return f"{text[:half]} [...] {text[-half:]}"


class JobState(enum.StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


FINAL = frozenset({JobState.DONE, JobState.FAILED, JobState.CANCELLED})


@dataclass(frozen=True)
class JobView:
    """A consistent snapshot of a job for readers in other threads."""

    id: str
    state: JobState
    progress: float
    best: float | None
    method: str
    scenario_name: str
    result: PlanResult | None
    error: str | None
    created: float
    started: float | None
    finished: float | None
    time_limit_s: float = 0.0  # the capped limit the job runs under
    retries: int = 0  # times it was started again after its worker died while running it

    @property
    def final(self) -> bool:
        return self.state in FINAL


@dataclass(eq=False)
class Job:
    """A planning request and its life. Mutated only by the service's supervisor thread (under its lock)."""

    id: str
    scenario: Scenario
    method: str
    time_limit_s: float
    paths: Mapping[str, Any] | None = None
    repair: Any = None  # a planner.replan.RepairJob: the job repairs a plan instead of planning afresh
    scenario_name: str = ""
    created: float = field(default_factory=time.time)
    state: JobState = JobState.QUEUED
    progress: float = 0.0
    best: float | None = None
    result: PlanResult | None = None
    error: str | None = None
    started: float | None = None
    finished: float | None = None
    cancel_requested: float | None = None
    incumbent: PlanResult | None = None  # the best plan its planner reported so far (validated by the worker)
    launches: int = 0  # times a worker was given it (a worker that died before starting it is retried)
    retries: int = 0  # times it was started again on another worker after its worker died while running it
    _done: threading.Event = field(default_factory=threading.Event, repr=False)
    _listeners: list[Callable[[JobView], None]] = field(default_factory=list, repr=False)

    def __post_init__(self) -> None:
        if self.scenario is not None and not self.scenario_name:
            self.scenario_name = self.scenario.name

    def release_request(self) -> None:
        """Forget what a final job no longer needs (see the module docstring)."""
        self.paths = None
        self.repair = None
        self.incumbent = None

    def view(self) -> JobView:
        return JobView(
            self.id,
            self.state,
            self.progress,
            self.best,
            self.method,
            self.scenario_name,
            self.result,
            self.error,
            self.created,
            self.started,
            self.finished,
            self.time_limit_s,
            self.retries,
        )

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the job is final (True) or the timeout passes (False)."""
        return self._done.wait(timeout)

    def add_listener(self, fn: Callable[[JobView], None]) -> None:
        """Call ``fn(view)`` (in the supervisor thread) on every later progress or final event. A job that is
        already final sends no more events: check :attr:`final` after adding."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[JobView], None]) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    @property
    def final(self) -> bool:
        return self.state in FINAL
