"""Repair strategies: what one plans (:class:`RepairProblem`), the built-in ones (``reprioritize``,
``recoordinate``, ``replan`` by default; ``reprioritize+lns`` on request), their default order, and how a
repair went (:class:`RepairInfo`)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .. import lns
from ..base import Cancelled, SolveContext
from ..coordination import MAX_ROBOTS as COORDINATION_MAX_ROBOTS
from ..coordination import solve as coordinate
from ..costgrid import CostGrid
from ..errors import NoPathError
from ..events import Event
from ..prioritized import CollisionModel, LatticePath, PrioritizedPlanner
from ..result import PlanResult, Status, Trajectory
from ..scenario import Scenario


# ---------------------------------------------------------------------------------------------- strategies
@dataclass(frozen=True, eq=False)
class RepairProblem:
    """What a repair strategy plans (times from t = 0).

    Attributes:
        scenario: the robots at their states at t, the new map and goals.
        kept: robot id → its unchanged trajectory from t, for every robot not affected.
        affected: the ids that must be planned anew (scenario order).
        start_cells: robot id → the cell a robot stopped mid-move drives to first.
        paths: robot id → ``(M, 2)`` D* Lite polyline from its state to its goal (affected robots; every robot
            when a strategy asked for all, see :attr:`RepairStrategy.needs_all_paths`).
        waits: robot id → seconds it must stand still first (delayed robots).
        method: the method of the plan being repaired.
        seed: the seed of the run.
        t0: the plan's time of the scenario's time 0 (the splice time).
        parked: robots cut off from their goals, waiting where they are (their goal is their start).
        cost_grids: clearance → the :class:`~planner.costgrid.CostGrid` of the new map (the affected robots'
            D* Lite searches, just updated): a strategy's planner may use them instead of building its own.
    """

    scenario: Scenario
    kept: Mapping[str, Trajectory]
    affected: tuple[str, ...]
    start_cells: Mapping[str, tuple[int, int]]
    paths: Mapping[str, npt.NDArray[np.float64]]
    waits: Mapping[str, float]
    method: str
    seed: int
    t0: float = 0.0
    parked: tuple[str, ...] = ()
    cost_grids: Mapping[float, CostGrid] = field(default_factory=dict)


class RepairStrategy(Protocol):
    """A way to plan a :class:`RepairProblem`; returns a result of ``problem.scenario`` (any status)."""

    @property
    def name(self) -> str: ...

    @property
    def needs_all_paths(self) -> bool: ...

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult: ...


def _index_maps(problem: RepairProblem) -> tuple[dict[int, tuple[int, int]], dict[str, int]]:
    ids = {r.id: i for i, r in enumerate(problem.scenario.robots)}
    return {ids[k]: v for k, v in problem.start_cells.items()}, ids


def _prioritized(
    problem: RepairProblem, only: Sequence[int] | None, kept: Mapping[int, Trajectory]
) -> PrioritizedPlanner:
    """The repair scenario's planner (``only``: the robots it plans; None: all, with their heuristics)."""
    start_cells, _ = _index_maps(problem)
    s = problem.scenario
    model = CollisionModel.DISC if (kept or start_cells or s.connectivity == 8) else None
    return PrioritizedPlanner(
        s, start_cells=start_cells, only=only, collision_model=model, cost_grids=problem.cost_grids
    )


def _plan_subset(problem: RepairProblem, context: SolveContext, method: str, ids: Sequence[str]) -> PlanResult:
    _, index = _index_maps(problem)
    only = {index[i] for i in ids}
    kept = {index[k]: tr for k, tr in problem.kept.items()}
    try:
        planner = _prioritized(problem, only, kept)
    except NoPathError as exc:
        return PlanResult.failure(Status.INFEASIBLE, method, str(exc))
    return _plan_with(planner, problem, context, method, only, kept)


