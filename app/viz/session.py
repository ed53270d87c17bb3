"""The shared state of the 3D scene: one :class:`Session` that every browser client sees and edits.

It holds the scenario being shown, the user's edits (added obstacles, moved goals), the hidden obstacles the
robots have discovered, one incremental D* Lite instance per robot, the spliced plans (a
:class:`~app.viz.timeline.Timeline`) and the playback clock, all under one lock.

Threads: GUI callbacks and the animation thread only *post* commands or read snapshots, so they never wait
for planning. One session worker thread applies the commands. Planning is the library's
(:class:`planner.replan.FleetState`: one incremental D* Lite search per robot, plan repair from time t): an
edit or a discovery is an event the worker repairs at once (tens of milliseconds; the animation thread goes on
meanwhile), while loading a scenario and the "re-plan" button submit a planning job with the chosen method to
the shared :class:`~app.service.PlanningService`, on the fleet's repair problem (robot starts = their states at
the splice time, D* Lite paths as hints). The job's listener only queues the finished result; the worker
splices it into the timeline.

Sensing (:func:`planner.replan.sense`) follows Guo & Parker's map-discrepancy assumption: the scenario's hidden
obstacles are occupied in reality but absent from the robots' map; a robot that comes within ``sensor_range``
of one discovers it, the cells enter the map, and the robots replan from that moment.
"""

from __future__ import annotations

import contextlib
import enum
import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from app.service import JobState, JobView, PlanningService, QueueFull, ServiceUnavailable, UnknownJob
from planner import (
    DStarLite,
    FleetplanError,
    InputError,
    NoPathError,
    PlanResult,
    Robot,
    Scenario,
    Status,
    Weights,
)
from planner.coordination import CoordinationDiagnostics
from planner.events import BlockCells, Event, FreeCells, Sensed, SetGoal
from planner.paths import plan_paths
from planner.replan import FleetState, plan_suffix, sense

from .timeline import MotionState, Playback, Segment, Timeline, TrajectoryBundle

__all__ = ["Frame", "Notice", "ReplanReason", "SceneState", "Session"]

log = logging.getLogger(__name__)

MAX_TICK_S = 0.25  # a stalled animation thread must not make the robots jump


class ReplanReason(enum.StrEnum):
    """Why the session splices a new plan: it decides between an immediate repair and a service job, and what
    a robot cut off from its goal does (an edit is undone; after a discovery or a re-plan it waits)."""

    LOAD = "load"  # a scenario was loaded: plan it from t = 0
    REPLAN = "replan"  # the re-plan button: from the current time
    REPLAN_FROM_START = "replan0"  # the re-plan button for the whole run from t = 0
    EDIT = "edit"  # the user added or removed an obstacle
    GOAL = "goal"  # the user moved a goal
    SENSED = "sensed"  # a robot discovered a hidden obstacle

    @property
    def is_edit(self) -> bool:
        """The user changed the map or a goal (undone when it would cut a robot off its goal)."""
        return self in (ReplanReason.EDIT, ReplanReason.GOAL)


@dataclass(frozen=True)
class Notice:
    """A message for every client: ``level`` is "info", "warning" or "error"."""

    level: str
    title: str
    body: str


@dataclass(frozen=True, eq=False)
class Frame:
    """What the animation draws at one instant."""

    t: float
    end: float
    positions: npt.NDArray[np.float64]  # (N, 2) world x, y
    states: npt.NDArray[np.int8]  # (N,) MotionState
    segment: Segment  # the plan in force at t
    discovered: frozenset[tuple[int, int]]  # hidden cells known to the robots at t
    holding: bool  # the clock waits for a replan
    version: int  # changes whenever the static scene (map, goals, plans) must be redrawn


@dataclass(frozen=True, eq=False)
class SceneState:
    """A consistent snapshot of everything but the moving robots."""

    version: int
    scenario: Scenario  # as loaded (original map, starts, hidden obstacles)
    added: frozenset[tuple[int, int]]
    discovered: Mapping[tuple[int, int], tuple[float, str]]  # cell → (time, robot that saw it)
    goals: npt.NDArray[np.float64]  # (N, 2)
    method: str
    weights: Weights
    planning: bool
    progress: float
    status: str
    timeline: Timeline
    playback: Playback  # a copy


