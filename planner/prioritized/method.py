"""Method ``prioritized``: the fixed longest-first order, planned once; and the kernels' warm-up."""

from __future__ import annotations

import math
import time

import numpy as np

from ..base import SolveContext
from ..maps import GridMap
from ..objective import Objective
from ..result import PlanResult, Status
from ..scenario import Robot, Scenario
from .planner import PrioritizedPlanner

METHOD = "prioritized"


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) the space-time kernels of both collision models.

    The first call in a fresh install compiles for several seconds; a service calls this at start-up so that
    no plan's time limit is spent compiling.
    """
    grid = GridMap(np.zeros((2, 3), dtype=bool))
    robots = (Robot("a", (0.5, 0.5), (2.5, 0.5), 0.35), Robot("b", (2.5, 1.5), (0.5, 1.5), 0.35))
    for connectivity, margin in ((4, 0.0), (8, 0.05)):
        s = Scenario("warm-up", grid, robots, safety_margin=margin, connectivity=connectivity)
        planner = PrioritizedPlanner(s)
        result = planner.plan_order(planner.longest_first(), bound=(Objective.SOC, math.inf))
        planner.trajectories(result)


def solve(scenario: Scenario, *, time_limit_s: float, seed: int, context: SolveContext | None = None) -> PlanResult:
    """Method ``prioritized``: the fixed longest-first order, planned once."""
    ctx = context or SolveContext().start(time_limit_s)
    planner = PrioritizedPlanner(scenario)  # NoPathError: planner.solve() makes it a result
    order = planner.longest_first()
    result = planner.plan_order(order, deadline=ctx.deadline, stop_at_failure=True, check_cancel=ctx.check_cancel)
    if not result.complete:
        done = sum(p is not None for p in result.paths)
        if done == 0:
            why = (
                f"time limit reached before the first robot was planned: setting up the space-time search took "
                f"{time.monotonic() - ctx.started:.2f} s of the {ctx.deadline - ctx.started:.2f} s limit"
            )
        else:
            why = f"time limit reached after planning {done} of {planner.n_robots} robots"
        return PlanResult.failure(Status.TIMEOUT, METHOD, why)
    if result.failures:
        return PlanResult.failure(  # one priority order failed: no proof that no plan exists
            Status.UNSOLVED, METHOD, planner.describe_failure(result), diagnostics=planner.diagnostics(result)
        )
    return planner.to_plan(result, METHOD)