def _plan_with(
    planner: PrioritizedPlanner,
    problem: RepairProblem,
    context: SolveContext,
    method: str,
    only: set[int],
    kept: Mapping[int, Trajectory],
) -> PlanResult:
    s = problem.scenario
    _, index = _index_maps(problem)
    order = sorted(only, key=lambda i: -int(planner.lower_bounds[i]))
    waits = {index[k]: math.ceil(v / planner.time_step - 1e-9) for k, v in problem.waits.items() if index[k] in only}
    result = planner.plan_around(order, kept, deadline=context.deadline, check_cancel=context.check_cancel, waits=waits)
    if not result.complete:
        return PlanResult.failure(Status.TIMEOUT, method, "time limit reached while repairing")
    if result.failures:
        return PlanResult.failure(Status.UNSOLVED, method, planner.describe_failure(result))
    trajs = tuple(planner.trajectory(i, result.paths[i]) if i in only else kept[i] for i in range(s.n_robots))
    # no metrics here: the repair computes them once, on the spliced plan
    return PlanResult(Status.SOLVED, method, None, trajs, None, {"time_step_s": planner.time_step})


@dataclass(frozen=True)
class Reprioritize:
    """Plan only the affected robots (longest first) in space-time around the others' kept trajectories."""

    name: str = "reprioritize"
    needs_all_paths: bool = False

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult:
        return _plan_subset(problem, context, "prioritized", problem.affected)


@dataclass(frozen=True)
class Replan:
    """Plan every robot afresh from its state at t (prioritized, longest first)."""

    name: str = "replan"
    needs_all_paths: bool = False

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult:
        s = problem.scenario
        still = {r.id for r in s.robots if math.dist(r.start, r.goal) <= 1e-9 and r.id not in problem.waits}
        rest = {
            r.id: Trajectory(r.id, r.radius, r.speed, np.array([[0.0, *r.start]])) for r in s.robots if r.id in still
        }
        moving = tuple(r.id for r in s.robots if r.id not in still)
        return _plan_subset(replace(problem, kept=rest), context, "prioritized", moving)


@dataclass(frozen=True)
class Recoordinate:
    """Method ``coordination`` on every robot's D* Lite path (robots keep their paths, only their timing is
    planned; Guo & Parker's velocity planning). Declines (``unsolved``) above its robot limit or with delays."""

    name: str = "recoordinate"
    needs_all_paths: bool = True

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult:
        s = problem.scenario
        if s.n_robots > COORDINATION_MAX_ROBOTS or problem.waits:
            return PlanResult.failure(Status.UNSOLVED, "coordination", "not applicable to this repair")
        ctx = replace(context, paths=dict(problem.paths))
        try:
            return coordinate(s, time_limit_s=max(context.time_left(), 1e-3), seed=problem.seed, context=ctx)
        except Cancelled as exc:
            return PlanResult.failure(Status.TIMEOUT, "coordination", f"cancelled: {exc}")


