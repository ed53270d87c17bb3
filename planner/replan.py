"""Online replanning: repair a plan from time t after events, keeping it unchanged up to t.

The seed paper's robots replan in real time when what they sense differs from their map (Guo & Parker 2002,
the map-discrepancy assumption): here a :class:`FleetState` holds the scenario as the robots know it now, the
plan in force and one incremental D* Lite search per robot (Koenig & Likhachev 2002), and
:meth:`FleetState.repair` applies events (:mod:`planner.events`) at time t:

1. Every robot's state at t on the plan in force: its position and, for a robot between two cell centres, the
   centre it is heading for. A robot mid-move keeps going to that centre (the straight rest of the move it is
   on) instead of turning back to its own cell's, unless the new map blocks that move.
2. The repair scenario: the robots at those states, the new map and goals. When two robots are momentarily in
   one cell (not a valid start), the repair starts a little later on the current plan.
3. The affected robots: those an event names, those whose remaining trajectory now passes within their
   radius + margin of a newly blocked cell, and (freed cells) those whose D* Lite path got shorter. Their
   D* Lite searches are repaired incrementally; a robot with no path at all either makes the repair
   ``infeasible`` (a proof) or, with ``park_unreachable``, waits where it is.
4. Strategies, tried in turn until one gives a plan that passes the validator from t on
   (:func:`planner.validate.validate_plan` on the repair scenario): ``reprioritize`` plans only the affected
   robots in space-time around the others' unchanged trajectories; ``recoordinate`` runs method
   ``coordination`` on everybody's D* Lite paths (up to its robot limit); ``replan`` plans every robot afresh
   (prioritized, longest first). A strategy is anything with a ``name`` and ``__call__(problem, context)``
   returning a :class:`~planner.result.PlanResult` of the repair scenario, so an LNS refinement around the
   affected robots plugs in the same way. The result says which one ran (``diagnostics["repair"]``).
5. The new trajectories are spliced at t: up to t each robot's samples are the old ones.

Time-0 of the repair scenario is t. Exceptions are typed: :class:`~planner.events.EventError` (an event that
does not fit), :class:`NotRepairable` (no solved plan to repair); "cannot plan" is a non-solved result.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from .base import Cancelled, SolveContext
from .coordination import MAX_ROBOTS as COORDINATION_MAX_ROBOTS
from .coordination import solve as coordinate
from .dstar import DStarLite, with_endpoints
from .errors import InputError, NoPathError, PlanViolation, ScenarioError
from .events import (
    AddRobot,
    BlockCells,
    Delay,
    Event,
    EventError,
    FreeCells,
    RemoveRobot,
    Sensed,
    SetGoal,
    Stop,
    event_from_dict,
    events_from_list,
)
from .geometry import segment_clearance
from .maps import GridMap
from .paths import make_dstar, polyline_arclength
from .prioritized import CollisionModel, PrioritizedPlanner
from .result import PlanResult, Status, Trajectory, compute_metrics
from .scenario import DEFAULT_RADIUS_FRACTION, Robot, Scenario
from .validate import validate_plan

__all__ = [
    "Event",
    "EventError",
    "FleetState",
    "NotRepairable",
    "Recoordinate",
    "RepairInfo",
    "RepairJob",
    "RepairProblem",
    "RepairStrategy",
    "Replan",
    "Reprioritize",
    "default_strategies",
    "event_from_dict",
    "events_from_list",
    "repair",
    "scenario_after",
    "sense",
    "splice",
]

log = logging.getLogger(__name__)

START_RETRY_STEPS = 30  # how often a repair start is moved later when robots share a cell at t
START_RETRY_S = 0.1  # by this much each time
_EPS_T = 1e-9


class NotRepairable(InputError):
    """There is no solved plan to repair (or it does not fit the scenario)."""


# ---------------------------------------------------------------------------------------------- sensing
def sense(
    grid: GridMap, hidden: Iterable[tuple[int, int]], positions: npt.ArrayLike, sensor_range: float
) -> list[tuple[tuple[int, int], int]]:
    """Hidden cells within ``sensor_range`` (m, from the disc centre to the nearest point of the cell's
    square) of any robot at ``positions`` ``(N, 2)``: ``(cell, index of the nearest robot)`` per cell."""
    left = list(hidden)
    if not left:
        return []
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    centres = grid.cell_center(np.array(left, dtype=np.int64))
    half = 0.5 * grid.resolution
    gap = np.maximum(np.abs(pos[:, None, :] - centres[None, :, :]) - half, 0.0)  # (N, K, 2)
    dist = np.hypot(gap[..., 0], gap[..., 1])
    seen = np.flatnonzero(dist.min(axis=0) <= sensor_range)
    return [(left[k], int(dist[:, k].argmin())) for k in seen.tolist()]


# ---------------------------------------------------------------------------------------------- splicing
def splice(old: Trajectory, t: float, new: Trajectory | None, *, hold_from: float | None = None) -> Trajectory:
    """The old trajectory up to ``t`` and then ``new`` (whose time 0 is ``t``; None: rest at the position at
    t). ``hold_from`` < t: the robot stood still from then to t (an added robot: from 0)."""
    s = old.samples
    cut = t if hold_from is None else hold_from
    head = s[s[:, 0] < cut - _EPS_T]
    p_cut = old.position_at(cut)
    rows = [head, [[cut, *p_cut]]]
    if cut < t - _EPS_T:
        rows.append([[t, *p_cut]])
    if new is not None and len(new.samples) > 1:
        tail = np.array(new.samples[1:], copy=True)
        tail[:, 0] += t
        rows.append(tail)
    samples = np.vstack([np.asarray(r, dtype=np.float64).reshape(-1, 3) for r in rows])
    return Trajectory(old.robot_id, old.radius, old.speed, samples)


def _shift(traj: Trajectory, t: float) -> Trajectory:
    """The part of ``traj`` from t on, with t as time 0."""
    s = traj.samples
    tail = s[s[:, 0] > t + _EPS_T].copy()
    tail[:, 0] -= t
    head = np.array([[0.0, *traj.position_at(t)]])
    return Trajectory(traj.robot_id, traj.radius, traj.speed, np.vstack([head, tail]))


# ---------------------------------------------------------------------------------------------- states
@dataclass(frozen=True)
class _State:
    position: tuple[float, float]
    entry: tuple[int, int] | None  # the cell centre it is heading for (None: free to go anywhere)


def _is_centre(grid: GridMap, p: npt.NDArray[np.float64]) -> bool:
    c = grid.cell_center(grid.world_to_cell(p))
    return bool(np.all(np.abs(c - p) <= 1e-9 * max(1.0, grid.resolution)))


def _state_at(grid: GridMap, traj: Trajectory, t: float) -> _State:
    """Position at t and, between cell centres, the next centre of the trajectory after t."""
    p = traj.position_at(t)
    pos = (float(p[0]), float(p[1]))
    if _is_centre(grid, p):
        return _State(pos, None)
    s = traj.samples
    for k in np.flatnonzero(s[:, 0] > t + _EPS_T).tolist():
        q = s[k, 1:]
        if np.hypot(*(q - p)) > 1e-9 and _is_centre(grid, q):
            rc = grid.world_to_cell(q)
            return _State(pos, (int(rc[0]), int(rc[1])))
    return _State(pos, None)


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


class RepairStrategy(Protocol):
    """A way to plan a :class:`RepairProblem`; returns a result of ``problem.scenario`` (any status)."""

    name: str
    needs_all_paths: bool

    def __call__(self, problem: RepairProblem, context: SolveContext) -> PlanResult: ...


def _index_maps(problem: RepairProblem) -> tuple[dict[int, tuple[int, int]], dict[str, int]]:
    ids = {r.id: i for i, r in enumerate(problem.scenario.robots)}
    return {ids[k]: v for k, v in problem.start_cells.items()}, ids


def _prioritized(problem: RepairProblem, only: Sequence[int], kept: Mapping[int, Trajectory]) -> PrioritizedPlanner:
    start_cells, _ = _index_maps(problem)
    s = problem.scenario
    model = CollisionModel.DISC if (kept or start_cells or s.connectivity == 8) else None
    return PrioritizedPlanner(s, start_cells=start_cells, only=only, collision_model=model)


def _plan_subset(problem: RepairProblem, context: SolveContext, method: str, ids: Sequence[str]) -> PlanResult:
    s = problem.scenario
    _, index = _index_maps(problem)
    only = {index[i] for i in ids}
    kept = {index[k]: tr for k, tr in problem.kept.items()}
    try:
        planner = _prioritized(problem, only, kept)
    except NoPathError as exc:
        return PlanResult.failure(Status.INFEASIBLE, method, str(exc))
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


# ---------------------------------------------------------------------------------------------- fleet
@dataclass
class _Edit:
    """The fleet after the events, before planning."""

    occupancy: npt.NDArray[np.bool_]
    robots: dict[str, Robot]  # id → robot (start as in the plan's scenario, the new goal)
    added: dict[str, Robot] = field(default_factory=dict)
    removed: set[str] = field(default_factory=set)
    named: set[str] = field(default_factory=set)  # robots an event names: always replanned
    stopped: set[str] = field(default_factory=set)
    waits: dict[str, float] = field(default_factory=dict)
    blocked: set[tuple[int, int]] = field(default_factory=set)
    freed: set[tuple[int, int]] = field(default_factory=set)


@dataclass
class _Prepared:
    t: float
    edit: _Edit
    problem: RepairProblem
    by_id: dict[str, Trajectory]
    kept_traj: dict[str, Trajectory]
    suffixes: dict[str, Trajectory]
    affected: set[str]
    parked: list[str]
    turned: list[str]


class _CutOff(Exception):
    def __init__(self, reason: str, robot: str | None, t: float, edit: _Edit) -> None:
        super().__init__(reason)
        self.reason, self.robot, self.t, self.edit = reason, robot, t, edit


class FleetState:
    """A fleet executing a plan: the scenario as the robots know it, the plan in force, one D* Lite search
    per robot kept across repairs.

    Args:
        scenario: the problem the plan solves (its map is the robots' map; ``hidden_obstacles`` are ignored).
        plan: a solved plan of it.
        strategies: tried in order (default: :func:`default_strategies`).
        park_unreachable: a robot that no longer has a path waits where it is (the others go on); otherwise
            such a repair is ``infeasible``.
    """

    def __init__(
        self,
        scenario: Scenario,
        plan: PlanResult,
        *,
        strategies: Sequence[RepairStrategy] | None = None,
        park_unreachable: bool = False,
    ) -> None:
        if not plan.solved or not plan.trajectories:
            raise NotRepairable(
                f"the plan is {plan.status.value}, not solved: there is nothing to repair", field="plan"
            )
        ids = [r.id for r in scenario.robots]
        if sorted(ids) != sorted(tr.robot_id for tr in plan.trajectories):
            raise NotRepairable("the plan's robots are not the scenario's robots", field="plan")
        self.scenario = scenario.replace(hidden_obstacles=()) if scenario.hidden_obstacles else scenario
        self.plan = plan
        self.version = 0
        self.park_unreachable = park_unreachable
        self._strategies = tuple(strategies) if strategies is not None else None
        self._dstar: dict[str, DStarLite] = {}

    # ------------------------------------------------------------------ D* Lite
    def prepare(self) -> None:
        """Build every robot's D* Lite search now (the first repair does it otherwise)."""
        for r in self.scenario.robots:
            self._dstar_path(self.scenario, r, None)

    def _dstar_path(self, scen: Scenario, robot: Robot, start_cell: tuple[int, int] | None) -> npt.NDArray[np.float64]:
        """The robot's D* Lite polyline from its start (via ``start_cell``) to its goal, repairing its search."""
        g = scen.grid
        occ = g.occupancy
        goal_cell = tuple(int(v) for v in g.world_to_cell(robot.goal))
        cell = start_cell or tuple(int(v) for v in g.world_to_cell(robot.start))
        inst = self._dstar.get(robot.id)
        c = inst.costs if inst is not None else None
        w = scen.weights
        if c is None or inst.goal != goal_cell or (c.rho, *c.alpha) != (w.rho, *w.alpha) or c.grid.shape != g.shape:
            inst = make_dstar(scen, robot)
            self._dstar[robot.id] = inst
        else:
            diff = np.argwhere(inst.costs.occupancy != occ)
            if diff.size:
                inst.update_cells(diff, occ[diff[:, 0], diff[:, 1]])
        inst.move_to(cell)
        try:
            gp = inst.plan()
        except NoPathError as exc:
            raise NoPathError(f"robot {robot.id!r}: {exc}", robot=robot.id) from None
        pts = with_endpoints(gp, robot.start, robot.goal)
        if start_cell is not None and len(pts) >= 2 and np.hypot(*(pts[1] - gp.points[0])) > 1e-12:
            pts = np.vstack([pts[:1], gp.points[:1], pts[1:]])  # keep going to the centre ahead
        return pts

    # ------------------------------------------------------------------ repair
    def check(self, t: float, events: Sequence[Event] = ()) -> None:
        """Raise what :meth:`repair` would raise for these events at ``t``, without planning (cheap: for a
        service that answers bad requests before queueing the repair)."""
        _check_time(t)
        self._repair_scenario(float(t), self._apply(events))

    def repair(
        self,
        t: float,
        events: Sequence[Event] = (),
        *,
        time_limit_s: float | None = None,
        seed: int | None = None,
        context: SolveContext | None = None,
    ) -> PlanResult:
        """Apply ``events`` at time ``t`` and repair the plan; on success the state moves on to the new plan.

        Returns the spliced plan (solved), or a non-solved result with a reason (the state is unchanged).
        Raises EventError for an event that does not fit the fleet, InputError for a bad ``t``.
        """
        _check_time(t)
        limit = self.scenario.time_limit_s if time_limit_s is None else float(time_limit_s)
        if not limit > 0:
            raise InputError(f"must be positive, got {limit}", field="time_limit_s")
        ctx = (context or SolveContext()).start(limit)
        t0, c0 = time.perf_counter(), time.process_time()
        strategies = self._strategies or default_strategies(len(self.scenario.robots), self.plan.method)
        try:
            prep = self._prepare(float(t), events, any(s.needs_all_paths for s in strategies), seed)
        except _CutOff as exc:
            return self._failure(Status.INFEASIBLE, exc.reason, exc.t, exc.edit, events, t0)
        t, edit, scen, problem = prep.t, prep.edit, prep.problem.scenario, prep.problem
        by_id, kept_traj, suffixes, affected = prep.by_id, prep.kept_traj, prep.suffixes, prep.affected
        parked, turned = prep.parked, prep.turned
        tried: list[tuple[str, str]] = []
        chosen: PlanResult | None = None
        strategy_name = None
        validation = cpu_validation = 0.0
        for strat in strategies:
            try:
                ctx.check_cancel()
            except Cancelled as exc:
                return self._failure(Status.TIMEOUT, f"cancelled: {exc}", t, edit, events, t0, tried)
            if ctx.expired():
                break
            res = strat(problem, ctx)
            if res.solved:
                tv, cv = time.perf_counter(), time.process_time()
                # robots whose trajectories from t are the old ones were validated with the old plan, and are
                # clear of the new cells (see _affected): checking the others and their pairs is exact
                changed = {tr.robot_id for tr in res.trajectories if tr is not suffixes.get(tr.robot_id)}
                try:
                    validate_plan(scen, res, only=changed)
                except PlanViolation as exc:
                    log.info("repair strategy %s gave a plan that fails validation: %s", strat.name, exc)
                    res = PlanResult.failure(Status.UNSOLVED, res.method, f"failed validation: {exc}")
                validation += time.perf_counter() - tv
                cpu_validation += time.process_time() - cv
            tried.append((strat.name, res.status.value))
            if res.solved:
                chosen, strategy_name = res, strat.name
                break
        if chosen is None:
            status = Status.TIMEOUT if ctx.expired() else Status.UNSOLVED
            why = "; ".join(f"{n}: {s}" for n, s in tried) or "no strategy ran"
            return self._failure(status, f"no repair found at t={t:g} s ({why})", t, edit, events, t0, tried)
        planning = time.perf_counter() - t0 - validation
        planning_cpu = time.process_time() - c0 - cpu_validation
        new_by_id = {tr.robot_id: tr for tr in chosen.trajectories}
        replanned = tuple(r.id for r in scen.robots if r.id in affected)
        trajs = []
        for r in scen.robots:
            new = new_by_id.get(r.id, kept_traj.get(r.id))
            if r.id in edit.added:
                base = Trajectory(r.id, r.radius, r.speed, np.array([[0.0, *r.start]]))
                trajs.append(splice(base, t, new, hold_from=0.0) if t > 0 else new)
            else:
                trajs.append(splice(by_id[r.id], t, new if r.id in affected else kept_traj[r.id]))
        full = self._full_scenario(scen, edit)
        info = RepairInfo(
            t, strategy_name, tuple(tried), replanned, tuple(parked), tuple(turned), tuple(events),
            planning, validation, planning_cpu,
        )  # fmt: skip
        result = PlanResult(
            Status.SOLVED, chosen.method, None, tuple(trajs),
            compute_metrics(trajs, full.weights, planning),
            {**chosen.diagnostics, "repair": info.to_dict()},
            _note(parked),
        )  # fmt: skip
        self.scenario, self.plan = full, result
        self.version += 1
        return result

    def problem(self, t: float, events: Sequence[Event] = (), *, seed: int | None = None) -> RepairProblem:
        """The repair problem at ``t`` after ``events``, with every robot's D* Lite path, without planning it
        (a robot cut off from its goal waits; see ``park_unreachable``): for a caller that plans it elsewhere,
        e.g. with a method of its choice on a planning service, and hands the plan back with :meth:`accept`.
        ``problem.scenario`` may start a little after ``t`` (see the module docstring): its time 0 is
        ``problem.t0``."""
        _check_time(t)
        try:
            return self._prepare(float(t), events, True, seed).problem
        except _CutOff as exc:
            raise NoPathError(exc.reason, robot=exc.robot) from None

    def accept(self, scenario: Scenario, plan: PlanResult) -> None:
        """Continue from a solved ``plan`` of ``scenario`` made elsewhere (the D* Lite searches are kept)."""
        if not plan.solved:
            raise NotRepairable(f"the plan is {plan.status.value}, not solved", field="plan")
        self.scenario = scenario.replace(hidden_obstacles=()) if scenario.hidden_obstacles else scenario
        self.plan = plan
        self.version += 1

    def _prepare(self, t: float, events: Sequence[Event], all_paths: bool, seed: int | None) -> _Prepared:
        edit = self._apply(events)
        t, scen, states = self._repair_scenario(t, edit)
        by_id = {tr.robot_id: tr for tr in self.plan.trajectories}
        kept_traj = {rid: _shift(by_id[rid], t) for rid in by_id if rid not in edit.removed}
        suffixes = dict(kept_traj)
        start_cells, turned = self._start_cells(scen, states)
        affected = self._affected(scen, edit, kept_traj, start_cells, turned)
        parked: list[str] = []
        try:
            scen, paths = self._paths(scen, affected, start_cells, parked)
        except NoPathError as exc:
            raise _CutOff(str(exc), exc.robot, t, edit) from None
        if all_paths:
            for r in scen.robots:
                if r.id not in paths:
                    paths[r.id] = self._safe_path(scen, r, start_cells.get(r.id))
        resting = set()  # stopped or parked robots rest where they are: the others plan around them
        for r in scen.robots:
            if r.id in affected and math.dist(r.start, r.goal) <= 1e-9 and r.id not in edit.waits:
                kept_traj[r.id] = Trajectory(r.id, r.radius, r.speed, np.array([[0.0, *r.start]]))
                resting.add(r.id)
        kept = {rid: tr for rid, tr in kept_traj.items() if rid not in affected or rid in resting}
        planned = tuple(r.id for r in scen.robots if r.id in affected and r.id not in resting)
        seed = self.scenario.seed if seed is None else int(seed)
        problem = RepairProblem(
            scen, kept, planned, start_cells, paths, dict(edit.waits), self.plan.method, seed, t, tuple(parked)
        )
        return _Prepared(t, edit, problem, by_id, kept_traj, suffixes, affected, parked, turned)

    # ------------------------------------------------------------------ steps
    def _apply(self, events: Sequence[Event]) -> _Edit:
        s = self.scenario
        g = s.grid
        edit = _Edit(np.array(g.occupancy, copy=True), {r.id: r for r in s.robots})
        for k, ev in enumerate(events):
            where = f"events[{k}]"
            if isinstance(ev, BlockCells | FreeCells | Sensed):
                cells = np.array(ev.cells, dtype=np.int64).reshape(-1, 2)
                inside = g.in_bounds(cells)
                if not inside.all():
                    bad = tuple(int(v) for v in cells[~inside][0])
                    raise EventError(f"cell {bad} is outside the {g.shape[0]}x{g.shape[1]} map", field=f"{where}.cells")
                occupied = not isinstance(ev, FreeCells)
                edit.occupancy[cells[:, 0], cells[:, 1]] = occupied
                for c in map(tuple, cells.tolist()):
                    (edit.blocked if occupied else edit.freed).add(c)
                    (edit.freed if occupied else edit.blocked).discard(c)
                if isinstance(ev, Sensed):
                    self._robot(edit, ev.robot, where)
                continue
            if isinstance(ev, AddRobot):
                r = ev.robot
                if r.id in edit.robots:
                    raise EventError(f"robot {r.id!r} is already in the fleet", field=f"{where}.robot.id", robot=r.id)
                radius = r.radius if r.radius > 0 else DEFAULT_RADIUS_FRACTION * g.resolution
                r = Robot(r.id, r.start, _centre(g, r.goal, where, r.id), radius, r.speed)
                edit.robots[r.id] = edit.added[r.id] = r
                edit.named.add(r.id)
                continue
            robot = self._robot(edit, ev.robot, where)
            if isinstance(ev, RemoveRobot):
                del edit.robots[robot.id]
                edit.added.pop(robot.id, None)
                edit.removed.add(robot.id)
                if not edit.robots:
                    raise EventError("the last robot cannot leave the fleet", field=f"{where}.robot", robot=robot.id)
            elif isinstance(ev, SetGoal):
                edit.robots[robot.id] = replace(robot, goal=_centre(g, ev.goal, f"{where}.goal", robot.id))
                edit.stopped.discard(robot.id)
            elif isinstance(ev, Stop):
                edit.stopped.add(robot.id)
            elif isinstance(ev, Delay):
                edit.waits[robot.id] = edit.waits.get(robot.id, 0.0) + ev.duration
            edit.named.add(robot.id)
        return edit

    @staticmethod
    def _robot(edit: _Edit, rid: str, where: str) -> Robot:
        if rid not in edit.robots:
            raise EventError(f"no robot {rid!r} in the fleet", field=f"{where}.robot", robot=rid)
        return edit.robots[rid]

    def _repair_scenario(self, t: float, edit: _Edit) -> tuple[float, Scenario, dict[str, _State]]:
        """The robots at their states at t (or a little later, when two share a cell at t)."""
        by_id = {tr.robot_id: tr for tr in self.plan.trajectories}
        g = self.scenario.grid.with_occupancy(edit.occupancy)
        step = START_RETRY_S
        for attempt in range(START_RETRY_STEPS + 1):
            states = {
                rid: _State(r.start, None) if rid in edit.added else _state_at(g, by_id[rid], t)
                for rid, r in edit.robots.items()
            }
            cells = [tuple(g.world_to_cell(st.position).tolist()) for st in states.values()]
            if len(set(cells)) == len(cells) or attempt == START_RETRY_STEPS:
                break
            t += step
        robots = []
        for rid, r in edit.robots.items():
            p = states[rid].position
            goal = p if rid in edit.stopped else r.goal
            robots.append(Robot(rid, p, goal, r.radius, r.speed))
        self._check_start(t, g, edit, robots)
        return t, _unchecked(self.scenario, grid=g, robots=tuple(robots)), states

    def _check_start(self, t: float, g: GridMap, edit: _Edit, robots: Sequence[Robot]) -> None:
        """Scenario's checks where they can fail: positions on the validated plan keep their clearance from
        the old map (planners keep radius + margin) and from each other, so only the robots an event names,
        added robots and those near newly blocked cells are checked in full; every goal must be unique."""
        suspects = set(edit.named) | set(edit.added) | set(edit.stopped)
        if edit.blocked:
            centres = g.cell_center(np.array(sorted(edit.blocked), dtype=np.int64))
            reach = max(self.scenario.clearance(r) for r in robots) + g.resolution
            pos = np.array([r.start for r in robots])
            near = np.hypot(*(pos[:, None, :] - centres[None, :, :]).transpose(2, 0, 1)).min(axis=1) <= reach
            suspects |= {r.id for r, n in zip(robots, near, strict=True) if n}
        try:
            sub = [r for r in robots if r.id in suspects]
            if sub:
                self.scenario.replace(grid=g, robots=tuple(sub))
            goal_cells = [tuple(g.world_to_cell(r.goal).tolist()) for r in robots]
            if len(set(goal_cells)) < len(goal_cells):
                seen: dict[tuple[int, int], str] = {}
                for r, c in zip(robots, goal_cells, strict=True):
                    if c in seen:
                        raise ScenarioError(
                            f"robots {seen[c]!r} and {r.id!r} share a goal cell {c}", field="goal", robot=r.id
                        )
                    seen[c] = r.id
            for rid in edit.added:
                a = next(r for r in robots if r.id == rid)
                for b in robots:
                    if b.id != rid and math.dist(a.start, b.start) < a.radius + b.radius:
                        raise ScenarioError(f"joins on top of robot {b.id!r}", field="start", robot=rid)
        except ScenarioError as exc:
            where = exc.field
            if exc.robot is not None and where and where.startswith("robots["):  # the index in the whole fleet
                k = next((i for i, r in enumerate(robots) if r.id == exc.robot), None)
                where = f"robots[{k}]{where[where.index(']') + 1 :]}" if k is not None else where
            raise EventError(
                f"the fleet at t={t:g} s is not a valid start: {exc.message}", field=where, robot=exc.robot
            ) from None

    def _start_cells(
        self, scen: Scenario, states: Mapping[str, _State]
    ) -> tuple[dict[str, tuple[int, int]], list[str]]:
        """Robots mid-move go on to the centre ahead when that move is still clear; the others turn back."""
        g = scen.grid
        ahead = [r for r in scen.robots if states[r.id].entry is not None]
        if not ahead:
            return {}, []
        p0 = np.array([r.start for r in ahead])
        p1 = g.cell_center(np.array([states[r.id].entry for r in ahead]))
        need = np.array([scen.clearance(r) for r in ahead])
        clear = segment_clearance(g, p0, p1, search_radius=float(need.max())) >= need - 1e-9
        out: dict[str, tuple[int, int]] = {}
        turned: list[str] = []
        for r, ok in zip(ahead, clear.tolist(), strict=True):
            entry = states[r.id].entry
            if not ok:
                turned.append(r.id)
            elif tuple(g.world_to_cell(r.start).tolist()) != entry:
                out[r.id] = entry
        return out, turned

    def _affected(
        self,
        scen: Scenario,
        edit: _Edit,
        kept: Mapping[str, Trajectory],
        start_cells: Mapping[str, tuple[int, int]],
        turned: Sequence[str],
    ) -> set[str]:
        out = set(edit.named) | set(turned) | set(edit.added)
        out |= {r.id for r in scen.robots if r.id in edit.stopped}
        g = scen.grid
        if edit.blocked:
            lo = g.cell_center(np.array(sorted(edit.blocked), dtype=np.int64)) - 0.5 * g.resolution
            hi = lo + g.resolution
            todo = [r for r in scen.robots if r.id in kept and r.id not in out]
            if todo:
                a, b, owner = [], [], []
                for k, r in enumerate(todo):
                    xy = kept[r.id].xy
                    a.append(xy[:-1] if len(xy) > 1 else xy)
                    b.append(xy[1:] if len(xy) > 1 else xy)
                    owner.append(np.full(len(a[-1]), k))
                d = _segment_square_distance(np.vstack(a), np.vstack(b), lo, hi).min(axis=1)
                need = np.array([scen.clearance(r) for r in todo])[np.concatenate(owner)]
                hit = np.unique(np.concatenate(owner)[d < need + 1e-9])
                out |= {todo[k].id for k in hit.tolist()}
        if edit.freed:
            for r in scen.robots:
                tr = kept.get(r.id)
                if tr is None or r.id in out or tr.length <= 1e-9:
                    continue
                try:
                    pts = self._dstar_path(scen, r, start_cells.get(r.id))
                except NoPathError:
                    continue
                if polyline_arclength(pts)[-1] < tr.length - 1e-6:
                    out.add(r.id)
        return out

    def _paths(
        self, scen: Scenario, affected: set[str], start_cells: Mapping[str, tuple[int, int]], parked: list[str]
    ) -> tuple[Scenario, dict[str, npt.NDArray[np.float64]]]:
        """D* Lite paths of the affected robots; robots without one are parked (or NoPathError)."""
        paths: dict[str, npt.NDArray[np.float64]] = {}
        for r in scen.robots:
            if r.id not in affected:
                continue
            if math.dist(r.start, r.goal) <= 1e-9:
                paths[r.id] = np.array([r.goal], dtype=np.float64)
                continue
            try:
                paths[r.id] = self._dstar_path(scen, r, start_cells.get(r.id))
            except NoPathError:
                if not self.park_unreachable:
                    raise
                parked.append(r.id)
                paths[r.id] = np.array([r.start], dtype=np.float64)
        if parked:
            robots = tuple(replace(r, goal=r.start) if r.id in parked else r for r in scen.robots)
            scen = scen.replace(robots=robots)
        return scen, paths

    def _safe_path(self, scen: Scenario, r: Robot, start_cell: tuple[int, int] | None) -> npt.NDArray[np.float64]:
        if math.dist(r.start, r.goal) <= 1e-9:
            return np.array([r.goal], dtype=np.float64)
        try:
            return self._dstar_path(scen, r, start_cell)
        except NoPathError:
            return np.array([r.start, r.goal], dtype=np.float64)  # a planner that needs it fails honestly

    def _full_scenario(self, scen: Scenario, edit: _Edit) -> Scenario:
        """The plan's scenario after the repair: the original starts (an added robot's where it joined), the
        new goals and map."""
        starts = {r.id: r.start for r in self.scenario.robots} | {k: r.start for k, r in edit.added.items()}
        robots = tuple(replace(r, start=starts[r.id]) for r in scen.robots)
        return _unchecked(self.scenario, grid=scen.grid, robots=robots)  # a record: its starts need no check

    def _failure(
        self,
        status: Status,
        reason: str,
        t: float,
        edit: _Edit,
        events: Sequence[Event],
        t0: float,
        tried: Sequence[tuple[str, str]] = (),
    ) -> PlanResult:
        info = RepairInfo(t, None, tuple(tried), (), (), (), tuple(events), time.perf_counter() - t0, 0.0)
        return PlanResult.failure(status, self.plan.method, reason, diagnostics={"repair": info.to_dict()})


def _segment_square_distance(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """``(S, P)`` exact distance from each segment ``a → b`` ``(S, 2)`` to each axis-aligned square
    ``[lo, hi]`` ``(P, 2)``: 0 when they meet, else the least of the end points' distances to the square and
    the corners' distances to the segment (a segment and a convex polygon apart)."""
    a = a[:, None, :]
    b = b[:, None, :]
    lo_, hi_ = lo[None], hi[None]

    def to_box(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        g = np.maximum(np.maximum(lo_ - p, p - hi_), 0.0)
        return np.hypot(g[..., 0], g[..., 1])

    best = np.minimum(to_box(a), to_box(b))
    ab = b - a
    ll = np.maximum((ab * ab).sum(-1), 1e-300)
    for cx, cy in (
        (lo_[..., 0], lo_[..., 1]),
        (lo_[..., 0], hi_[..., 1]),
        (hi_[..., 0], lo_[..., 1]),
        (hi_[..., 0], hi_[..., 1]),
    ):
        c = np.stack(np.broadcast_arrays(cx, cy), -1)
        u = np.clip(((c - a) * ab).sum(-1) / ll, 0.0, 1.0)
        d = c - a - u[..., None] * ab
        best = np.minimum(best, np.hypot(d[..., 0], d[..., 1]))
    # Liang–Barsky: does the segment cross the square?
    t0 = np.zeros(best.shape)
    t1 = np.ones(best.shape)
    for k in range(2):
        dk = np.broadcast_to(ab[..., k], best.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo_[..., k] - a[..., k]) / dk
            tb = (hi_[..., k] - a[..., k]) / dk
        flat = np.abs(dk) < 1e-300
        inside = (a[..., k] >= lo_[..., k]) & (a[..., k] <= hi_[..., k])
        t0 = np.where(flat, np.where(inside, t0, 2.0), np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, np.where(inside, t1, -1.0), np.minimum(t1, np.maximum(ta, tb)))
    return np.where(t0 <= t1, 0.0, best)


def _check_time(t: Any) -> None:
    if isinstance(t, bool) or not isinstance(t, int | float) or not (math.isfinite(t) and t >= 0):
        raise InputError(f"must be a finite time >= 0 (s), got {t!r}", field="t")


def _centre(grid: GridMap, xy: tuple[float, float], where: str, robot: str) -> tuple[float, float]:
    p = np.asarray(xy, dtype=np.float64)
    if not grid.contains(p):
        raise EventError(f"{tuple(xy)} is outside the map", field=where, robot=robot)
    c = grid.cell_center(grid.world_to_cell(p))
    return (float(c[0]), float(c[1]))


def _unchecked(s: Scenario, **changes: Any) -> Scenario:
    """``s`` with ``changes``, without :meth:`Scenario.check` (the caller has checked what can fail, or the
    scenario is a record, e.g. starts that a cell blocked long after the robots left)."""
    out = object.__new__(Scenario)
    for f in Scenario.__dataclass_fields__:
        object.__setattr__(out, f, changes.get(f, getattr(s, f)))
    if "grid" in changes:
        object.__setattr__(out, "map_spec", None)
    return out


def _note(parked: Sequence[str]) -> str | None:
    if not parked:
        return None
    return f"robot(s) {', '.join(parked)} cannot reach their goals on the known map and wait where they are"


def repair(
    scenario: Scenario,
    plan: PlanResult,
    t: float,
    events: Sequence[Event] = (),
    **options: Any,
) -> PlanResult:
    """One-shot :meth:`FleetState.repair` (``options``: ``time_limit_s``, ``seed``, ``context``,
    ``strategies``, ``park_unreachable``)."""
    kw = {k: options.pop(k) for k in ("strategies", "park_unreachable") if k in options}
    return FleetState(scenario, plan, **kw).repair(t, events, **options)


def scenario_after(scenario: Scenario, events: Sequence[Event], plan: PlanResult) -> Scenario:
    """The scenario a repaired ``plan`` solves (for a caller that only has the plan, e.g. from a worker
    process): the map with the events' cells applied, each robot from its trajectory's first to its last
    sample. A record, not re-checked (see :func:`_unchecked`)."""
    g = scenario.grid
    occ = np.array(g.occupancy, copy=True)
    for ev in events:
        if isinstance(ev, BlockCells | FreeCells | Sensed):
            cells = np.array(ev.cells, dtype=np.int64).reshape(-1, 2)
            occ[cells[:, 0], cells[:, 1]] = not isinstance(ev, FreeCells)
    robots = tuple(
        Robot(tr.robot_id, tuple(tr.xy[0]), tuple(tr.xy[-1]), tr.radius, tr.speed) for tr in plan.trajectories
    )
    return _unchecked(scenario.replace(hidden_obstacles=()), grid=g.with_occupancy(occ), robots=robots)


@dataclass(frozen=True, eq=False)
class RepairJob:
    """A repair to run elsewhere (a planning service's worker process): picklable, one call."""

    scenario: Scenario
    plan: PlanResult
    t: float
    events: tuple[Event, ...]

    def run(self, *, time_limit_s: float, seed: int | None = None, context: SolveContext | None = None) -> PlanResult:
        ctx = context or SolveContext()
        result = FleetState(self.scenario, self.plan).repair(
            self.t, self.events, time_limit_s=time_limit_s, seed=seed, context=ctx
        )
        ctx.report(1.0, result.metrics.performance_index if result.metrics else None)
        return result
