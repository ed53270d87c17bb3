"""Method ``lns`` (:func:`solve`), refinement of any plan (:func:`refine`) and the lattice check of a
plan (:func:`lattice_paths`); see :mod:`planner.lns`."""

from __future__ import annotations

import inspect
import logging
import time
from collections.abc import Collection
from dataclasses import replace
from typing import Any

import numpy as np

from .. import _lns_core as lcore
from .. import lacam, prioritized, priority_search
from ..base import Planner, SolveContext
from ..errors import NoPathError
from ..geometry import polyline_length
from ..grid import padded_index
from ..prioritized import LatticePath, Objective, PrioritizedPlanner
from ..result import PlanResult, Status
from ..scenario import Scenario
from .search import DEFAULT_NEIGHBORHOOD, LNSSearch

log = logging.getLogger(__name__)

METHOD = "lns"
PRIORITIZED = "prioritized"
DEFAULT_INITIAL_SHARE = 0.5


# ---------------------------------------------------------------------------------------------- plans
def warm_up() -> None:
    """Load the goal-based neighbourhood's kernel (:func:`planner._lns_core.late_passes`) on a tiny input."""
    z = np.zeros(1, dtype=np.int64)
    lcore.late_passes(z, z, z, np.full(1, -1, dtype=np.int64), z)


def lattice_paths(planner: PrioritizedPlanner, plan: PlanResult) -> list[LatticePath] | None:
    """The plan's trajectories as paths on the planner's lattice (scenario order), or None when a sample is
    off the lattice (a time not a whole number of steps, a point neither a cell centre nor its exact end)."""
    if not plan.solved or len(plan.trajectories) != planner.n_robots:
        return None
    tau, g = planner.time_step, planner.scenario.grid
    by_id = {t.robot_id: t for t in plan.trajectories}
    out = []
    for i, robot in enumerate(planner.scenario.robots):
        traj = by_id.get(robot.id)
        if traj is None:
            return None
        s = traj.samples
        steps = np.rint(s[:, 0] / tau).astype(np.int64)
        if np.abs(steps * tau - s[:, 0]).max() > 1e-6 * max(tau, 1.0) or steps[0] != 0:
            return None
        xy = s[:, 1:]
        rc = g.world_to_cell(xy)
        nodes = padded_index(rc[:, 0], rc[:, 1], planner._wp)
        off = np.hypot(*(xy - g.cell_center(rc)).T)
        r = planner._lattice_robot(i)
        for k in np.flatnonzero(off > 1e-6 * g.resolution):
            if r.start_node == planner._ncp and np.allclose(xy[k], r.start, atol=1e-9):
                nodes[k] = planner._ncp
            elif r.goal_node == planner._ncp + 1 and np.allclose(xy[k], r.goal, atol=1e-9):
                nodes[k] = planner._ncp + 1
            else:
                return None
        if nodes[0] != r.start_node or nodes[-1] != r.goal_node:
            return None
        # The arrival is the first sample of the final rest at the goal (a plan may pad every trajectory to
        # the makespan, as lacam's does; the lattice's robots rest at their goals after arriving anyway).
        away = np.flatnonzero(nodes != r.goal_node)
        end = int(away[-1]) + 2 if away.size else 1
        nodes, steps, xy = nodes[:end], steps[:end], xy[:end]
        out.append(LatticePath(nodes.astype(np.int64), steps, polyline_length(xy)))
    return out


#: The methods whose first plan ``lns`` refines, by name (imported directly, as ``auto`` does: the registry
#: lists ``lns`` itself, so asking it would make an import circle).
INITIAL_METHODS: dict[str, Planner] = {
    lacam.METHOD: lacam.solve,
    PRIORITIZED: prioritized.solve,
    priority_search.METHOD: priority_search.solve,
}


def default_initial() -> str:
    """The initial method: ``lacam`` (complete, and fast to a first plan at fleet scale)."""
    return lacam.METHOD


def has_first_solution_mode(method: Planner) -> bool:
    """Whether a planner callable takes ``anytime=False`` (stop at the first solution), as ``lacam`` does."""
    try:
        return "anytime" in inspect.signature(method).parameters
    except (TypeError, ValueError):
        return False