@dataclass(frozen=True)
class ReprioritizeLNS:
    """Re-prioritise the affected robots, then refine around them by LNS (:func:`planner.lns.refine`: MAPF-LNS,
    neighbourhoods of ``neighborhood_size`` robots replanned against all the others, kept when Γ improves)
    for at most ``budget_s`` of the repair's time (or ``max_iterations``).

    The robots LNS may move: the affected ones and the robots whose remaining trajectories pass through a
    cell the affected robots' new trajectories visit (those in their way), except robots that must keep
    still (delayed, stopped, parked, or resting at their goals). Robots mid-move still go on to the centre
    ahead. Needs the kept trajectories on the space-time lattice (a plan of ``prioritized``, ``lns`` or of an
    earlier repair of theirs, spliced at a lattice time); otherwise it returns the re-prioritised plan, and
    ``diagnostics["lns"]`` says why LNS did not run. Not in the default strategies: its set-up plans every
    robot's heuristic (about 0.4 ms a robot on a 64 x 40 warehouse), which alone exceeds a 100-robot repair's
    target (10 % of planning from scratch); it pays where the quality of the repaired plan matters more.
    """

    name: str = "reprioritize+lns"
    needs_all_paths: bool = False
    budget_s: float = 0.5
    neighborhood_size: int = lns.DEFAULT_NEIGHBORHOOD
    max_iterations: int | None = None

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult:
        s = problem.scenario
        _, index = _index_maps(problem)
        only = {index[i] for i in problem.affected}
        kept = {index[k]: tr for k, tr in problem.kept.items()}
        try:
            planner = _prioritized(problem, None, kept)  # every robot set up: LNS may move the kept ones
        except NoPathError as exc:
            return PlanResult.failure(Status.INFEASIBLE, "prioritized", str(exc))
        first = _plan_with(planner, problem, context, "prioritized", only, kept)
        if not first.solved:
            return first
        paths = lns.lattice_paths(planner, first)
        movable = self._movable(problem, planner, paths, only) if paths is not None else []
        why = None if paths is not None else "the kept trajectories are off the space-time lattice"
        why = why or (None if movable else "no robot to move")
        seconds = min(self.budget_s, context.time_left())
        why = why or (None if seconds > 0 else "no time left")
        if why is not None:
            return first.with_diagnostics(lns=f"not run: {why}")
        refined = lns.refine(
            s, first, time_limit_s=seconds, seed=problem.seed, context=context.sub(seconds),
            neighborhood_size=self.neighborhood_size, max_iterations=self.max_iterations, planner=planner,
            movable=movable,
        )  # fmt: skip
        assert paths is not None
        # robots LNS did not move keep their trajectories (the kept ones exactly as they were: not re-checked)
        trajs = tuple(
            old if np.array_equal(new.samples, planner.trajectory(i, paths[i]).samples) else new
            for i, (old, new) in enumerate(zip(first.trajectories, refined.trajectories, strict=True))
        )
        done = refined.diagnostics.get("lns", {})
        info = dict(done) if isinstance(done, Mapping) else {"note": str(done)}
        info["movable"] = [s.robots[i].id for i in movable]
        return PlanResult(Status.SOLVED, first.method, None, trajs, None, {**first.diagnostics, "lns": info})

    @staticmethod
    def _movable(
        problem: RepairProblem, planner: PrioritizedPlanner, paths: Sequence[LatticePath], only: set[int]
    ) -> list[int]:
        s = problem.scenario
        still = {i for i, r in enumerate(s.robots) if r.id in problem.waits or math.dist(r.start, r.goal) <= 1e-9}
        visited = np.unique(np.concatenate([planner.cells_visited(i, paths[i]) for i in sorted(only)] or [[]]))
        out = []
        for i in range(s.n_robots):
            if i in still:
                continue
            if i in only or np.isin(planner.cells_visited(i, paths[i]), visited).any():
                out.append(i)
        return out


def default_strategies(n_robots: int, method: str) -> tuple[RepairStrategy, ...]:
    """Re-prioritise the affected robots (fast: the others keep their trajectories), else plan everyone afresh
    (prioritized); small fleets planned by coordination then try re-coordinating (slower: seconds)."""
    small = n_robots <= COORDINATION_MAX_ROBOTS and method in ("coordination", "auto")
    last: tuple[RepairStrategy, ...] = (Recoordinate(),) if small else ()
    return (Reprioritize(), Replan(), *last)


# ---------------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class RepairInfo:
    """How a repair went (``PlanResult.diagnostics["repair"]``, as :meth:`to_dict`).

    ``t`` the splice time (it may be a little later than asked, see the module docstring), ``strategy`` the
    one whose plan was taken (None when none succeeded), ``tried`` every strategy run with its status,
    ``replanned`` the robots given new trajectories, ``parked`` those cut off from their goals (waiting),
    ``turned_back`` robots mid-move whose move ahead became blocked. Times: wall-clock planning (validation
    apart), validation, and the planning's CPU time (less sensitive to a busy machine).
    """

    t: float
    strategy: str | None
    tried: tuple[tuple[str, str], ...]
    replanned: tuple[str, ...]
    parked: tuple[str, ...]
    turned_back: tuple[str, ...]
    events: tuple[Event, ...]
    planning_time_s: float
    validation_time_s: float
    planning_cpu_s: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        return {
            "t": self.t,
            "strategy": self.strategy,
            "tried": [{"strategy": n, "status": s} for n, s in self.tried],
            "replanned": list(self.replanned),
            "parked": list(self.parked),
            "turned_back": list(self.turned_back),
            "events": [e.to_dict() for e in self.events],
            "planning_time_s": self.planning_time_s,
            "validation_time_s": self.validation_time_s,
            "planning_cpu_s": self.planning_cpu_s,
        }
