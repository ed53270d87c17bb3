"""The prioritized planner: the lattice, per-robot grids, terrain costs and exact heuristics of one scenario,
planning priority orders with the space-time A* of :mod:`planner._spacetime_core` (Erdmann & Lozano-Pérez
1987; Silver 2005)."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _spacetime_core as core
from ..costgrid import CostGrid, slope_priced
from ..errors import BudgetError, NoPathError
from ..geometry import polyline_length
from ..grid import (
    cell_centre,
    directions,
    move_length,
    padded_cell,
    padded_index,
    padded_shape,
)
from ..limits import MAX_TABLE_CELLS
from ..maps import inflate_occupancy, obstacle_distance
from ..objective import Objective
from ..result import PlanResult, Trajectory
from ..scenario import Robot, Scenario
from .bounds import _Bounder
from .lattice import (
    CollisionModel,
    LatticePath,
    OrderResult,
    _Robot,
    _steps,
    choose_time_step,
    pair_margin,
    vertex_swap_exact,
)
from .reservations import _Reservations

log = logging.getLogger(__name__)


DEFAULT_MAX_EXPANSIONS = 2_000_000  # per robot: about a second of search
#: robots from which one search per robot is spread over the cores (numba ``prange``): starting numba's
#: threads costs about 15 ms a call, more than a few searches on a small map
PARALLEL_ROBOTS = 64


_FAILURE_TEXT = {
    core.NO_PATH: "no collision-free path in space-time around the higher-priority robots",
    core.GOAL_NEVER_FREE: "its goal is never free: a higher-priority robot rests too close to it for good",
    core.LIMIT: "the search hit its limit of {limit} expansions",
}


_NO_ARRAY = np.zeros(1)


@dataclass(frozen=True)
class _TerrainCost:
    """f_pp's slope and turn weights as the space-time search prices them (see :mod:`planner._spacetime_core`):
    a move costs its travel time at cruise speed plus ``scale(v) · (α2·s + α3·t)``, scale = 1/(α1·v) turning
    f_pp's metres into seconds (α1 = 0: f_pp ignores distance, so those terms dominate time, 1e6/v). Inactive
    (the unit-cost time search, e.g. every MAPF instance) unless α2 > 0 on a map with slopes, or α3 > 0."""

    active: bool
    a1: float
    a2: float
    a3: float

    @classmethod
    def of(cls, scenario: Scenario) -> _TerrainCost:
        a1, a2, a3 = scenario.weights.alpha
        return cls(slope_priced(scenario) or a3 > 0, a1, a2, a3)

    def scale(self, speed: float) -> float:
        return 1.0 / (self.a1 * speed) if self.a1 > 0 else 1e6 / speed


class PrioritizedPlanner:
    """The lattice, per-robot grids and heuristics of one scenario: plans priority orders.

    An explicit precomputation object (build once, evaluate many orders). Its heuristic tables are not
    pickled: a worker process rebuilds them on demand, which is cheaper than shipping them.

    Args:
        scenario: the problem.
        steps_per_cell: lattice steps per cell at the top speed (default: chosen, see
            :func:`choose_time_step`).
        max_expansions: A* expansions allowed per robot.
        collision_model: a :class:`CollisionModel` (or its value); default: MAPF exactly when it is exact
            (4-connected unit moves at cell centres, r_i + r_j + margin <= res/√2), else DISC.
        start_cells: robot index → the (row, col) cell an off-centre start drives to first (default: the
            start's own cell). Plan repair (:mod:`planner.replan`) gives a robot stopped mid-move the cell it
            was heading for, so that it goes on instead of turning back; the caller checks that the straight
            move there is clear.
        only: the robot indices that will be planned (default: all); the others' heuristics (and their
            no-path check) are skipped, for :meth:`plan_around`, which reserves them as given trajectories.
        cost_grids: clearance → a :class:`CostGrid` of this scenario's map already at hand (plan repair's
            D* Lite searches, updated to the new map), used instead of building it again.

    Raises:
        NoPathError: a robot has no collision-free path to its goal even alone.
        ValueError: ``collision_model="mapf"`` where vertex and swap conflicts are not exact.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        steps_per_cell: int | None = None,
        max_expansions: int = DEFAULT_MAX_EXPANSIONS,
        collision_model: CollisionModel | str | None = None,
        start_cells: Mapping[int, tuple[int, int]] | None = None,
        only: Sequence[int] | None = None,
        cost_grids: Mapping[float, CostGrid] | None = None,
    ) -> None:
        self.scenario = scenario
        self._given_grids = dict(cost_grids or {})
        self._start_cells = dict(start_cells or {})
        self.n_robots = scenario.n_robots
        self.max_expansions = int(max_expansions)
        self.time_step, self.steps_per_cell = choose_time_step(scenario, steps_per_cell)
        self.margin = pair_margin(scenario)
        if self.margin < scenario.safety_margin:
            log.info(
                "keeping %.3g m between robots, not %.3g m: starts or goals are closer",
                self.margin,
                scenario.safety_margin,
            )
        g = scenario.grid
        self._kinds: dict[float, npt.NDArray[np.uint8]] = {}
        self._grid_by_blocked: dict[bytes, CostGrid] = {}  # clearances that block the same cells share one
        self._searched = 0  # expansions of plan_order's searches, and their seconds (the rate for deadlines)
        self._search_s = 0.0
        self._obstacle_distance: npt.NDArray[np.float64] | None = None
        self._slope: npt.NDArray[np.float64] = np.zeros(0)
        padded_height, self._wp = padded_shape(g.shape)
        self._ncp = padded_height * self._wp  # padded cells; nodes ncp and ncp + 1 are the exact start and goal
        try:
            chosen = None if collision_model is None else CollisionModel(collision_model)
        except ValueError:
            raise ValueError(f"collision_model must be 'mapf' or 'disc', got {collision_model!r}") from None
        planned = range(self.n_robots) if only is None else sorted({int(i) for i in only})
        # with a subset and the disc model the other robots need no lattice set-up (they are reserved)
        lazy = only is not None and chosen is CollisionModel.DISC
        want = set(planned) if lazy else set(range(self.n_robots))
        self._robots: list[_Robot | None] = [
            self._make_robot(r, self._start_cells.get(i)) if i in want else None for i, r in enumerate(scenario.robots)
        ]
        self._dirs = directions(scenario.connectivity)
        self._origin = (float(g.origin[0]), float(g.origin[1]), g.resolution)
        exact = False if chosen is CollisionModel.DISC else self._mapf_exact()
        if chosen is CollisionModel.MAPF and not exact:
            raise ValueError("vertex and swap conflicts are not exact for this scenario: use the disc model")
        self.mode = chosen or (CollisionModel.MAPF if exact else CollisionModel.DISC)
        r_max = max(r.radius for r in scenario.robots)
        v_max = max(r.speed for r in scenario.robots)
        self._reach = 2 * r_max + self.margin + v_max * self.time_step
        if self.mode is CollisionModel.MAPF:
            self._n_buckets = self._ncp
            self._bucket_grid = (1, 1, 1.0, 0.0, 0.0)
        else:
            bs = 2 * self._reach
            (x0, y0), (x1, y1) = g.extent
            nbx, nby = max(1, math.ceil((x1 - x0) / bs)), max(1, math.ceil((y1 - y0) / bs))
            self._n_buckets = nbx * nby
            self._bucket_grid = (nbx, nby, bs, float(x0), float(y0))
        self._h: dict[int, npt.NDArray[np.int64]] = {}
        self._hc: dict[int, npt.NDArray[np.float64]] = {}
        self._terrain = _TerrainCost.of(scenario)
        self.lower_bounds = np.zeros(self.n_robots, dtype=np.int64)
        self._heuristics(planned)
        for i in planned:
            self.lower_bounds[i] = self._heuristic(i)[self._lattice_robot(i).start_node]
        for i in np.flatnonzero(self.lower_bounds >= core.INF_STEPS):
            rid = scenario.robots[i].id
            raise NoPathError(f"robot {rid!r} has no collision-free path to its goal", robot=rid)

    # ------------------------------------------------------------------ set-up
    def _kind(self, clearance: float) -> npt.NDArray[np.uint8]:
        """The padded cell codes of a robot of ``clearance`` (:attr:`CostGrid.kind`). Clearances that block the
        same cells share one grid: their robots' heuristics are then computed in one parallel call, and the map's
        distance transform is made once for all of them (500 radii: 9 s of CostGrids before)."""
        if clearance not in self._kinds:
            grid = self._given_grids.get(clearance)
            if grid is None:
                g = self.scenario.grid
                if self._obstacle_distance is None:
                    self._obstacle_distance = obstacle_distance(g.occupancy, g.resolution)
                blocked = inflate_occupancy(g.occupancy, g.resolution, clearance, distance=self._obstacle_distance)
                key = blocked.tobytes()
                if key not in self._grid_by_blocked:
                    self._grid_by_blocked[key] = CostGrid.of_scenario(
                        self.scenario, clearance, obstacle_dist=self._obstacle_distance
                    )
                grid = self._grid_by_blocked[key]
            self._kinds[clearance] = grid.kind
            self._slope = grid.slope  # the same for every clearance
        return self._kinds[clearance]

    def _make_robot(self, robot: Robot, start_cell: tuple[int, int] | None = None) -> _Robot:
        s, g = self.scenario, self.scenario.grid
        tau, res = self.time_step, g.resolution
        clear = s.clearance(robot)
        self._kind(clear)
        wp, ncp = self._wp, self._ncp
        msteps = np.array([_steps(move_length(d, res), robot.speed, tau) for d in range(8)])
        ends = []
        for p, virtual, given in ((robot.start, ncp, start_cell), (robot.goal, ncp + 1, None)):
            rc = g.world_to_cell(np.asarray(p, dtype=np.float64)) if given is None else np.array(given, dtype=np.int64)
            cell = int(padded_index(rc[0], rc[1], wp))
            off = float(np.hypot(*(np.asarray(p) - g.cell_center(rc))))
            m = _steps(off, robot.speed, tau) if off > 1e-9 * res else 0
            ends.append((cell, virtual if m else cell, m))
        (sc, sn, start_steps), (gc, gn, goal_steps) = ends
        start = tuple(float(v) for v in robot.start)
        goal = tuple(float(v) for v in robot.goal)
        return _Robot(clear, msteps, sn, sc, start_steps, gc, gn, goal_steps, start, goal, robot.radius, robot.speed)

    def _lattice_robot(self, i: int) -> _Robot:
        """Robot ``i``'s lattice set-up (a robot only reserved in a partial plan has none)."""
        r = self._robots[i]
        if r is None:
            raise ValueError(f"robot {self.scenario.robots[i].id!r} is only reserved here: it has no lattice set-up")
        return r

    def _lattice_robots(self) -> list[_Robot]:
        return [self._lattice_robot(i) for i in range(self.n_robots)]

    def _mapf_exact(self) -> bool:
        """Vertex and swap conflicts are exactly the disc model's collisions (see the core's docstring)."""
        if any(r.msteps[0] != 1 or r.start_steps or r.goal_steps for r in self._lattice_robots()):
            return False
        return vertex_swap_exact(self.scenario, self.margin)

    def _heuristic(self, i: int) -> npt.NDArray[np.int64]:
        """``(ncp + 2,)`` robot ``i``'s exact number of steps to its goal from every padded cell, then from its
        exact start and its exact goal (the virtual nodes)."""
        if i not in self._h:
            self._heuristics([i])
        return self._h[i]

    def _heuristics(self, robots: Iterable[int]) -> None:
        """Compute the missing heuristics of ``robots`` (see :meth:`_heuristic`): one parallel call per
        inflated grid and speed (1000 robots' searches were 4 s on one core, one by one)."""
        groups: dict[tuple[float, bytes], list[int]] = {}
        for i in robots:
            if i not in self._h:
                r = self._lattice_robot(i)
                groups.setdefault((id(self._kind(r.clearance)), r.msteps.tobytes()), []).append(i)
        ncp = self._ncp
        self._room_for(sum(len(m) for m in groups.values()))
        for members in groups.values():
            rs = [self._lattice_robot(i) for i in members]
            block = np.empty((len(rs), ncp + 2), dtype=np.int64)
            kind = self._kind(rs[0].clearance)
            if len(rs) >= PARALLEL_ROBOTS:
                core.backward_steps_many(
                    kind, self._wp, self._dirs, rs[0].msteps, np.array([r.goal_cell for r in rs], dtype=np.int64),
                    np.array([r.goal_steps for r in rs], dtype=np.int64), block[:, :ncp],
                )  # fmt: skip
            else:  # numba's threads cost ~15 ms a call, more than a few searches
                for k, r in enumerate(rs):
                    h = core.backward_steps(kind, self._wp, self._dirs, r.msteps, r.goal_cell, r.goal_steps)
                    block[k, :ncp] = h
            for k, (i, r) in enumerate(zip(members, rs, strict=True)):
                h = block[k]
                h[ncp] = h[r.start_cell] + r.start_steps if h[r.start_cell] < core.INF_STEPS else core.INF_STEPS
                h[ncp + 1] = 0
                self._h[i] = h

    def _cost_to_go(self, i: int) -> npt.NDArray[np.float64]:
        """``(ncp + 2,)`` robot ``i``'s admissible cost-to-go (s) of the terrain-weighted search."""
        if i not in self._hc:
            self._room_for(1)
            r, t = self._lattice_robot(i), self._terrain
            tau, scale = self.time_step, t.scale(r.speed)
            hc = core.backward_cost(
                self._kind(r.clearance), self._slope, self._wp, self._dirs, self.scenario.grid.resolution, t.a2,
                1.0 / r.speed, scale, r.goal_cell, r.goal_steps * tau,
            )  # fmt: skip
            self._hc[i] = np.concatenate([hc, [hc[r.start_cell] + r.start_steps * tau, 0.0]])
        return self._hc[i]

    def _room_for(self, tables: int) -> None:
        """BudgetError unless ``tables`` more per-robot tables of every cell fit ``MAX_TABLE_CELLS`` with those
        already made (a 1024 x 1024 map's 512 robots asked for 4 GiB of them)."""
        cells = (len(self._h) + len(self._hc) + tables) * (self._ncp + 2)
        if tables and cells > MAX_TABLE_CELLS:
            raise BudgetError(
                "the prioritized planner's distance-to-goal tables (robots x map cells)",
                cells,
                MAX_TABLE_CELLS,
                hint=f"{self.n_robots} robots on {self.scenario.grid.shape[0]} x {self.scenario.grid.shape[1]} "
                "cells: fewer robots or a smaller map",
            )

    @property
    def terrain_weighted(self) -> bool:
        """Whether the searches minimise f_pp's slope and turn terms besides time (see :class:`_TerrainCost`)."""
        return self._terrain.active

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_h"] = {}
        state["_hc"] = {}
        state["_given_grids"] = {}  # their kinds are in _kinds; the grids belong to someone else
        state["_grid_by_blocked"] = {}  # likewise (rebuilt if a new clearance comes), and not shipped
        state["_obstacle_distance"] = None
        return state

    # ------------------------------------------------------------------ queries
    @property
    def collision_model(self) -> CollisionModel:
        """MAPF (vertex and swap conflicts, exact for these robots) or DISC (continuous)."""
        return self.mode

    def longest_first(self) -> tuple[int, ...]:
        """Robot indices by decreasing shortest travel time (ties: scenario order)."""
        return tuple(int(i) for i in np.argsort(-self.lower_bounds, kind="stable"))

    def plan_order(
        self,
        order: Sequence[int],
        *,
        base: OrderResult | None = None,
        keep: int = 0,
        deadline: float | None = None,
        stop_at_failure: bool = False,
        max_failures: int | None = None,
        bound: tuple[Objective | str, float] | None = None,
        check_cancel: Callable[[], None] | None = None,
    ) -> OrderResult:
        """Plan the robots in ``order`` (highest priority first).

        Args:
            base: an earlier result whose first ``keep`` robots have the same order: their paths are
                reused (planning is deterministic, so this equals replanning them).
            deadline: ``time.monotonic()`` after which the evaluation stops (``complete=False``).
            stop_at_failure: stop at the first robot that cannot plan; otherwise skip it and go on.
            max_failures: stop (``pruned``) once more robots than this have failed.
            bound: ``(objective, value)``: stop (``pruned``) at the first robot failure, or once a lower
                bound of the objective (the planned robots' arrivals, the others' shortest) reaches value.
            check_cancel: called between robots; raises to cancel.
        """
        order = tuple(int(i) for i in order)
        if sorted(order) != list(range(self.n_robots)):
            raise ValueError(f"order must be a permutation of 0..{self.n_robots - 1}, got {order}")
        if keep and (base is None or base.order[:keep] != order[:keep]):
            raise ValueError("keep > 0 needs a base result with the same first robots")
        base_status = dict(base.failures) if base is not None else {}
        kept = base.paths if base is not None else ()
        least = int(self.lower_bounds.sum()) + self.n_robots
        resv = _Reservations(self, 2 * least, least)
        paths: list[LatticePath | None] = [None] * self.n_robots
        failures: list[tuple[int, int]] = []
        expansions = 0
        bounder = _Bounder(self, bound) if bound is not None else None
        if bound is not None:
            max_failures = 0
        for p, i in enumerate(order):
            if p < keep:
                path = kept[i]
                if path is None:
                    failures.append((i, base_status.get(i, core.NO_PATH)))
            else:
                if check_cancel is not None:
                    check_cancel()
                now = time.monotonic()
                if deadline is not None and now > deadline:
                    return OrderResult(order, tuple(paths), tuple(failures), expansions, complete=False)
                limit = bounder.max_arrival(i) if bounder is not None else int(core.INF_STEPS)
                cap = self._expansions_until(deadline, now)
                while True:
                    status, path, n = self._search(i, resv, limit, max_expansions=cap)
                    now, before = time.monotonic(), now
                    self._searched += n
                    self._search_s += now - before
                    expansions += n
                    if status != core.LIMIT or cap >= self.max_expansions:
                        break
                    # cut short for the deadline: again from scratch with what the time left allows, if more
                    more = self._expansions_until(deadline, now)
                    if more <= cap:
                        return OrderResult(order, tuple(paths), tuple(failures), expansions, complete=False)
                    cap = more
                if path is None:
                    failures.append((i, status))
            if path is None:
                if stop_at_failure:
                    break
                if max_failures is not None and len(failures) > max_failures:
                    return OrderResult(order, tuple(paths), tuple(failures), expansions, pruned=True)
                continue
            paths[i] = path
            if bounder is not None and bounder.add(i, path):
                return OrderResult(order, tuple(paths), tuple(failures), expansions, pruned=True)
            resv.add(i, *self._expand(i, path))
        return OrderResult(order, tuple(paths), tuple(failures), expansions)

    def plan_around(
        self,
        order: Sequence[int],
        reserved: Mapping[int, Trajectory],
        *,
        deadline: float | None = None,
        check_cancel: Callable[[], None] | None = None,
        waits: Mapping[int, int] | None = None,
    ) -> OrderResult:
        """Plan only the robots in ``order`` (highest priority first) around the ``reserved`` robots' given
        trajectories (robot index → trajectory from t = 0, resting at its end afterwards), which stay as they
        are. The result's paths are None for the reserved robots; it stops at the first robot that fails.

        The reserved trajectories are sampled at the lattice steps and taken as linear in between: exact when
        their samples lie on the lattice (a plan of this planner, spliced at a lattice time), a close
        approximation otherwise, so the caller validates the whole plan (plan repair does). ``waits``: robot
        index → lattice steps it must first wait at its start (a delayed robot).
        """
        order = tuple(int(i) for i in order)
        if set(order) & set(reserved) or len(set(order)) != len(order):
            raise ValueError("the planned and the reserved robots must be distinct")
        tau = self.time_step
        least = int(self.lower_bounds[list(order)].sum()) + self.n_robots
        for traj in reserved.values():  # each rests at its last sample (at or after its arrival)
            least += math.ceil(float(traj.times[-1]) / tau) + 1
        resv = _Reservations(self, 2 * least, least)
        resv.add_trajectories(reserved)
        paths: list[LatticePath | None] = [None] * self.n_robots
        failures: list[tuple[int, int]] = []
        expansions = 0
        for i in order:
            if check_cancel is not None:
                check_cancel()
            if deadline is not None and time.monotonic() > deadline:
                return OrderResult(order, tuple(paths), tuple(failures), expansions, complete=False)
            status, path, n = self._search(i, resv, int(core.INF_STEPS), (waits or {}).get(i, 0))
            expansions += n
            if path is None:
                failures.append((i, status))
                break
            paths[i] = path
            resv.add(i, *self._expand(i, path))
        return OrderResult(order, tuple(paths), tuple(failures), expansions)

    def trajectory(self, i: int, path: LatticePath) -> Trajectory:
        """Robot ``i``'s trajectory along a lattice path (a run of waits at one node is one segment)."""
        robot = self.scenario.robots[i]
        xy = self._node_xy(i, path.nodes)
        same_prev = np.zeros(len(xy), dtype=bool)
        same_prev[1:] = path.nodes[1:] == path.nodes[:-1]
        same_next = np.zeros(len(xy), dtype=bool)
        same_next[:-1] = same_prev[1:]
        keep = ~(same_prev & same_next)
        t = path.steps[keep] * self.time_step
        return Trajectory(robot.id, robot.radius, robot.speed, np.column_stack([t, xy[keep]]))

    def _expansions_until(self, deadline: float | None, now: float) -> int:
        """The expansions one search may make: :attr:`max_expansions`, or fewer where the searches so far
        (:attr:`_searched` in :attr:`_search_s`) say that many would run past ``deadline`` (the compiled
        search cannot look at a clock; a disc-mode search of 2 000 000 expansions takes seconds)."""
        if deadline is None or self._search_s < 0.05:
            return self.max_expansions
        rate = self._searched / self._search_s
        return int(min(self.max_expansions, max(1000.0, rate * (deadline - now))))

    def _search(
        self, i: int, resv: _Reservations, max_arrival: int, wait: int = 0, max_expansions: int | None = None
    ) -> tuple[int, LatticePath | None, int]:
        r = self._lattice_robot(i)
        ox, oy, res = self._origin
        t = self._terrain
        if t.active:
            weighted = (True, self._slope, t.a2, t.a3, 1.0 / r.speed, t.scale(r.speed), self.time_step)
            weighted += (self._step_cost(i), self._cost_to_go(i))
        else:
            weighted = (False, _NO_ARRAY, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, _NO_ARRAY)
        status, nodes, steps, n, length, _ = core.astar_cost(
            self._kind(r.clearance), self._wp, self._dirs, r.msteps, ox, oy, res,
            r.start_node, r.start_cell, r.start_steps, r.goal_cell, r.goal_node, r.goal_steps, *r.start, *r.goal,
            r.radius, self._heuristic(i), self.mode.kernel_mode, resv.arrays(), resv.params(),
            self.max_expansions if max_expansions is None else int(max_expansions), max_arrival, int(wait), *weighted,
        )  # fmt: skip
        if status != core.FOUND:
            return int(status), None, int(n)
        return int(status), LatticePath(nodes, steps, float(length)), int(n)

    def _step_cost(self, i: int) -> float:
        """A lower bound (s) of the weighted cost of any action per lattice step: a wait costs τ a step, a move
        at least its travel time at cruise speed over its steps."""
        r, res = self._lattice_robot(i), self.scenario.grid.resolution
        moves = [move_length(d, res) / (r.speed * int(r.msteps[d])) for d in self._dirs]
        return min([self.time_step, *moves])

    def _expand(self, i: int, path: LatticePath) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
        r = self._lattice_robot(i)
        ox, oy, res = self._origin
        return core.expand_path(path.nodes, path.steps, self._ncp, self._wp, ox, oy, res, *r.start, *r.goal)

    def _node_xy(self, i: int, nodes: npt.NDArray[np.int64]) -> npt.NDArray[np.float64]:
        """``(A, 2)`` world positions of path nodes of robot ``i``."""
        r = self._lattice_robot(i)
        ox, oy, res = self._origin
        xy = np.column_stack(cell_centre(*padded_cell(nodes, self._wp), ox, oy, res))
        xy[nodes == self._ncp] = r.start
        xy[nodes == self._ncp + 1] = r.goal
        return xy

    # ------------------------------------------------------------------ results
    def node(self, cell: tuple[int, int]) -> int:
        """The graph node of grid cell (row, col)."""
        return int(padded_index(int(cell[0]), int(cell[1]), self._wp))

    def path(self, i: int, timed_cells: Sequence[tuple[int, tuple[int, int]]]) -> LatticePath:
        """Robot ``i``'s path through ``(step, (row, col))`` action end points (for tests and tools; the
        caller is responsible for it being drivable)."""
        nodes = np.array([self.node(c) for _, c in timed_cells], dtype=np.int64)
        steps = np.array([k for k, _ in timed_cells], dtype=np.int64)
        xy = self._node_xy(i, nodes)
        return LatticePath(nodes, steps, polyline_length(xy))

    @property
    def n_nodes(self) -> int:
        """Graph nodes: the padded cells and the two virtual end points."""
        return self._ncp + 2

    @property
    def goal_cells(self) -> npt.NDArray[np.int64]:
        """``(N,)`` padded cell of each robot's goal."""
        return np.array([r.goal_cell for r in self._lattice_robots()], dtype=np.int64)

    def cells_visited(self, i: int, path: LatticePath) -> npt.NDArray[np.int64]:
        """``(K+1,)`` padded cell robot ``i`` is in (or leaving) at every step of its path."""
        r = self._lattice_robot(i)
        at = self._expand(i, path)[1]
        at[at == self._ncp] = r.start_cell
        at[at == self._ncp + 1] = r.goal_cell
        return at

    def delays(self, result: OrderResult) -> npt.NDArray[np.float64]:
        """``(N,)`` steps each robot arrives later than it could alone (NaN without a path)."""
        arr = np.array([p.arrival if p is not None else np.nan for p in result.paths], dtype=np.float64)
        return arr - self.lower_bounds

    def arrival_times(self, result: OrderResult) -> npt.NDArray[np.float64]:
        """``(N,)`` arrival times (s); NaN for robots without a path."""
        return np.array([p.arrival * self.time_step if p is not None else np.nan for p in result.paths])

    def objective(self, result: OrderResult, kind: Objective | str = Objective.GAMMA) -> float:
        """Γ = γ1·max T_i + γ2·Σ I_i or the sum of costs Σ T_i (``kind``), in seconds, of a feasible result;
        inf otherwise."""
        kind = Objective.parse(kind)
        if not result.feasible:
            return math.inf
        arrivals = self.arrival_times(result)
        if kind is Objective.SOC:
            return float(arrivals.sum())
        speeds = np.array([r.speed for r in self.scenario.robots])
        lengths = np.array([p.length for p in result.paths if p is not None])  # all of them: it is feasible
        idle = float(np.maximum(arrivals - lengths / speeds, 0.0).sum())
        return self.scenario.weights.performance_index(float(arrivals.max()), idle)

    def trajectories(self, result: OrderResult) -> list[Trajectory]:
        """The validator's trajectories (scenario order) of a feasible result; a run of waits at one node
        becomes one segment."""
        out = []
        for i, (robot, path) in enumerate(zip(self.scenario.robots, result.paths, strict=True)):
            if path is None:
                raise ValueError(f"robot {robot.id!r} has no path in this result")
            out.append(self.trajectory(i, path))
        return out

    def describe_failure(self, result: OrderResult) -> str:
        """A human-readable reason naming the first robot that could not plan."""
        if not result.failures:
            return "every robot has a path"
        i, status = result.failures[0]
        rid = self.scenario.robots[i].id
        pos = result.order.index(i)
        text = _FAILURE_TEXT.get(status, "unknown failure").format(limit=self.max_expansions)
        more = f"; {len(result.failures) - 1} more robots failed" if len(result.failures) > 1 else ""
        return f"robot {rid!r} (priority {pos + 1} of {self.n_robots}) cannot plan: {text}{more}"

    def diagnostics(self, result: OrderResult) -> dict[str, Any]:
        ids = [r.id for r in self.scenario.robots]
        return {
            "order": [ids[i] for i in result.order],
            "collision_model": self.mode,
            "time_step_s": self.time_step,
            "steps_per_cell": self.steps_per_cell,
            "pair_margin": self.margin,
            "expansions": result.expansions,
            "lower_bound_sum_of_costs": float(self.lower_bounds.sum() * self.time_step),
        }

    def to_plan(self, result: OrderResult, method: str, **diagnostics: Any) -> PlanResult:
        return PlanResult.success(
            self.scenario,
            method,
            self.trajectories(result),
            diagnostics={**self.diagnostics(result), **diagnostics},
        )
