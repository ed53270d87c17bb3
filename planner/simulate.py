"""Executing a plan in simulated time against the true map: sensing, repairs, and lifelong task streams.

:func:`simulate` plans the scenario on the map the robots know (without its ``hidden_obstacles``), then
advances a clock in ticks: every robot senses the hidden cells within ``sensor_range`` (Guo & Parker's map
discrepancy), each discovery is a :class:`~planner.events.Sensed` event and triggers a repair
(:class:`~planner.replan.FleetState`) from that instant. A robot cut off from its goal waits where it is. The
run ends when every robot rests; the trajectories the robots really drove are validated against the true map
(map + hidden cells).

:func:`simulate_lifelong` is the lifelong setting of the League of Robot Runners competition: a queue of
tasks (goal positions); a robot that reaches its goal takes the next task (a ``set_goal`` event), for a
simulated duration; the figure is the throughput, tasks completed per minute.

The tick is a whole number of the prioritized planner's lattice steps (about a quarter of a cell at top
speed), so repairs start on the lattice and the kept trajectories stay exact reservations.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from .errors import InputError, PlanViolation
from .events import Event, Sensed, SetGoal
from .limits import MAX_SIM_DURATION_S, MAX_SIM_TICKS
from .maps import GridMap
from .prioritized import choose_time_step
from .registry import Registry
from .replan import FleetState, _unchecked, sense, splice
from .result import PlanResult, Status
from .scenario import Scenario
from .solver import solve
from .validate import validate_plan

__all__ = ["Run", "SimEvent", "random_tasks", "simulate", "simulate_lifelong"]

log = logging.getLogger(__name__)

TICK_CELLS = 0.25  # a tick moves the fastest robot about this many cells
STUCK_S = 120.0  # lifelong: no task completed for this long (with tasks left) is a stuck fleet
RETRY_S = 2.0  # lifelong: a robot whose new task could not be planned tries again after this
_LOOKAHEAD = 16  # lifelong: tasks looked at for one that fits a robot


@dataclass(frozen=True)
class SimEvent:
    """One line of the event log: time, kind (``plan``, ``sensed``, ``repair``, ``task``, ``done``, ...) and
    its fields."""

    t: float
    kind: str
    data: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"t": self.t, "kind": self.kind, **self.data}


@dataclass(frozen=True, eq=False)
class Run:
    """A simulation's outcome (RUN.json via :meth:`to_dict`, ../shared/interfaces.md).

    ``executed`` holds the trajectories the robots drove (None when the first plan failed); ``true_scenario``
    the true map with the robots' original starts and where they ended. Lifelong runs add the tasks completed,
    the duration and the throughput (tasks per minute).
    """

    status: Status
    reason: str | None
    replans: int
    events: tuple[SimEvent, ...]
    executed: PlanResult | None
    true_scenario: Scenario | None
    repair_times_s: tuple[float, ...] = ()
    tasks_completed: int | None = None
    duration_s: float | None = None

    @property
    def throughput_per_min(self) -> float | None:
        if self.tasks_completed is None or not self.duration_s:
            return None
        return self.tasks_completed / (self.duration_s / 60.0)

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "status": self.status.value,
            "reason": self.reason,
            "replans": self.replans,
            "events": [e.to_dict() for e in self.events],
            "executed": self.executed.to_dict() if self.executed is not None else None,
        }
        if self.repair_times_s:
            rt = np.array(self.repair_times_s)
            out["repair_planning_s"] = {"max": float(rt.max()), "mean": float(rt.mean()), "count": int(rt.size)}
        if self.tasks_completed is not None:
            out["tasks_completed"] = self.tasks_completed
            out["duration_s"] = self.duration_s
            out["throughput_per_min"] = self.throughput_per_min
        return out


def tick_length(scenario: Scenario) -> float:
    """The simulation tick (s): whole lattice steps of the prioritized planner, about a quarter cell."""
    tau, _ = choose_time_step(scenario)
    vmax = max(r.speed for r in scenario.robots)
    steps = max(1, round(TICK_CELLS * scenario.grid.resolution / vmax / tau))
    return steps * tau


class _Sim:
    """The clock, the fleet and the log of one run."""

    def __init__(self, scenario: Scenario, method: str | None, limit: float | None, seed: int | None, registry):
        self.truth = scenario
        self.known = scenario.replace(hidden_obstacles=())
        self.method, self.limit, self.seed, self.registry = method, limit, seed, registry
        self.hidden = set(scenario.hidden_obstacles)
        self.log: list[SimEvent] = []
        self.replans = 0
        self.repair_times: list[float] = []
        self.dt = tick_length(scenario)
        self.fleet: FleetState | None = None

    @property
    def state(self) -> FleetState:
        """The fleet state: set by :meth:`plan` when the first plan is solved (the only case a run goes on)."""
        if self.fleet is None:
            raise RuntimeError("the simulation has no solved plan to drive")
        return self.fleet

    def plan(self) -> PlanResult:
        plan = solve(self.known, method=self.method, time_limit_s=self.limit, seed=self.seed, registry=self.registry)
        m = plan.metrics
        self.log.append(
            SimEvent(
                0.0,
                "plan",
                {
                    "status": plan.status.value,
                    "method": plan.method,
                    "planning_time_s": m.planning_time_s if m else None,
                },
            )
        )
        if plan.solved:
            self.fleet = FleetState(self.known, plan, park_unreachable=True)
        return plan

    def positions(self, t: float) -> npt.NDArray[np.float64]:
        by_id = {tr.robot_id: tr for tr in self.state.plan.trajectories}
        return np.array([by_id[r.id].position_at(t) for r in self.state.scenario.robots])

    def sensed(self, t: float) -> list[Event]:
        if not self.hidden:
            return []
        s = self.state.scenario
        found = sense(s.grid, sorted(self.hidden), self.positions(t), self.truth.sensor_range)
        by_robot: dict[str, list[tuple[int, int]]] = {}
        for cell, i in found:
            by_robot.setdefault(s.robots[i].id, []).append(cell)
            self.hidden.discard(cell)
        evs: list[Event] = [Sensed(tuple(cells), rid) for rid, cells in by_robot.items()]
        for e in evs:
            self.log.append(SimEvent(t, "sensed", {"robot": e.robot, "cells": [list(c) for c in e.cells]}))
        return evs

    def repair(self, t: float, events: Sequence[Event]) -> PlanResult:
        res = self.state.repair(t, events, time_limit_s=self.limit, seed=self.seed)
        info = res.diagnostics.get("repair", {})
        self.replans += 1
        self.repair_times.append(float(info.get("planning_time_s", 0.0)))
        data = {
            "status": res.status.value,
            "strategy": info.get("strategy"),
            "replanned": info.get("replanned", []),
            "planning_time_s": info.get("planning_time_s"),
        }
        if info.get("parked"):
            data["parked"] = info["parked"]
        if not res.solved:
            data["reason"] = res.reason
        self.log.append(SimEvent(float(info.get("t", t)), "repair", data))
        return res

    def finish(self, status: Status, reason: str | None, end: float | None = None, **extra: Any) -> Run:
        """Validate what the robots drove (up to ``end``, default: until they rest) against the true map."""
        fleet = self.state
        trajs = list(fleet.plan.trajectories)
        if end is not None:
            trajs = [splice(tr, end, None) if tr.times[-1] > end else tr for tr in trajs]
        robots = fleet.scenario.robots
        by_id = {tr.robot_id: tr for tr in trajs}
        ends = {rid: tuple(float(v) for v in tr.xy[-1]) for rid, tr in by_id.items()}
        true_grid = fleet.scenario.grid.with_cells(np.array(sorted(self.truth.hidden_obstacles)).reshape(-1, 2), True)
        true_robots = tuple(type(r)(r.id, r.start, ends[r.id], r.radius, r.speed) for r in robots)
        true = _unchecked(fleet.scenario, grid=true_grid, robots=true_robots)
        executed = PlanResult.success(true, fleet.plan.method, [by_id[r.id] for r in robots])
        try:
            validate_plan(true, executed)
        except PlanViolation as exc:
            status, reason = Status.UNSOLVED, f"the executed trajectories are unsafe on the true map: {exc}"
        if status is Status.SOLVED and end is None:
            away = [r.id for r in robots if math.dist(ends[r.id], _goal_of(self, r.id)) > 1e-6]
            if away:
                status, reason = Status.UNSOLVED, f"robot(s) {', '.join(away)} did not reach their goals"
        return Run(status, reason, self.replans, tuple(self.log), executed, true, tuple(self.repair_times), **extra)


def _goal_of(sim: _Sim, rid: str) -> tuple[float, float]:
    for r in sim.truth.robots:
        if r.id == rid:
            return r.goal
    return next(r.goal for r in sim.state.scenario.robots if r.id == rid)


def simulate(
    scenario: Scenario,
    *,
    method: str | None = None,
    time_limit_s: float | None = None,
    seed: int | None = None,
    registry: Registry | None = None,
) -> Run:
    """Execute the scenario against its true map (see the module docstring). ``time_limit_s`` bounds the
    first plan and each repair. Raises InputError for a bad scenario or method; "cannot" is the run's status."""
    sim = _Sim(scenario, method, time_limit_s, seed, registry)
    plan = sim.plan()
    if not plan.solved:
        return Run(plan.status, plan.reason, 0, tuple(sim.log), None, None)
    ticks = max(tr.arrival_time for tr in plan.trajectories) / sim.dt
    if ticks > MAX_SIM_TICKS:
        why = f"the plan lasts {ticks:.3g} clock ticks of {sim.dt:.3g} s, more than the {MAX_SIM_TICKS} a run may have"
        return Run(Status.UNSOLVED, f"not simulated: {why}", 0, tuple(sim.log), None, None)
    t = 0.0
    while True:
        evs = sim.sensed(t)
        if evs:
            res = sim.repair(t, evs)
            if not res.solved:
                return sim.finish(res.status, f"repair at t={t:g} s failed: {res.reason}", end=t)
            t = max(t, float(res.diagnostics["repair"]["t"]))
        makespan = max(tr.arrival_time for tr in sim.state.plan.trajectories)
        if t >= makespan and not evs:
            break
        t += sim.dt
    return sim.finish(Status.SOLVED, None)


