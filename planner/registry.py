"""Method names → planners, and :func:`solve`, the one entry every caller (CLI, API, visualiser, bench) uses.

The registry is built explicitly by :func:`default_registry` (nothing registers itself at import); the CLI's
``fleetplan methods`` and the API's ``GET /api/methods`` list its names. :func:`solve` runs a planner under
its time limit, measures planning time, and passes every solved plan through the independent validator:
an unsafe plan is a bug and is never reported as solved.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass

from .base import Cancelled, Planner, SolveContext
from .errors import InputError, PlanViolation
from .result import PlanResult, Status
from .scenario import Scenario
from .validate import validate_plan

__all__ = ["MethodInfo", "Registry", "default_registry", "solve"]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class MethodInfo:
    """A registered planner: name, entry point, one-line description, and its robot limit (None: none)."""

    name: str
    planner: Planner
    description: str
    max_robots: int | None = None


class Registry:
    """An ordered name → :class:`MethodInfo` map."""

    def __init__(self) -> None:
        self._methods: dict[str, MethodInfo] = {}

    def add(self, info: MethodInfo) -> None:
        if info.name in self._methods:
            raise ValueError(f"method {info.name!r} is already registered")
        self._methods[info.name] = info

    def names(self) -> list[str]:
        return list(self._methods)

    def get(self, name: str) -> MethodInfo:
        try:
            return self._methods[name]
        except KeyError:
            raise InputError(
                f"unknown method {name!r}; available: {', '.join(self._methods)}", field="method"
            ) from None

    def check(self, scenario: Scenario, method: str | None = None) -> MethodInfo:
        """The method that would plan ``scenario`` (default: the scenario's own), after checking that it can
        take it; raises :class:`~planner.errors.InputError` otherwise. Callers that queue work (the service)
        use this to answer bad requests at once."""
        info = self.get(method or scenario.method)
        if info.max_robots is not None and scenario.n_robots > info.max_robots:
            raise InputError(
                f"method {info.name!r} takes at most {info.max_robots} robots, the scenario has {scenario.n_robots}",
                field="robots",
            )
        return info

    def __iter__(self) -> Iterator[MethodInfo]:
        return iter(self._methods.values())

    def __contains__(self, name: object) -> bool:
        return name in self._methods


def default_registry() -> Registry:
    """The shipped planners, in the order the CLI lists them."""
    reg = Registry()
    from . import methods  # the planner modules; imported here so that `import planner` stays light

    methods.register_all(reg)
    return reg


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

    Raises :class:`~planner.errors.InputError` for an unknown method or a scenario the method cannot take;
    "cannot plan" is a non-solved result, never an exception.
    """
    reg = registry or default_registry()
    info = reg.check(scenario, method)
    name = info.name
    limit = scenario.time_limit_s if time_limit_s is None else float(time_limit_s)
    if not limit > 0:
        raise InputError(f"must be positive, got {limit}", field="time_limit_s")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise InputError(f"must be an integer >= 0, got {seed!r}", field="seed")
    ctx = (context or SolveContext()).start(limit)
    t0 = time.perf_counter()
    try:
        result = info.planner(scenario, time_limit_s=limit, seed=scenario.seed if seed is None else seed, context=ctx)
    except Cancelled as exc:
        result = PlanResult.failure(Status.TIMEOUT, name, f"cancelled: {exc}")
    elapsed = time.perf_counter() - t0
    result = result.with_planning_time(elapsed)
    if result.solved:
        ctx.offer(lambda: result)  # validation takes time too: a caller that must stop us then keeps this one
        try:
            validate_plan(scenario, result)
        except PlanViolation as exc:
            log.error("method %s produced an unsafe plan for %s: %s", name, scenario.name, exc)
            return PlanResult.failure(
                Status.INFEASIBLE,
                result.method,
                f"internal error: the planner's plan failed validation ({exc}); it is not returned",
                diagnostics={**result.diagnostics, "validation_error": str(exc)},
            ).with_planning_time(elapsed)
    return result