def refine(
    scenario: Scenario,
    plan: PlanResult,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    objective: Objective | str = Objective.GAMMA,
    neighborhood_size: int = DEFAULT_NEIGHBORHOOD,
    max_iterations: int | None = None,
    planner: PrioritizedPlanner | None = None,
    movable: Collection[int] | None = None,
    workers: int | None = None,
) -> PlanResult:
    """Improve a solved plan of ``scenario`` by LNS until the time limit; never worse than ``plan``.

    A plan that is not on the scenario's space-time lattice (see :func:`lattice_paths`) is returned as it is,
    with ``diagnostics["lns"]`` saying so. ``planner``: the scenario's planner to search with (default: a new
    one; plan repair passes one whose robots mid-move go on, see ``start_cells``); ``movable``: the robot
    indices that may be replanned (default: all); ``workers``: see :func:`solve`.
    """
    ctx = context or SolveContext().start(time_limit_s)
    if planner is None:
        try:
            planner = PrioritizedPlanner(scenario)
        except NoPathError:
            return plan.with_diagnostics(lns="no refinement: a robot has no path")
    paths = lattice_paths(planner, plan)
    if paths is None:
        return plan.with_diagnostics(lns="no refinement: the plan is not on the space-time lattice")
    search = LNSSearch(
        planner, objective=objective, seed=seed, context=ctx, neighborhood_size=neighborhood_size,
        max_iterations=max_iterations, movable=movable, workers=workers,
    )  # fmt: skip
    search.load(paths)
    initial = search.value()
    search.refine()
    return planner.to_plan(
        search.result(),
        plan.method,
        lns={**search.diagnostics(), "initial_objective": initial, "best_objective": search.value()},
    )