def random_tasks(scenario: Scenario, n: int, seed: int) -> list[tuple[float, float]]:
    """``n`` task goals (cell centres) drawn uniformly, seeded, from the cells every robot can stand on in the
    largest connected part of the free space."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"must be a positive number of tasks, got {n!r}", field="random_tasks")
    g = scenario.grid
    clear = max(scenario.clearance(r) for r in scenario.robots)
    free = ~g.inflated(clear)
    structure = np.ones((3, 3)) if scenario.connectivity == 8 else None
    labels, k = ndimage.label(free, structure=structure)
    if k == 0:
        raise InputError("the map has no cell free for the robots", field="map")
    biggest = 1 + int(np.argmax(ndimage.sum_labels(free, labels, index=np.arange(1, k + 1))))
    cells = np.argwhere(labels == biggest)
    rng = np.random.default_rng(seed)
    picks = cells[rng.integers(0, len(cells), size=n)]
    return [(float(c[0]), float(c[1])) for c in g.cell_center(picks)]


def simulate_lifelong(
    scenario: Scenario,
    tasks: Sequence[tuple[float, float]],
    *,
    duration_s: float,
    method: str | None = None,
    time_limit_s: float | None = None,
    seed: int | None = None,
    registry: Registry | None = None,
) -> Run:
    """Lifelong execution (see the module docstring): the robots' scenario goals are their first tasks, then
    each arriving robot takes the next task of ``tasks`` that fits (no other robot's goal or position in its
    cell), until ``duration_s`` of simulated time."""
    if not (isinstance(duration_s, int | float) and math.isfinite(duration_s) and 0 < duration_s <= MAX_SIM_DURATION_S):
        raise InputError(
            f"must be a number of seconds in (0, {MAX_SIM_DURATION_S:g}], got {duration_s!r}", field="duration"
        )
    ticks = duration_s / tick_length(scenario)
    if ticks > MAX_SIM_TICKS:
        raise InputError(
            f"{duration_s:g} s are {ticks:.3g} clock ticks of {tick_length(scenario):.3g} s (a quarter cell of the "
            f"fastest robot), more than the {MAX_SIM_TICKS} a run may have",
            field="duration",
        )
    g = scenario.grid
    queue: deque[tuple[float, float]] = deque()
    for k, p in enumerate(tasks):
        xy = np.asarray(p, dtype=np.float64)
        if xy.shape != (2,) or not np.all(np.isfinite(xy)) or not g.contains(xy):
            raise InputError(f"must be an [x, y] point inside the map, got {p!r}", field=f"tasks[{k}]")
        c = g.cell_center(g.world_to_cell(xy))
        queue.append((float(c[0]), float(c[1])))
    sim = _Sim(scenario, method, time_limit_s, seed, registry)
    plan = sim.plan()
    if not plan.solved:
        return Run(plan.status, plan.reason, 0, tuple(sim.log), None, None, tasks_completed=0, duration_s=duration_s)
    done = 0
    last_done = 0.0
    retry_at: dict[str, float] = {}
    counted: set[str] = set()  # robots whose current goal was counted as done
    t = 0.0
    status, reason = Status.SOLVED, None
    while t < duration_s - 1e-9:
        evs: list[Event] = list(sim.sensed(t))
        assigned: list[tuple[str, tuple[float, float]]] = []
        fleet = sim.state
        by_id = {tr.robot_id: tr for tr in fleet.plan.trajectories}
        taken = {_cell(g, r.goal) for r in fleet.scenario.robots}
        pos = sim.positions(t)
        taken |= {_cell(g, p) for p in pos}
        for r in fleet.scenario.robots:
            tr = by_id[r.id]
            if tr.arrival_time > t + 1e-9 or math.dist(tr.position_at(t), r.goal) > 1e-6:
                continue
            if r.id not in counted:
                counted.add(r.id)
                done += 1
                last_done = t
                sim.log.append(SimEvent(t, "done", {"robot": r.id, "goal": list(r.goal)}))
            if retry_at.get(r.id, 0.0) > t or not queue:
                continue
            nxt = _next_task(queue, taken, g)
            if nxt is None:
                continue
            taken.add(_cell(g, nxt))
            assigned.append((r.id, nxt))
            evs.append(SetGoal(r.id, nxt))
        if evs:
            res = sim.repair(t, evs)
            if not res.solved and assigned:  # give the tasks back and let those robots try again later
                for rid, task in reversed(assigned):
                    queue.appendleft(task)
                    retry_at[rid] = t + RETRY_S
                sensed = [e for e in evs if isinstance(e, Sensed)]
                res = sim.repair(t, sensed) if sensed else None
                assigned = []
            if res is not None and not res.solved:
                status, reason = res.status, f"repair at t={t:g} s failed: {res.reason}"
                break
            for rid, task in assigned:
                counted.discard(rid)
                sim.log.append(SimEvent(t, "task", {"robot": rid, "goal": list(task)}))
            if res is not None:
                t = max(t, float(res.diagnostics["repair"]["t"]))
        if queue and t - last_done > STUCK_S:
            status, reason = Status.UNSOLVED, f"stuck: no task completed for {STUCK_S:g} s (at t={t:g} s)"
            break
        t += sim.dt
    end = float(duration_s) if t >= duration_s - 1e-9 else t  # the clock's sum of ticks may fall a hair short
    return sim.finish(status, reason, end=end, tasks_completed=done, duration_s=end)


def _cell(g: GridMap, p: Any) -> tuple[int, int]:
    rc = g.world_to_cell(np.asarray(p, dtype=np.float64))
    return (int(rc[0]), int(rc[1]))


def _next_task(
    queue: deque[tuple[float, float]], taken: set[tuple[int, int]], g: GridMap
) -> tuple[float, float] | None:
    """Take the first of the next few tasks whose cell nobody holds (as a goal or by standing there)."""
    for k in range(min(_LOOKAHEAD, len(queue))):
        task = queue[k]
        if _cell(g, task) not in taken:
            del queue[k]
            return task
    return None
