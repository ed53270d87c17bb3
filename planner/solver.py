""":func:`solve`, the one entry every caller (CLI, API, visualiser, bench) uses to run a planner.

It looks the method up in a :class:`~planner.registry.Registry` (default: the shipped planners of
:func:`planner.methods.default_registry`), runs it under its time limit, measures planning time, and passes
every solved plan through the independent validator: an unsafe plan is a bug and is never reported as
solved. The two honest "cannot" signals a planner may raise are turned into results here, once for every
method: :class:`~planner.errors.NoPathError` (a robot has no collision-free path: ``infeasible``, a proof),
:class:`~planner.base.Cancelled` (``timeout``) and :class:`~planner.errors.BudgetError` (a table beyond the
method's memory budget, ``planner/limits.py``: ``unsolved``).
"""

from __future__ import annotations

import logging
import time

from .base import Cancelled, SolveContext
from .errors import BudgetError, InputError, NoPathError, PlanViolation
from .limits import MAX_TIME_LIMIT_S
from .registry import MethodInfo, Registry
from .result import PlanResult, Status
from .scenario import Scenario
from .validate import validate_plan

__all__ = ["run_method", "solve"]

log = logging.getLogger(__name__)


def solve(
    scenario: Scenario,
    *,
    method: str | None = None,
    time_limit_s: float | None = None,
    seed: int | None = None,
    context: SolveContext | None = None,
    registry: Registry | None = None,
) -> PlanResult:
    """Plan ``scenario`` with ``method`` (default: the scenario's) and return a validated result.

    Raises :class:`~planner.errors.InputError` for an unknown method or a bad time limit or seed; "cannot
    plan" is a non-solved result, never an exception: also a method asked for more robots than it takes
    (``unsolved``, its limit in the reason; the scenario is valid, another method may plan it).
    """
    if registry is None:
        from .methods import default_registry  # here: the shipped methods' modules import this one

        registry = default_registry()
    reg = registry
    info = reg.get(method or scenario.method)
    name = info.name
    limit = scenario.time_limit_s if time_limit_s is None else float(time_limit_s)
    if not 0 < limit <= MAX_TIME_LIMIT_S:
        raise InputError(
            f"must be a positive number of seconds, at most {MAX_TIME_LIMIT_S:g}, got {limit:g}", field="time_limit_s"
        )
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise InputError(f"must be an integer >= 0, got {seed!r}", field="seed")
    too_many = info.too_many(scenario)
    if too_many is not None:
        return PlanResult.failure(Status.UNSOLVED, name, f"not started: {too_many}").with_planning_time(0.0)
    ctx = (context or SolveContext()).start(limit)
    try:
        return run_method(info, scenario, seed=scenario.seed if seed is None else seed, context=ctx)
    except NoPathError as exc:
        elapsed = time.monotonic() - ctx.started
        return PlanResult.failure(Status.INFEASIBLE, name, str(exc)).with_planning_time(elapsed)


def run_method(info: MethodInfo, scenario: Scenario, *, seed: int, context: SolveContext) -> PlanResult:
    """Run one registered planner in a started ``context`` (its deadline is the limit), turn a cancel into a
    ``timeout`` result, measure planning time and validate a solved plan (an unsafe one is never returned).
    :class:`~planner.errors.NoPathError` propagates (:func:`solve` makes it ``infeasible``; a portfolio
    knows it is a proof for every method). Used by :func:`solve` and by ``auto``'s members."""
    name = info.name
    t0 = time.perf_counter()
    if context.time_left() <= 0:
        return PlanResult.failure(Status.TIMEOUT, name, "not started: no time was left for this method")
    try:
        result = info.planner(scenario, time_limit_s=context.time_left(), seed=seed, context=context)
    except Cancelled as exc:
        result = PlanResult.failure(Status.TIMEOUT, name, f"cancelled: {exc}")
    except BudgetError as exc:  # the method cannot take this problem; another one may
        result = PlanResult.failure(Status.UNSOLVED, name, f"too large for this method: {exc}")
    elapsed = time.perf_counter() - t0
    result = result.with_planning_time(elapsed)
    if result.solved:
        try:
            validate_plan(scenario, result)
        except PlanViolation as exc:
            log.error("method %s produced an unsafe plan for %s: %s", name, scenario.name, exc)
            return PlanResult.failure(
                Status.UNSOLVED,
                result.method,
                f"internal error: the planner's plan failed validation ({exc}); it is not returned",
                diagnostics={**result.diagnostics, "validation_error": str(exc)},
            ).with_planning_time(elapsed)
    return result
