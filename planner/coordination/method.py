"""Method ``coordination``: the planner entry that ties the package together (see :mod:`planner.coordination`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..base import SolveContext
from ..limits import COORDINATION_MAX_ROBOTS
from ..paths import constant_speed_trajectory, plan_paths
from ..result import PlanResult, Status
from ..scenario import Scenario
from ..validate import find_violations
from .problem import CoordinationOptions, CoordinationProblem
from .selection import run_candidates, select

__all__ = ["MAX_ROBOTS", "METHOD", "solve"]

METHOD = "coordination"
MAX_ROBOTS = COORDINATION_MAX_ROBOTS


def solve(
    scenario: Scenario,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    options: CoordinationOptions | None = None,
) -> PlanResult:
    """Plan ``scenario`` by coordination-diagram velocity planning with distributed selection.

    Deterministic: ``seed`` is accepted for the common signature and not used. When the robots' own paths at
    full speed are already collision-free (the validator's verdict), that plan is returned as it is: no
    schedule can be better.

    Raises:
        NoPathError: a robot has no collision-free path (:func:`planner.solve` makes it a result).
    """
    ctx = context if context is not None else SolveContext().start(time_limit_s)
    opts = options or CoordinationOptions()
    paths = plan_paths(scenario, given=ctx.paths)
    problem = CoordinationProblem.from_scenario(scenario, paths, step=opts.step)
    diag = problem.diagnostics()
    own = [constant_speed_trajectory(p.robot, p.points) for p in paths]
    if not find_violations(scenario, own, first_only=True):  # nobody needs to wait: the lower bound itself
        steps = np.array([diag.steps[rid] for rid in diag.robots], dtype=np.int64)
        schedule = np.minimum(np.arange(int(steps.max(initial=0)) + 1)[:, None], steps[None, :])
        diag = replace(diag, schedule=schedule, optimal_on_lattice=True, independent=True)
        return PlanResult.success(scenario, METHOD, own, diagnostics={"coordination": diag})
    reason = problem.deadlock()
    if reason is not None:  # a proof for these fixed paths only: other paths may well have a plan
        why = f"{reason} (on the fixed paths; other paths may have a plan)"
        return PlanResult.failure(Status.UNSOLVED, METHOD, why, diagnostics={"coordination": diag})
    candidates, where = run_candidates(problem, ctx, opts)
    ids = problem.lattice.robot_ids
    diag = replace(diag, candidates=tuple(c.report(ids) for c in candidates), executor=where)
    best = select(candidates)
    if best is None:
        first = candidates[0].result
        status = Status.TIMEOUT if any(c.result.status is Status.TIMEOUT for c in candidates) else first.status
        why = next(c.result.reason for c in candidates if c.result.status is status)
        if status is Status.INFEASIBLE:  # no schedule on the fixed paths: not a proof for the scenario
            status, why = Status.UNSOLVED, f"{why} (on the fixed paths; other paths may have a plan)"
        return PlanResult.failure(
            status, METHOD, f"no candidate found a schedule: {why}", diagnostics={"coordination": diag}
        )
    diag = replace(
        diag, schedule=best.result.schedule, selected=ids[best.result.owner], optimal_on_lattice=best.result.optimal
    )
    return PlanResult.success(scenario, METHOD, best.trajectories, diagnostics={"coordination": diag})