@dataclass
class _Pending:
    gen: int
    job_id: str | None
    t: float
    scenario: Scenario
    hints: dict[str, npt.NDArray[np.float64]]
    starts: npt.NDArray[np.float64] | None = None  # where the robots halt when the plan fails (default: starts)


@dataclass
class _World:
    """The session's mutable state (guarded by the session lock)."""

    scenario: Scenario
    method: str
    weights: Weights
    goals: dict[str, tuple[float, float]]
    timeline: Timeline
    clock: Playback = field(default_factory=Playback)
    added: set[tuple[int, int]] = field(default_factory=set)
    discovered: dict[tuple[int, int], tuple[float, str]] = field(default_factory=dict)
    pending: _Pending | None = None
    progress: float = 0.0
    status: str = ""


class Session:
    """The scene's shared state and its worker. ``start()`` before use, ``close()`` at the end."""

    def __init__(self, service: PlanningService, scenario: Scenario, *, method: str | None = None) -> None:
        self.service = service
        self._lock = threading.RLock()
        self._idle = threading.Condition(self._lock)
        self._commands: queue.Queue[tuple[Callable[..., None], tuple[Any, ...]] | None] = queue.Queue()
        self._busy = 0
        self._notices: deque[Notice] = deque(maxlen=100)
        self._gen = 0
        self._version = 0
        self._installed = 0
        self._fleet: FleetState | None = None  # the plan the robots follow, from global time self._base
        self._base = 0.0
        self._last_tick: float | None = None
        self._own_jobs: set[str] = set()  # the ids of jobs this scene submitted (find_plan skips them)
        self._w = self._fresh_world(scenario, method)
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ life
    def start(self) -> Session:
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="fleetplan-scene-session", daemon=True)
            self._thread.start()
            self._post(self._do_replan, ReplanReason.LOAD)
        return self

    def close(self) -> None:
        with self._lock:
            pending = self._w.pending
            self._w.pending = None
            self._gen += 1
        if pending is not None and pending.job_id is not None:
            self._cancel(pending.job_id)
        if self._thread is not None:
            self._commands.put(None)
            self._thread.join(timeout=5)
            self._thread = None

    def wait_idle(self, timeout: float = 30.0) -> bool:
        """Block until no command is queued or running and no plan is pending (for tests and scripts)."""
        deadline = time.monotonic() + timeout
        with self._idle:
            while self._busy or not self._commands.empty() or self._w.pending is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._idle.wait(min(left, 0.05))
        return True

    # ------------------------------------------------------------------ commands (return at once)
    def load(self, scenario: Scenario, method: str | None = None) -> None:
        """Show another scenario (all edits and plans dropped) and plan it."""
        self._post(self._do_load, scenario, method)

    def toggle_obstacle(self, cell: tuple[int, int]) -> None:
        """Add an obstacle on a free cell, or remove one the user added; then replan from now."""
        self._post(self._do_toggle, (int(cell[0]), int(cell[1])))

    def move_goal(self, robot_id: str, xy: tuple[float, float]) -> None:
        """Move a robot's goal to the centre of the cell holding ``xy``; then replan from now."""
        self._post(self._do_move_goal, robot_id, (float(xy[0]), float(xy[1])))

    def replan(self, *, from_start: bool = False) -> None:
        """Re-plan from the current time (or, ``from_start``, the whole run from t = 0) with the current method
        and weights."""
        self._post(self._do_replan, ReplanReason.REPLAN_FROM_START if from_start else ReplanReason.REPLAN)

    def find_plan(self, job_id: str | None = None) -> tuple[JobView, Scenario]:
        """A finished, solved job of the planning service (the REST API's jobs) and its scenario: ``job_id``, or
        the latest one not submitted by this scene. Raises UnknownJob or InputError."""
        if job_id is None:
            done = [
                v
                for v in self.service.jobs()
                if v.id not in self._own_jobs and v.result is not None and v.result.solved
            ]
            if not done:
                raise InputError("no solved plan from the API yet (POST /api/plans)", field="job_id")
            job_id = max(done, key=lambda v: v.finished or 0.0).id
        job = self.service.get(job_id)
        view = job.view()
        if view.result is None or not view.result.solved:
            raise InputError(f"job {job_id!r} has no solved plan ({view.state.value})", field="job_id")
        return view, job.scenario

    def show_plan(self, scenario: Scenario, result: PlanResult, method: str | None = None) -> None:
        """Show a finished plan (e.g. one computed through the API) from t = 0, without planning again."""
        self._post(self._do_show_plan, scenario, result, method)

    def set_method(self, name: str) -> None:
        with self._lock:
            self._w.method = name

    def set_weights(self, weights: Weights) -> None:
        with self._lock:
            self._w.weights = weights

    def play(self, playing: bool) -> None:
        with self._lock:
            self._w.clock.playing = bool(playing)

    def seek(self, t: float) -> None:
        with self._lock:
            c = self._w.clock
            c.t = float(np.clip(t, 0.0, self._w.timeline.end))
            if c.hold is not None:
                c.t = min(c.t, c.hold)

    def set_speed(self, speed: float) -> None:
        with self._lock:
            self._w.clock.speed = max(0.0, float(speed))

    def set_loop(self, loop: bool) -> None:
        with self._lock:
            self._w.clock.loop = bool(loop)

    # ------------------------------------------------------------------ readers
    @property
    def plans_installed(self) -> int:
        """How many plans (or failures) have been spliced in so far."""
        with self._lock:
            return self._installed

    @property
    def _dstar(self) -> Mapping[str, DStarLite]:
        """The robots' D* Lite searches (kept across repairs by the fleet state)."""
        fleet = self._fleet
        return fleet.searches if fleet is not None else {}

    def state(self) -> SceneState:
        with self._lock:
            w = self._w
            return SceneState(
                self._version,
                w.scenario,
                frozenset(w.added),
                dict(w.discovered),
                np.array([w.goals[r.id] for r in w.scenario.robots], dtype=np.float64),
                w.method,
                w.weights,
                w.pending is not None,
                w.progress,
                w.status,
                w.timeline,
                replace(w.clock),
            )

    def notices(self) -> list[Notice]:
        """The notices since the last call (oldest first)."""
        with self._lock:
            out = list(self._notices)
            self._notices.clear()
        return out

    def edited_scenario(self, name: str | None = None) -> Scenario:
        """The scenario as edited (added obstacles in the map, moved goals, weights, method), with the
        original starts and hidden obstacles, for saving. Raises ScenarioError if it is inconsistent."""
        with self._lock:
            w = self._w
            s = w.scenario
            robots = tuple(Robot(r.id, r.start, w.goals[r.id], r.radius, r.speed) for r in s.robots)
            changes: dict[str, Any] = {"robots": robots, "weights": w.weights, "method": w.method}
            if w.added:
                changes["grid"] = s.grid.with_cells(np.array(sorted(w.added)), True)
            if name:
                changes["name"] = name
            return s.replace(**changes)

    # ------------------------------------------------------------------ the animation thread
    def tick(self, now: float | None = None) -> Frame:
        """Advance the clock to wall time ``now`` (monotonic s), sense, and return what to draw."""
        now = time.monotonic() if now is None else now
        with self._lock:
            w = self._w
            dt = 0.0 if self._last_tick is None else min(MAX_TICK_S, max(0.0, now - self._last_tick))
            self._last_tick = now
            t = w.clock.advance(dt, w.timeline.end)
            seg = w.timeline.at(t)
            pos = seg.bundle.positions(t - seg.t0)
            states = seg.bundle.states(t - seg.t0)
            holding = w.pending is not None and w.clock.hold is not None and t >= w.clock.hold - 1e-12
            if holding:
                states = np.where(states == MotionState.MOVING, MotionState.HALTED, states).astype(np.int8)
            goals = np.array([w.goals[r.id] for r in w.scenario.robots], dtype=np.float64)
            away = np.hypot(*(pos - goals).T) > 1e-6  # e.g. parked short of a goal it cannot reach
            states = np.where((states == MotionState.ARRIVED) & away, MotionState.HALTED, states).astype(np.int8)
            self._sense(t, pos)
            known = frozenset(c for c, (td, _) in w.discovered.items() if td <= t)
            return Frame(t, w.timeline.end, pos, states, seg, known, holding, self._version)

    def _sense(self, t: float, positions: npt.NDArray[np.float64]) -> None:
        w = self._w
        s = w.scenario
        left = [c for c in s.hidden_obstacles if c not in w.discovered]
        found = sense(s.grid, left, positions, s.sensor_range)
        if not found:
            return
        by_robot: dict[str, list[tuple[int, int]]] = {}
        for cell, i in found:
            w.discovered[cell] = (t, s.robots[i].id)
            by_robot.setdefault(s.robots[i].id, []).append(cell)
        first = next(iter(by_robot))
        where = s.grid.cell_center(np.array([c for c, _ in found])).mean(axis=0)
        self._notify(
            "warning",
            "Obstacle discovered",
            f"robot {first} sensed {len(found)} unmapped cell(s) near ({where[0]:.1f}, {where[1]:.1f}) at "
            f"t = {t:.1f} s; D* Lite repairs the paths and the robots replan",
        )
        self._version += 1
        events = [Sensed(tuple(cells), rid) for rid, cells in by_robot.items()]
        self._post(self._do_replan, ReplanReason.SENSED, None, events)

    # ------------------------------------------------------------------ the worker
    def _post(self, fn: Callable[..., None], *args: Any) -> None:
        self._commands.put((fn, args))

    def _work(self) -> None:
        while True:
            item = self._commands.get()
            if item is None:
                return
            fn, args = item
            with self._lock:
                self._busy += 1
            try:
                fn(*args)
            except Exception:  # the worker must survive a bug in one command
                log.exception("scene command %s failed", getattr(fn, "__name__", fn))
                self._notify("error", "Internal error", "a scene command failed; see the server log")
                with self._lock:
                    if self._w.pending is None:
                        self._w.clock.hold = None  # never leave the clock frozen for a replan that will not come
            finally:
                with self._idle:
                    self._busy -= 1
                    self._idle.notify_all()

    def _fresh_world(self, scenario: Scenario, method: str | None) -> _World:
        names = self.service.registry.names()
        chosen = method if method in names else scenario.method if scenario.method in names else names[0]
        starts = np.array([r.start for r in scenario.robots], dtype=np.float64)
        goals = np.array([r.goal for r in scenario.robots], dtype=np.float64)
        first = Segment(0.0, TrajectoryBundle.static(starts, goals))
        return _World(scenario, chosen, scenario.weights, {r.id: r.goal for r in scenario.robots}, Timeline(first))

    def _do_load(self, scenario: Scenario, method: str | None) -> None:
        with self._lock:
            old = self._w.pending
            self._gen += 1
            clock = self._w.clock
            self._w = self._fresh_world(scenario, method)
            self._w.clock.playing, self._w.clock.speed, self._w.clock.loop = clock.playing, clock.speed, clock.loop
            self._fleet = None
            self._version += 1
        if old is not None and old.job_id is not None:
            self._cancel(old.job_id)
        self._do_replan(ReplanReason.LOAD)

    def _do_show_plan(self, scenario: Scenario, result: PlanResult, method: str | None) -> None:
        with self._lock:
            old = self._w.pending
            self._gen += 1
            clock = self._w.clock
            self._w = self._fresh_world(scenario, method or result.method)
            self._w.clock.playing, self._w.clock.speed, self._w.clock.loop = clock.playing, clock.speed, clock.loop
            self._fleet = None
            self._version += 1
            gen = self._gen
            self._w.pending = _Pending(gen, None, 0.0, scenario, {})
        if old is not None and old.job_id is not None:
            self._cancel(old.job_id)
        self._install(gen, result, None)

    def _do_toggle(self, cell: tuple[int, int]) -> None:
        with self._lock:
            w = self._w
            if not w.scenario.grid.in_bounds(np.array(cell)):
                return
            if cell in w.added:
                w.added.discard(cell)
                undo = lambda: w.added.add(cell)  # noqa: E731
                event: Event = FreeCells((cell,))
            elif w.scenario.grid.occupancy[cell] or cell in w.discovered:
                self._notify("info", "Map obstacle", f"cell {cell} is part of the map; only added obstacles go")
                return
            else:
                w.added.add(cell)
                undo = lambda: w.added.discard(cell)  # noqa: E731
                event = BlockCells((cell,))
            self._version += 1
        self._do_replan(ReplanReason.EDIT, undo, [event])

    def _do_move_goal(self, robot_id: str, xy: tuple[float, float]) -> None:
        with self._lock:
            w = self._w
            g = w.scenario.grid
            if robot_id not in w.goals:
                return
            old = w.goals[robot_id]
            self._version += 1
            if not g.contains(np.array(xy)):
                self._notify("warning", "Goal not moved", f"({xy[0]:.2f}, {xy[1]:.2f}) is outside the map")
                return
            centre = g.cell_center(g.world_to_cell(np.array(xy)))
            w.goals[robot_id] = (float(centre[0]), float(centre[1]))

            def undo() -> None:
                w.goals[robot_id] = old

        self._do_replan(ReplanReason.GOAL, undo, [SetGoal(robot_id, w.goals[robot_id])])

    def _do_replan(
        self, why: ReplanReason, undo: Callable[[], None] | None = None, events: Sequence[Event] = ()
    ) -> None:
        """Splice a new plan at the current time: an edit or a discovery is repaired here at once; loading and
        the re-plan button (or an edit while such a plan is on its way) plan through a service job."""
        with self._lock:
            w = self._w
            self._gen += 1
            gen = self._gen
            old = w.pending
            t = w.clock.hold if w.clock.hold is not None else w.clock.t
            from_start = why is ReplanReason.REPLAN_FROM_START or (
                why.is_edit and t >= w.timeline.end > 0 and w.pending is None
            )  # on request, or an edit after the run ended: plan the whole run again (a service job from t = 0)
            if from_start:
                t = w.clock.t = 0.0
                why = ReplanReason.REPLAN if why is ReplanReason.REPLAN_FROM_START else why
                self._fleet = None
            w.clock.hold = t
            for cell in [c for c, (td, _) in w.discovered.items() if td > t]:
                del w.discovered[cell]  # the timeline after t is replaced, and with it these discoveries
            fleet, base, weights = self._fleet, self._base, w.weights
        if old is not None and old.job_id is not None:
            self._cancel(old.job_id)
        park = why in (ReplanReason.SENSED, ReplanReason.REPLAN)
        same_weights = fleet is not None and fleet.scenario.weights == weights
        if fleet is not None and old is None and same_weights and (why is ReplanReason.SENSED or why.is_edit):
            self._repair_now(gen, fleet, base, t, why, undo, events)
            return
        try:
            t, scen, hints = self._service_problem(t, fleet, base, events, park=park)
        except InputError as exc:
            self._abandon(gen, undo, "Cannot replan", _edit_message(exc, why))
            return
        except NoPathError as exc:
            if undo is not None and why.is_edit:
                self._abandon(gen, undo, "Edit undone", f"{exc}: the edit would cut a robot off its goal")
                return
            with self._lock:
                self._w.pending = _Pending(gen, None, t, fleet.scenario if fleet else self._w.scenario, {})
                method = self._w.method
            self._install(gen, PlanResult.failure(Status.INFEASIBLE, method, str(exc)), None)
            return
        with self._lock:
            if gen != self._gen:
                return
            self._w.clock.hold = t
            self._w.pending = _Pending(gen, None, t, scen, hints)
            self._w.progress = 0.0
            method = self._w.method
        try:
            job = self.service.submit(scen, method, paths=hints, listener=lambda v: self._on_job(gen, v))
        except (InputError, QueueFull, ServiceUnavailable) as exc:
            self._abandon(gen, None, "Planning request refused", str(exc))
            return
        with self._lock:
            if self._w.pending is not None and self._w.pending.gen == gen:
                self._w.pending.job_id = job.id
                self._own_jobs.add(job.id)
                self._w.status = f"planning with {method}…"
        if gen != self._gen:  # superseded while submitting
            self._cancel(job.id)

    def _repair_now(
        self,
        gen: int,
        fleet: FleetState,
        base: float,
        t: float,
        why: ReplanReason,
        undo: Callable[[], None] | None,
        events: Sequence[Event],
    ) -> None:
        """Repair the plan in force from ``t`` (the library's plan repair, in this worker thread)."""
        fleet.park_unreachable = why is ReplanReason.SENSED  # an edit that cuts a robot off is undone instead
        try:
            res = fleet.repair(max(0.0, t - base), events)
        except InputError as exc:
            self._abandon(gen, undo, "Cannot replan", _edit_message(exc, why))
            return
        if not res.solved:
            if undo is not None:
                self._abandon(gen, undo, "Edit undone", f"{res.reason}: the edit would cut a robot off its goal")
                return
            with self._lock:
                self._w.pending = _Pending(gen, None, t, fleet.scenario, {}, self._w.timeline.positions(t))
                self._fleet = None
            self._install(gen, res, None)
            return
        info = res.diagnostics["repair"]
        t_fleet = float(info["t"])
        result = plan_suffix(res, t_fleet, fleet.scenario.weights, info["planning_time_s"])
        if info["parked"]:
            self._notify_parked(info["parked"])
        with self._lock:
            if gen != self._gen:
                return
            self._w.clock.hold = base + t_fleet
            ids = [r.id for r in fleet.scenario.robots]
            self._w.pending = _Pending(gen, None, base + t_fleet, fleet.scenario, {})
            self._splice(
                result, ids, f"{res.method}: repaired ({info['strategy']}, {1e3 * info['planning_time_s']:.0f} ms)"
            )

    def _service_problem(
        self, t: float, fleet: FleetState | None, base: float, events: Sequence[Event], *, park: bool
    ) -> tuple[float, Scenario, dict[str, npt.NDArray[np.float64]]]:
        """The scenario to plan from ``t`` (robot starts at their states then, or a little later when two share
        a cell) and every robot's D* Lite path as a hint."""
        with self._lock:
            w = self._w
            s = w.scenario
            goals = dict(w.goals)
            weights = w.weights
            known = s.grid.with_cells(np.array(sorted(self._world_cells()), dtype=np.int64).reshape(-1, 2), True)
            pos = w.timeline.positions(t)
        if fleet is None:  # no plan in force: the robots stand where they are
            robots = tuple(
                Robot(r.id, (float(p[0]), float(p[1])), goals[r.id], r.radius, r.speed)
                for r, p in zip(s.robots, pos, strict=True)
            )
            scen = s.replace(grid=known, robots=robots, weights=weights, hidden_obstacles=())
            hints = {rp.robot.id: rp.points for rp in plan_paths(scen)}
            return t, scen, hints
        fleet.park_unreachable = park
        problem = fleet.problem(max(0.0, t - base), events)
        scen = problem.scenario.replace(weights=weights)
        if problem.parked:
            self._notify_parked(problem.parked)
        return base + problem.t0, scen, dict(problem.paths)

    def _notify_parked(self, parked: Sequence[str]) -> None:
        self._notify(
            "warning",
            "No way to the goal",
            f"robot(s) {', '.join(parked)} cannot reach their goals on the map the robots know now; they wait where "
            "they are while the others go on (remove an obstacle or move a goal to free them)",
        )

    def _abandon(self, gen: int, undo: Callable[[], None] | None, title: str, body: str) -> None:
        with self._lock:
            if undo is not None:
                undo()
            if gen == self._gen:
                self._w.pending = None
                self._w.clock.hold = None
            self._version += 1
            self._w.status = f"{title}: {body}"
            self._notify("warning", title, body)

    def _world_cells(self) -> set[tuple[int, int]]:
        """Cells the robots know to be occupied beyond the loaded map: added and discovered ones."""
        return set(self._w.added) | set(self._w.discovered)

    def _on_job(self, gen: int, view: JobView) -> None:
        """The service's listener (its supervisor thread): store progress, queue a finished result."""
        if view.state is JobState.DONE:
            self._post(self._install, gen, view.result, None)
            return
        if view.state in (JobState.FAILED, JobState.CANCELLED):
            self._post(self._install, gen, None, view.error or f"the planning job was {view.state.value}")
            return
        with self._lock:
            if gen == self._gen:
                self._w.progress = float(view.progress)

    def _install(self, gen: int, result: PlanResult | None, error: str | None) -> None:
        """Splice a finished job's plan (or, when there is none, the robots halted at the splice point)."""
        with self._lock:
            w = self._w
            p = w.pending
            if gen != self._gen or p is None or p.gen != gen:
                return
            ids = [r.id for r in p.scenario.robots]
            if result is not None and result.solved:
                m = result.metrics
                self._splice(result, ids, f"{result.method}: solved, makespan {m.makespan:.1f} s" if m else "")
                if self._fleet is None:
                    self._fleet = FleetState(p.scenario, result, park_unreachable=True)
                    self._fleet.prepare()
                else:
                    self._fleet.accept(p.scenario, result)
                self._base = p.t
                return
            w.pending = None
            w.clock.hold = None
            w.progress = 1.0
            _show_splice(w.clock, p.t)
            reason = (result.reason if result is not None else None) or error or "no plan"
            starts = np.array([r.start for r in p.scenario.robots]) if p.starts is None else p.starts
            goals = np.array([r.goal for r in p.scenario.robots])
            seg = Segment(p.t, TrajectoryBundle.static(starts, goals), result, p.hints)
            status = result.status.value if result is not None else "failed"
            w.status = f"{status}: {reason}"
            self._notify("warning", f"No plan ({status})", reason)
            self._fleet = None
            w.timeline.splice(seg)
            self._installed += 1
            self._version += 1

    def _splice(self, result: PlanResult, ids: Sequence[str], status: str) -> None:
        """Splice a solved plan whose time 0 is the pending splice time (under the lock)."""
        w = self._w
        p = w.pending
        if p is None:  # pragma: no cover - a plan is spliced only where one was pending
            raise RuntimeError("no pending splice time for this plan")
        w.pending = None
        w.clock.hold = None
        w.progress = 1.0
        _show_splice(w.clock, p.t)
        by_id = {tr.robot_id: tr for tr in result.trajectories}
        trajs = [by_id[i] for i in ids]
        seg = Segment(
            p.t,
            TrajectoryBundle.from_trajectories(trajs),
            result,
            {i: np.asarray(by_id[i].xy) for i in ids},
            _coordination(result),
        )
        w.status = status
        w.timeline.splice(seg)
        self._installed += 1
        self._version += 1

    def _cancel(self, job_id: str) -> None:
        with contextlib.suppress(UnknownJob, FleetplanError):
            self.service.cancel(job_id)

    def _notify(self, level: str, title: str, body: str) -> None:
        with self._lock:
            self._notices.append(Notice(level, title, body))


def _show_splice(clock: Playback, t0: float) -> None:
    """A paused clock short of a new plan's splice time moves to it, so the plan (its paths, metrics) is shown at
    once; the splice can lie a little after the clicked time (a robot mid-move goes on to its next cell)."""
    if not clock.playing and clock.t < t0:
        clock.t = t0


def _coordination(result: PlanResult) -> CoordinationDiagnostics | None:
    diag = result.diagnostics.get("coordination") if result.diagnostics else None
    return diag if isinstance(diag, CoordinationDiagnostics) else None


def _edit_message(exc: InputError, why: ReplanReason) -> str:
    what = {ReplanReason.EDIT: "the obstacle was not added", ReplanReason.GOAL: "the goal was not moved"}.get(
        why, "no new plan"
    )
    return f"{exc}; {what}"
