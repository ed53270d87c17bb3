"""What every planner shares: the solve signature and the per-call context (deadline, progress, cancel,
executor).

A planner is a callable ``solve(scenario, *, time_limit_s, seed, context=None) -> PlanResult``
(OMPL-style: a problem definition in, an answer with a status out). It never raises for "cannot": it
returns a non-solved :class:`~planner.result.PlanResult` with a reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from .executor import Executor
from .result import PlanResult
from .scenario import Scenario

__all__ = ["Cancelled", "IncumbentFn", "Planner", "ProgressFn", "SolveContext"]

#: ``progress(fraction_done in [0, 1], best objective so far or None)``
ProgressFn = Callable[[float, float | None], None]
#: ``incumbent(plan)``: a complete plan found while the search goes on, better than those offered before it
#: (anytime planners). Not validated yet: whoever keeps one (the service's workers, for the case that a job must
#: be stopped past its limit) validates it before use.
IncumbentFn = Callable[[PlanResult], None]


class Cancelled(Exception):
    """Raised inside a planner when its context was cancelled; :func:`planner.solve` turns it into a result."""


@dataclass
class SolveContext:
    """Per-call services for a planner.

    Attributes:
        deadline: ``time.monotonic()`` value after which the planner must stop (set by :meth:`start`).
        progress: optional callback, see :data:`ProgressFn`.
        should_stop: optional callable polled by long searches; True means cancelled.
        executor: where independent tasks (candidates, priority orders) run; None (the default) lets a
            planner choose (in-process, or its own worker processes when the work pays for them).
        paths: optional path hints, robot id → ``(M, 2)`` world polyline from its start to its goal (e.g. the
            visualiser's incrementally repaired D* Lite paths); planners that keep fixed paths use them
            instead of planning from scratch (see :func:`planner.paths.plan_paths`).
        incumbent: optional callback, see :data:`IncumbentFn`; planners call :meth:`offer`.
        rival_solved: optional callable: whether another planner of the same portfolio already has a complete
            plan (``auto`` sets it). A complete method whose anytime refinement is the portfolio's safety net
            (``lacam``) then stops at its first solution and leaves the cores to the others.
    """

    progress: ProgressFn | None = None
    should_stop: Callable[[], bool] | None = None
    executor: Executor | None = None
    paths: Mapping[str, npt.NDArray[np.float64]] | None = None
    deadline: float = float("inf")
    started: float = 0.0
    incumbent: IncumbentFn | None = None
    rival_solved: Callable[[], bool] | None = None

    def start(self, time_limit_s: float) -> SolveContext:
        self.started = time.monotonic()
        self.deadline = self.started + time_limit_s
        return self

    def time_left(self) -> float:
        return self.deadline - time.monotonic()

    def expired(self) -> bool:
        return time.monotonic() >= self.deadline

    def check_cancel(self) -> None:
        if self.should_stop is not None and self.should_stop():
            raise Cancelled("planning was cancelled")

    def report(self, fraction: float, best: float | None = None) -> None:
        if self.progress is not None:
            self.progress(min(1.0, max(0.0, float(fraction))), best)

    def sub(
        self,
        seconds: float,
        lo: float = 0.0,
        hi: float = 1.0,
        *,
        progress: ProgressFn | None = None,
        executor: Executor | None = None,
        incumbent: IncumbentFn | None = None,
        rival_solved: Callable[[], bool] | None = None,
    ) -> SolveContext:
        """A started child context for a part of the work (a portfolio member, an initial method): its own
        deadline ``seconds`` from now, this context's cancellation and path hints, ``executor`` (default: this
        context's), ``incumbent`` listener and ``rival_solved`` (default: none). Its progress maps to [lo, hi]
        of this context's unless ``progress`` replaces it."""

        def scaled(fraction: float, best: float | None) -> None:
            self.report(lo + (hi - lo) * fraction, best)

        child = SolveContext(
            progress=progress or scaled, should_stop=self.should_stop,
            executor=self.executor if executor is None else executor, paths=self.paths, incumbent=incumbent,
            rival_solved=rival_solved,
        )  # fmt: skip
        return child.start(max(seconds, 0.0))

    def offer(self, make: Callable[[], PlanResult]) -> None:
        """Hand a better complete plan to the :attr:`incumbent` listener; ``make()`` builds it only if one
        listens (building trajectories costs time)."""
        if self.incumbent is not None:
            self.incumbent(make())


class Planner(Protocol):
    def __call__(
        self, scenario: Scenario, *, time_limit_s: float, seed: int, context: SolveContext | None = None
    ) -> PlanResult: ...
