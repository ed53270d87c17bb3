"""The fleet state of plan repair: the scenario as the robots know it now, the plan in force and one
incremental D* Lite search per robot (Koenig & Likhachev 2002); :meth:`FleetState.repair` applies events at
time t and tries the strategies in turn (see :mod:`planner.replan`)."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from ..base import Cancelled, SolveContext
from ..costgrid import CostGrid
from ..dstar import DStarLite, with_endpoints
from ..errors import BudgetError, InputError, NoPathError, PlanViolation, ScenarioError
from ..events import AddRobot, BlockCells, Delay, Event, EventError, FreeCells, RemoveRobot, Sensed, SetGoal, Stop
from ..geometry import polyline_arclength, segment_clearance
from ..limits import MAX_SPEED_RATIO, MAX_TIME_LIMIT_S, MIN_RADIUS_FRACTION
from ..maps import GridMap
from ..paths import make_dstar
from ..result import PlanResult, Status, Trajectory, compute_metrics
from ..scenario import DEFAULT_RADIUS_FRACTION, Robot, Scenario
from ..validate import validate_plan
from .states import (
    _centre,
    _check_time,
    _FleetSamples,
    _moved,
    _note,
    _passing_near,
    _splice_all,
    _States,
    _unchecked,
    splice,
)
from .strategies import RepairInfo, RepairProblem, RepairStrategy, default_strategies

log = logging.getLogger(__name__)


START_RETRY_STEPS = 30  # how often a repair start is moved later when robots share a cell at t
START_RETRY_S = 0.1  # by this much each time


class NotRepairable(InputError):
    """There is no solved plan to repair (or it does not fit the scenario)."""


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


def _within_bounds(scenario: Scenario, robots: Sequence[Robot], new: Robot, where: str) -> None:
    """A robot joining the fleet keeps the scenario's physical bounds (``planner/limits.py``): its radius on this
    map, and the fleet's speed ratio (EventError naming the event's field)."""
    least = MIN_RADIUS_FRACTION * scenario.grid.resolution
    if new.radius < least:
        raise EventError(
            f"must be at least {least:g} m on this map, got {new.radius:g}", field=f"{where}.radius", robot=new.id
        )
    speeds = [r.speed for r in robots]
    if max(speeds) > MAX_SPEED_RATIO * min(speeds):
        raise EventError(
            f"{new.speed:g} m/s would make the fleet's fastest robot more than {MAX_SPEED_RATIO:g} times faster than "
            f"its slowest ({min(speeds):g} to {max(speeds):g} m/s)",
            field=f"{where}.speed",
            robot=new.id,
        )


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
        self._samples: _FleetSamples | None = None  # self.plan's trajectories in one array

    @property
    def searches(self) -> Mapping[str, DStarLite]:
        """The robots' D* Lite searches by id, kept across repairs (read-only; built by :meth:`prepare` or the
        first repair)."""
        return MappingProxyType(self._dstar)

    def _plan_samples(self) -> _FleetSamples:
        if self._samples is None or self._samples.trajectories != self.plan.trajectories:
            self._samples = _FleetSamples(self.plan.trajectories)
        return self._samples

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
        if (
            inst is None
            or c is None
            or inst.goal != goal_cell
            or (c.rho, *c.alpha) != (w.rho, *w.alpha)
            or c.grid.shape != g.shape
        ):
            inst = make_dstar(scen, robot)
            self._dstar[robot.id] = inst
        else:
            diff = np.argwhere(c.occupancy != occ)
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
        if not 0 < limit <= MAX_TIME_LIMIT_S:
            raise InputError(
                f"must be a positive number of seconds, at most {MAX_TIME_LIMIT_S:g}, got {limit}", field="time_limit_s"
            )
        ctx = (context or SolveContext()).start(limit)
        t0, c0 = time.perf_counter(), time.process_time()
        strategies = self._strategies or default_strategies(len(self.scenario.robots), self.plan.method)
        try:
            prep = self._prepare(float(t), events, any(s.needs_all_paths for s in strategies), seed)
        except _CutOff as exc:
            return self._failure(Status.INFEASIBLE, exc.reason, exc.t, exc.edit, events, t0)
        t, edit, scen, problem = prep.t, prep.edit, prep.problem.scenario, prep.problem
        suffixes = prep.suffixes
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
            try:
                res = strat(problem, ctx)
            except BudgetError as exc:  # this strategy cannot take the problem; the next may
                res = PlanResult.failure(Status.UNSOLVED, strat.name, f"too large: {exc}")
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
        # the chosen plan as validated, robot for robot (a strategy may give robots that were not affected new
        # trajectories too: replan and recoordinate plan everybody)
        new_by_id = {tr.robot_id: tr for tr in chosen.trajectories}
        changed = {rid for rid, tr in new_by_id.items() if tr is not suffixes.get(rid)}
        replanned = tuple(r.id for r in scen.robots if r.id in changed)
        present = [new_by_id[r.id] for r in scen.robots if r.id not in edit.added]
        spliced = {tr.robot_id: tr for tr in _splice_all(self._plan_samples(), scen.grid, t, present)}
        trajs = []
        for r in scen.robots:
            if r.id in edit.added:
                base = Trajectory(r.id, r.radius, r.speed, np.array([[0.0, *r.start]]))
                trajs.append(splice(base, t, new_by_id[r.id], hold_from=0.0) if t > 0 else new_by_id[r.id])
            else:
                trajs.append(spliced[r.id])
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
        try:  # without the cost grids: they are this fleet's searches', which its next repair changes
            return replace(self._prepare(float(t), events, True, seed).problem, cost_grids={})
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
        kept_traj = self._plan_samples().cut(scen.grid, t, [rid for rid in by_id if rid not in edit.removed])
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
            scen, kept, planned, start_cells, paths, dict(edit.waits), self.plan.method, seed, t, tuple(parked),
            self._cost_grids(scen, paths),
        )  # fmt: skip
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
                _within_bounds(self.scenario, [*edit.robots.values(), r], r, f"{where}.robot")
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

    def _repair_scenario(self, t: float, edit: _Edit) -> tuple[float, Scenario, _States]:
        """The robots at their states at t (or a little later, when two share a cell at t)."""
        fleet = self._plan_samples()
        g = self.scenario.grid.with_occupancy(edit.occupancy)
        ids = list(edit.robots)
        rows = np.array([-1 if rid in edit.added else fleet.index[rid] for rid in ids], dtype=np.int64)
        joining = rows < 0
        joined_at = np.array([edit.robots[rid].start for rid in ids if rid in edit.added]).reshape(-1, 2)
        step = START_RETRY_S
        for attempt in range(START_RETRY_STEPS + 1):
            at, ahead, _ = fleet.at(g, t)
            pos, entry = at[np.maximum(rows, 0)], ahead[np.maximum(rows, 0)]
            pos[joining], entry[joining] = joined_at, -1
            if len(np.unique(g.world_to_cell(pos), axis=0)) == len(ids) or attempt == START_RETRY_STEPS:
                break
            t += step
        robots = []
        for rid, (x, y) in zip(ids, pos.tolist(), strict=True):
            r, p = edit.robots[rid], (x, y)
            robots.append(_moved(r, p, p if rid in edit.stopped else r.goal))
        self._check_start(t, g, edit, robots)
        return t, _unchecked(self.scenario, grid=g, robots=tuple(robots)), _States(pos, entry)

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
            goal_rc = g.world_to_cell(np.array([r.goal for r in robots]))
            if len(np.unique(goal_rc, axis=0)) < len(robots):
                seen: dict[tuple[int, int], str] = {}
                for r, c in zip(robots, map(tuple, goal_rc.tolist()), strict=True):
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

    def _start_cells(self, scen: Scenario, states: _States) -> tuple[dict[str, tuple[int, int]], list[str]]:
        """Robots mid-move go on to the centre ahead when that move is still clear; the others turn back."""
        g = scen.grid
        k = np.flatnonzero(states.entry[:, 0] >= 0)
        if not k.size:
            return {}, []
        ahead = [scen.robots[i] for i in k.tolist()]
        p0, cells = states.position[k], states.entry[k]
        need = np.array([scen.clearance(r) for r in ahead])
        clear = segment_clearance(g, p0, g.cell_center(cells), search_radius=float(need.max())) >= need - 1e-9
        there = (g.world_to_cell(p0) == cells).all(axis=1)
        out: dict[str, tuple[int, int]] = {}
        turned: list[str] = []
        for r, cell, ok, at_it in zip(ahead, cells.tolist(), clear.tolist(), there.tolist(), strict=True):
            if not ok:
                turned.append(r.id)
            elif not at_it:
                out[r.id] = (cell[0], cell[1])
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
            need = np.array([scen.clearance(r) for r in todo])
            hit = _passing_near([kept[r.id] for r in todo], need, lo, hi)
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

    def _cost_grids(self, scen: Scenario, searched: Mapping[str, object]) -> dict[float, CostGrid]:
        """The cost grids of the D* Lite searches just brought to the new map, by clearance."""
        out: dict[float, CostGrid] = {}
        occ = scen.grid.occupancy
        for rid in searched:
            inst = self._dstar.get(rid)
            c = inst.costs if inst is not None else None
            if c is not None and c.clearance not in out and c.grid.shape == occ.shape and (c.occupancy == occ).all():
                out[c.clearance] = c
        return out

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
