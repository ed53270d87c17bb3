"""Method ``independent``: every robot drives its own D* Lite path at full speed, with no coordination.

The baseline of the decoupled method (Guo & Parker's step 1 alone) and the lower bound of every other
method's makespan and sum of costs. It is solved only when the independent paths happen not to collide;
otherwise it says which robots collide, where and when.
"""

from __future__ import annotations

from .base import SolveContext
from .paths import constant_speed_trajectory, plan_paths
from .result import PlanResult, Status
from .scenario import Scenario
from .validate import find_violations

__all__ = ["solve"]

METHOD = "independent"


def solve(scenario: Scenario, *, time_limit_s: float, seed: int, context: SolveContext | None = None) -> PlanResult:
    paths = plan_paths(scenario, given=context.paths if context else None)  # NoPathError: solve() reports it
    trajs = [constant_speed_trajectory(p.robot, p.points) for p in paths]
    clashes = find_violations(scenario, trajs, first_only=True)
    if clashes:
        return PlanResult.failure(
            Status.UNSOLVED,
            METHOD,
            f"the independent paths collide ({clashes[0]}); use a coordinating method",
            diagnostics={"path_lengths": [p.length for p in paths]},
        )
    return PlanResult.success(scenario, METHOD, trajs, diagnostics={"path_lengths": [p.length for p in paths]})
