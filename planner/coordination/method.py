"""Method ``coordination``: the planner entry that ties the package together (see :mod:`planner.coordination`)."""

from __future__ import annotations

from dataclasses import replace

from ..base import SolveContext
from ..paths import plan_paths
from ..result import PlanResult, Status
from ..scenario import Scenario
from .problem import CoordinationOptions, CoordinationProblem
from .selection import run_candidates, select

__all__ = ["MAX_ROBOTS", "METHOD", "solve"]

METHOD = "coordination"
MAX_ROBOTS = 10


def solve(
    scenario: Scenario,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    options: CoordinationOptions | None = None,
) -> PlanResult:
    """Plan ``scenario`` by coordination-diagram velocity planning with distributed selection.

    Deterministic: ``seed`` is accepted for the common signature and not used.

    Raises:
        NoPathError: a robot has no collision-free path (:func:`planner.solve` makes it a result).
    """
    ctx = context if context is not None else SolveContext().start(time_limit_s)
    opts = options or CoordinationOptions()
    paths = plan_paths(scenario, given=ctx.paths)
    problem = CoordinationProblem.from_scenario(scenario, paths, step=opts.step)
    diag = problem.diagnostics()
    reason = problem.deadlock()
    if reason is not None:
        return PlanResult.failure(Status.INFEASIBLE, METHOD, reason, diagnostics={"coordination": diag})
    candidates, where = run_candidates(problem, ctx, opts)
    ids = problem.lattice.robot_ids
    diag = replace(diag, candidates=tuple(c.report(ids) for c in candidates), executor=where)
    best = select(candidates)
    if best is None:
        first = candidates[0].result
        status = Status.TIMEOUT if any(c.result.status is Status.TIMEOUT for c in candidates) else first.status
        why = next(c.result.reason for c in candidates if c.result.status is status)
        return PlanResult.failure(
            status, METHOD, f"no candidate found a schedule: {why}", diagnostics={"coordination": diag}
        )
    diag = replace(diag, schedule=best.result.schedule, selected=ids[best.result.owner])
    return PlanResult.success(scenario, METHOD, best.trajectories, diagnostics={"coordination": diag})