def solve(
    scenario: Scenario,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    objective: Objective | str = Objective.GAMMA,
    initial: str | Planner | None = None,
    initial_share: float = DEFAULT_INITIAL_SHARE,
    initial_refine_share: float = 0.0,
    neighborhood_size: int = DEFAULT_NEIGHBORHOOD,
    max_iterations: int | None = None,
    workers: int | None = None,
) -> PlanResult:
    """Method ``lns``: the initial method's first plan (or LNS2's repair when it has none), refined by LNS
    until the time limit (see the module).

    Args:
        objective: what refinement minimises (Γ or the sum of costs).
        initial: a registered method's name (default: :func:`default_initial`) or a planner callable. One
            with a first-solution mode (an ``anytime`` keyword, as ``lacam``) is asked for its first solution
            only, with the whole time limit as its bound, and LNS gets all the rest; any other gets
            ``initial_share`` of the time limit.
        initial_refine_share: the share of the time limit an initial method with a first-solution mode may
            spend refining its own plan before LNS (0: none, its first solution; measured not to pay,
            docs/lns.md).
        neighborhood_size: robots replanned per iteration.
        max_iterations: refinement iterations (default: until the time limit).
        workers: neighbourhoods replanned at once in MAPF mode, in threads (default: the context executor's
            workers, at most this machine's cores, else its cores; at most 4; ``auto`` runs it with one). The
            plan after a given number of iterations depends on the seed and on this number only.
    """
    ctx = context or SolveContext().start(time_limit_s)
    if callable(initial):
        first_planner, initial = initial, getattr(initial, "__name__", "custom")
    else:
        initial = initial or default_initial()
        if initial == METHOD:
            raise ValueError("the initial method of lns cannot be lns")
        if initial not in INITIAL_METHODS:
            raise ValueError(
                f"lns starts from one of {', '.join(INITIAL_METHODS)} or a planner callable, not {initial!r}"
            )
        first_planner = INITIAL_METHODS[initial]
    if not 0 < initial_share <= 1:
        raise ValueError(f"initial_share must be in (0, 1], got {initial_share!r}")
    if not 0 <= initial_refine_share < 1:
        raise ValueError(f"initial_refine_share must be in [0, 1), got {initial_refine_share!r}")
    diag: dict[str, Any] = {"initial_method": initial}
    first: PlanResult | None = None
    if initial != PRIORITIZED:  # before LNS's own set-up: the two never hold their tables at the same time
        if has_first_solution_mode(first_planner):
            anytime = initial_refine_share > 0
            sub = ctx.sub((initial_refine_share if anytime else 1.0) * ctx.time_left(), 0.0, 0.0)
            first = first_planner(scenario, time_limit_s=sub.time_left(), seed=seed, context=sub, anytime=anytime)
            diag["initial_mode"] = f"anytime for {initial_refine_share:.0%} of the limit" if anytime else "first"
        else:
            sub = ctx.sub(initial_share * ctx.time_left(), 0.0, 0.0)
            first = first_planner(scenario, time_limit_s=sub.time_left(), seed=seed, context=sub)
    try:
        planner = PrioritizedPlanner(scenario)
    except NoPathError as exc:
        if first is not None and first.solved:  # the initial method's own moves reach every goal: keep its plan
            out = first.with_diagnostics(**diag, lns=f"no refinement: {exc}")
            return replace(out, method=METHOD, note=f"lns returned the plan of {initial} unrefined ({exc})")
        return PlanResult.failure(Status.INFEASIBLE, METHOD, str(exc))
    search = LNSSearch(
        planner, objective=objective, seed=seed, context=ctx, neighborhood_size=neighborhood_size,
        max_iterations=max_iterations, workers=workers,
    )  # fmt: skip
    paths = None
    if first is not None:
        paths = lattice_paths(planner, first) if first.solved else None
        diag["initial_status"] = first.status.value
        if first.solved and first.metrics is not None:
            diag["first_sum_of_costs"] = first.metrics.sum_of_costs
            diag["initial_first_solution_s"] = first.diagnostics.get("first_solution_s")
        if first.solved and paths is None and has_first_solution_mode(first_planner) and ctx.time_left() > 0:
            # Off the lattice (lacam's 8-connected disc mode: its step is res·√2 / v_min): LNS cannot edit it,
            # so the initial method gets the rest of the time for its own anytime refinement (seeded: the same
            # first solution, then improvements; its first plan if the rerun ends without one).
            sub = ctx.sub(ctx.time_left(), 0.0, 1.0)
            again = first_planner(scenario, time_limit_s=sub.time_left(), seed=seed, context=sub, anytime=True)
            first = again if again.solved else first
            diag["initial_mode"] = "first, then anytime (off the lattice)"
        if first.solved and paths is None:  # a valid plan LNS cannot edit: better than risking a timeout
            out = first.with_diagnostics(**diag, lns="the initial plan is off the space-time lattice: not refined")
            return replace(out, method=METHOD, note=f"lns returned the plan of {initial} unrefined (off the lattice)")
    if paths is not None:
        search.load(paths)
        diag["start"] = "initial method"
    else:
        # Prioritized planning is the repair's first step when nobody collides (each robot's path with the
        # fewest collisions with those before it is then its earliest collision-free one): run it once.
        graph = search.initial_soft()
        if graph is None:
            return PlanResult.failure(
                Status.TIMEOUT,
                METHOD,
                "time limit reached while building the repair's initial solution",
                diagnostics=diag,
            )
        diag["start"] = "repair" if graph else "initial method"
        if initial == PRIORITIZED:
            diag["initial_status"] = "infeasible" if graph else Status.SOLVED.value
        graph = search.repair(graph)
        if graph:
            pairs = search._pairs(graph)
            return PlanResult.failure(
                Status.TIMEOUT,
                METHOD,
                f"time limit reached while repairing: {pairs} pairs of robots still collide "
                f"(initial method {initial}: {diag['initial_status']})",
                diagnostics={**diag, **search.diagnostics()},
            )
    search.first_solution_s = time.monotonic() - ctx.started
    diag["first_solution_s"] = search.first_solution_s
    diag["initial_objective"] = search.value()
    search.refine()
    diag["best_objective"] = search.value()
    return planner.to_plan(search.result(), METHOD, **diag, **search.diagnostics())
