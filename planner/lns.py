"""Anytime large neighbourhood search (method ``lns``): MAPF-LNS refinement and MAPF-LNS2 repair.

Refinement (MAPF-LNS, Li, Chen, Harabor, Stuckey & Koenig, IJCAI 2021). Start from a collision-free plan
(the first plan of another registered method, or the repair below) and repeat until the time limit: pick a
neighbourhood of ``neighborhood_size`` robots, remove their trajectories, replan them one by one in a random
order with the space-time planner (:mod:`planner.prioritized`'s compiled A*) against all other robots'
trajectories (and the ones already replanned), and keep the new trajectories when the objective (Γ by
default, or the sum of costs) strictly improves. Three neighbourhoods, chosen adaptively as in ALNS (a
weight per heuristic, moved towards the improvement it brought, reaction factor ``REACTION``):

* random: robots drawn uniformly;
* agent-based: the most delayed robot (arrival minus its shortest time alone, not chosen recently), and
  robots whose trajectories pass through the cells of its trajectory (those in its way);
* intersection-based: the robots visiting the cells nearest (breadth-first) to a random intersection cell
  (three or more free neighbours), where robots wait for each other.

Repair (MAPF-LNS2, Li, Chen, Harabor, Stuckey & Koenig, AAAI 2022), used when the initial method finds no
plan, e.g. where prioritized planning fails in every order: build a plan with collisions allowed (every
robot, longest first, takes the path with the fewest collisions with the robots before it, then the
earliest arrival: :func:`planner._lns_core.soft_astar`), then repeatedly replan neighbourhoods of colliding
robots the same way against everybody else, keeping the result when the number of colliding pairs does not
grow, until none collide; then refine. Collisions are counted with the space-time planner's exact rules
(vertex and swap conflicts in MAPF mode, the continuous disc distance otherwise).

Everything is seeded by one ``np.random.Generator``; a run is sequential, so a seed's result depends only on
how many iterations the time limit allows (``max_iterations`` makes it exactly reproducible).
"""

from __future__ import annotations

import inspect
import logging
import math
import time
from collections.abc import Collection
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _lns_core as lcore
from . import _spacetime_core as core
from . import lacam, prioritized, priority_search
from .base import Planner, SolveContext
from .errors import NoPathError
from .geometry import polyline_length
from .grid import FREE, padded_index
from .prioritized import CollisionModel, LatticePath, Objective, OrderResult, PrioritizedPlanner
from .result import PlanResult, Status
from .scenario import Scenario
from .sipp import SafeIntervalTable

__all__ = ["HEURISTICS", "LNSSearch", "lattice_paths", "refine", "solve"]

log = logging.getLogger(__name__)

METHOD = "lns"
PRIORITIZED = "prioritized"
HEURISTICS = ("random", "agent", "intersection", "goal")
REPAIR_HEURISTICS = ("collision", "random-colliding")
DEFAULT_NEIGHBORHOOD = 8
DEFAULT_INITIAL_SHARE = 0.5
REACTION = 0.1  # ALNS reaction factor
_TABU = 16  # agent-based: robots not chosen again before this many others
_SOFT_PENALTY = 8  # fallback soft search: arrival + 8 steps per collision
_LEXI_EXPANSIONS = 20_000
_DELAY_PROB = 0.5  # repair: chance that one robot of the neighbourhood leaves its start late
_MAX_DELAY = 8
_MIN_WEIGHT = 1e-3
#: SIPP expansions per refinement replan (~3 µs each). A robot whose goal another robot passes late has a
#: plateau of equal f (every state that could still reach the goal in time), which an exact search exhausts
#: when that arrival turns out impossible: up to ~10^6 states, seconds, on warehouse-20-40-10-2-1 with 1000
#: agents. Cut off, the neighbourhood is rejected like any other that does not improve (docs/lns.md).
_SIPP_EXPANSIONS = 20_000
_EPS = 1e-9
_GOAL_CANDIDATES = 32  # goal-based: the most delayed robots searched for one whose goal is passed late


# ---------------------------------------------------------------------------------------------- storage
class _Store:
    """Every robot's current trajectory at every lattice step, in buffers shared with the tables:
    positions ``tpos[toff[j] + k]`` and cells ``cells[toff[j] + k]`` for k = 0..tK[j]."""

    def __init__(self, n: int) -> None:
        self.tpos = np.empty((1024, 2))
        self.cells = np.empty(1024, dtype=np.int64)
        self.toff = np.zeros(n, dtype=np.int64)
        self.tK = np.zeros(n, dtype=np.int64)
        self.used = 0

    @property
    def live(self) -> int:
        return int((self.tK + 1).sum())

    def set(self, j: int, pos: npt.NDArray[np.float64], cells: npt.NDArray[np.int64]) -> None:
        k = len(pos)
        if self.used + k > len(self.cells):
            self._compact(k)
        self.tpos[self.used : self.used + k] = pos
        self.cells[self.used : self.used + k] = cells
        self.toff[j] = self.used
        self.tK[j] = k - 1
        self.used += k

    def _compact(self, extra: int) -> None:
        live = self.live
        cap = max(1024, 2 * (live + extra))
        tpos, cells = np.empty((cap, 2)), np.empty(cap, dtype=np.int64)
        off = 0
        for j in range(len(self.toff)):
            o, k = int(self.toff[j]), int(self.tK[j]) + 1
            tpos[off : off + k] = self.tpos[o : o + k]
            cells[off : off + k] = self.cells[o : o + k]
            self.toff[j] = off
            off += k
        self.tpos, self.cells, self.used = tpos, cells, off


class _Table:
    """Reserved trajectories of a set of robots, in one of the space-time core's two layouts: the MAPF
    (step, cell) → robot hash (``lists`` False) or hashed (step, bucket) lists of robots (``lists`` True;
    with one bucket per cell it also holds colliding plans)."""

    def __init__(self, lists: bool, grid: tuple, n_buckets: int, reach: float, margin: float, radii) -> None:
        self.lists = lists
        self.grid = grid  # (nbx, nby, bs, bo_x, bo_y)
        self.nb = n_buckets
        self.reach, self.margin = reach, margin
        self.trad = np.asarray(radii, dtype=np.float64)
        n = len(self.trad)
        self.hkeys = np.full(1024, core.EMPTY, dtype=np.int64)
        self.hvals = np.empty(1024, dtype=np.int64)
        self.ent_robot = np.empty(1024, dtype=np.int64)
        self.ent_next = np.empty(1024, dtype=np.int64)
        self.rest_head = np.full(n_buckets, -1, dtype=np.int64)
        self.rest_robot = np.empty(n, dtype=np.int64)
        self.rest_next = np.empty(n, dtype=np.int64)
        self.hcount = self.n_ent = self.n_rest = self.t_static = 0

    def build(self, store: _Store, members: npt.NDArray[np.int64]) -> None:
        live = store.live
        if self.hkeys.size < 4 * live:
            cap = 1 << int(8 * live).bit_length()
            self.hkeys, self.hvals = np.full(cap, core.EMPTY, dtype=np.int64), np.empty(cap, dtype=np.int64)
        if self.ent_robot.size < live:
            self.ent_robot, self.ent_next = np.empty(2 * live, dtype=np.int64), np.empty(2 * live, dtype=np.int64)
        self.hcount, self.n_ent, self.n_rest, self.t_static = (
            int(v)
            for v in lcore.build_table(
                self.lists,
                members,
                store.cells,
                store.tpos,
                store.toff,
                store.tK,
                self.hkeys,
                self.hvals,
                self.ent_robot,
                self.ent_next,
                self.rest_head,
                self.rest_robot,
                self.rest_next,
                self.nb,
                *self.grid,
            )
        )

    def add(self, store: _Store, j: int) -> None:
        o, K = int(store.toff[j]), int(store.tK[j])
        if 2 * (self.hcount + K + 1) > self.hkeys.size:
            self.hkeys, self.hvals = core.hrehash(
                self.hkeys, self.hvals, 1 << int(4 * (self.hcount + K + 1)).bit_length()
            )
        if self.n_ent + K > self.ent_robot.size:
            self.ent_robot = np.resize(self.ent_robot, 2 * (self.n_ent + K))
            self.ent_next = np.resize(self.ent_next, 2 * (self.n_ent + K))
        if self.lists:
            self.hcount += core.register_disc(
                j, store.tpos[o : o + K + 1], self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.n_ent,
                self.rest_head, self.rest_robot, self.rest_next, self.n_rest, self.nb, *self.grid,
            )  # fmt: skip
            self.n_ent += K
        else:
            self.hcount += core.register_mapf(
                j, store.cells[o : o + K + 1], self.hkeys, self.hvals, self.rest_head, self.rest_robot,
                self.rest_next, self.n_rest, self.nb,
            )  # fmt: skip
        self.n_rest += 1
        self.t_static = max(self.t_static, K)

    def arrays(self, store: _Store) -> tuple:
        return (
            self.hkeys, self.hvals, self.ent_robot, self.ent_next, self.rest_head, self.rest_robot, self.rest_next,
            store.tpos, store.toff, store.tK, self.trad,
        )  # fmt: skip

    def params(self) -> tuple:
        return (self.nb, *self.grid, self.reach, self.margin, self.t_static)


# ---------------------------------------------------------------------------------------------- the search
@dataclass
class _Stats:
    iterations: int = 0
    accepted: int = 0
    repair_iterations: int = 0
    initial_colliding_pairs: int | None = None
    uses: dict[str, int] = field(default_factory=dict)
    gains: dict[str, float] = field(default_factory=dict)


class LNSSearch:
    """One seeded LNS run on a scenario's space-time lattice.

    Args:
        planner: the scenario's precomputation (lattice, heuristics, compiled A*).
        objective: an :class:`~planner.prioritized.Objective` (or its value).
        seed: seeds the run's one ``np.random.Generator``.
        context: deadline, progress and cancel.
        neighborhood_size: robots replanned per iteration.
        max_iterations: stop after this many refinement iterations (None: at the time limit).
        sipp: replan with SIPP in MAPF mode (:mod:`planner.sipp`; False: the space-time A*, as in disc mode;
            both find the earliest arrival, benchmarks compare their speed).
        movable: the robot indices neighbourhoods are drawn from (None: all); the others keep their
            trajectories (plan repair refines around the robots it replanned).
    """

    def __init__(
        self,
        planner: PrioritizedPlanner,
        *,
        objective: Objective | str = Objective.GAMMA,
        seed: int = 0,
        context: SolveContext | None = None,
        neighborhood_size: int = DEFAULT_NEIGHBORHOOD,
        max_iterations: int | None = None,
        sipp: bool = True,
        movable: Collection[int] | None = None,
    ) -> None:
        for name, v, lo in (("neighborhood_size", neighborhood_size, 1), ("max_iterations", max_iterations, 0)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < lo):
                raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
        self.p = planner
        self.objective = Objective.parse(objective)
        self.rng = np.random.default_rng(seed)
        self.ctx = context or SolveContext()
        self.k = neighborhood_size
        self.max_iterations = max_iterations
        n = planner.n_robots
        self.n = n
        self.allowed = np.ones(n, dtype=bool)
        if movable is not None:
            self.allowed[:] = False
            self.allowed[np.asarray(list(movable), dtype=np.int64)] = True
        self.paths: list[LatticePath | None] = [None] * n
        self.store = _Store(n)
        radii = [r.radius for r in planner.scenario.robots]
        disc = planner.mode is CollisionModel.DISC
        self.hard = _Table(disc, planner._bucket_grid, planner._n_buckets, planner._reach, planner.margin, radii)
        if planner.mode is CollisionModel.MAPF:
            g = planner.scenario.grid
            h, w = g.shape
            ox, oy, res = planner._origin
            self.soft = _Table(True, (w, h, res, ox, oy), h * w, 0.0, planner.margin, radii)
        else:
            self.soft = self.hard
        #: MAPF mode: every robot's reservation, kept in step with the store during refinement (SIPP)
        self.sipp = SafeIntervalTable(planner._ncp, planner._wp) if sipp and not disc else None
        self.speeds = np.array([r.speed for r in planner.scenario.robots])
        self.lengths = np.zeros(n)
        self.weights = {h: 1.0 for h in HEURISTICS}
        self.repair_weights = {h: 1.0 for h in REPAIR_HEURISTICS}
        self.stats = _Stats()
        self._visits: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]] | None = None
        self._tabu: list[int] = []
        self._goal_tabu: list[int] = []
        self._owner: npt.NDArray[np.int64] | None = None
        self._last_pass: npt.NDArray[np.int64] | None = None  # lcore.late_passes of the current store
        self._intersections: npt.NDArray[np.int64] | None = None
        self.first_solution_s: float | None = None
        #: soft searches tried in turn: (expansion limit, penalty per collision; 0: fewest collisions first)
        self.soft_schedule = [(_LEXI_EXPANSIONS, 0), (planner.max_expansions, _SOFT_PENALTY), (1 << 40, 1)]

    # ------------------------------------------------------------------ state
    def _set(self, i: int, path: LatticePath) -> None:
        self.paths[i] = path
        pos, at = self.p._expand(i, path)
        r = self.p._lattice_robot(i)
        at = at.copy()
        at[at == self.p._ncp] = r.start_cell
        at[at == self.p._ncp + 1] = r.goal_cell
        self.store.set(i, pos, at)
        self.lengths[i] = path.length
        self._visits = None
        self._last_pass = None

    def load(self, paths: list[LatticePath]) -> None:
        """Start from these (collision-free) trajectories."""
        for i, path in enumerate(paths):
            self._set(i, path)

    def result(self) -> OrderResult:
        return OrderResult(tuple(range(self.n)), tuple(self.paths), (), 0)

    def value(self) -> float:
        """The objective of the current trajectories (s)."""
        tau = self.p.time_step
        arrivals = self.store.tK * tau
        if self.objective is Objective.SOC:
            return float(arrivals.sum())
        idle = float(np.maximum(arrivals - self.lengths / self.speeds, 0.0).sum())
        return self.p.scenario.weights.performance_index(float(arrivals.max()), idle)

    def _others(self, nbhd: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
        mask = np.ones(self.n, dtype=bool)
        mask[nbhd] = False
        return np.flatnonzero(mask).astype(np.int64)

    def _search_args(self, i: int) -> tuple:
        p, r = self.p, self.p._lattice_robot(i)
        ox, oy, res = p._origin
        return (
            p._kind(r.clearance), p._wp, p._dirs, r.msteps, ox, oy, res, r.start_node, r.start_cell, r.start_steps,
            r.goal_cell, r.goal_node, r.goal_steps, *r.start, *r.goal, r.radius, p._heuristic(i),
        )  # fmt: skip

    def _hard(self, i: int, max_arrival: int) -> LatticePath | None:
        """Robot ``i``'s earliest collision-free path against the hard table (SIPP's table in MAPF mode),
        arriving by ``max_arrival``."""
        if self.sipp is not None:
            r = self.p._lattice_robot(i)
            found = self.sipp.search(
                self.p._kind(r.clearance), self.p._dirs, r.start_cell, r.goal_cell, self.p._heuristic(i),
                max_expansions=min(self.p.max_expansions, _SIPP_EXPANSIONS), max_arrival=max_arrival,
            )  # fmt: skip
            if found is None:
                return None
            nodes, steps = found
            return LatticePath(nodes, steps, float(np.count_nonzero(np.diff(nodes))) * self.p._origin[2])
        mode = self.p.mode.kernel_mode
        status, nodes, steps, _, length = core.astar(
            *self._search_args(i), mode, self.hard.arrays(self.store), self.hard.params(), self.p.max_expansions,
            max_arrival, 0,
        )  # fmt: skip
        return LatticePath(nodes, steps, float(length)) if status == core.FOUND else None

    def _soft(self, i: int, delay: int = 0) -> tuple[LatticePath, int]:
        """Robot ``i``'s path with the fewest collisions with the soft table (then the earliest arrival),
        leaving its start after ``delay`` steps."""
        mode = self.p.mode.kernel_mode
        args = (*self._search_args(i), mode, self.soft.arrays(self.store), self.soft.params(), i)
        for limit, penalty in self.soft_schedule:
            status, nodes, steps, _, length, c = lcore.soft_astar(*args, limit, penalty, delay)
            if status == core.FOUND:
                return LatticePath(nodes, steps, float(length)), int(c)
        raise NoPathError(
            f"robot {self.p.scenario.robots[i].id!r} has no path to its goal", robot=self.p.scenario.robots[i].id
        )

    # ------------------------------------------------------------------ neighbourhoods
    def _visit_index(self) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        if self._visits is None:
            st = self.store
            self._visits = lcore.visits(st.cells, st.toff, st.tK, self.n, self.p._ncp)
        return self._visits

    def _robots_at(self, cells) -> npt.NDArray[np.int64]:
        ptr, rob = self._visit_index()
        cells = np.unique(np.asarray(cells, dtype=np.int64))
        if not len(cells):
            return np.zeros(0, dtype=np.int64)
        return np.unique(np.concatenate([rob[ptr[c] : ptr[c + 1]] for c in cells]))

    @property
    def size(self) -> int:
        """Robots per neighbourhood: at most all but one (replanning everybody is a priority order again)."""
        movable = int(self.allowed.sum())
        return max(1, min(self.k, self.n - 1 if movable == self.n else movable))

    def _fill(self, chosen: list[int], pool, k: int | None = None) -> list[int]:
        """``chosen`` plus robots drawn from ``pool`` and then from everyone, up to ``k`` (default: the
        neighbourhood size)."""
        k = self.size if k is None else k
        have = np.zeros(self.n, dtype=bool)  # vectorised: a Python loop over 1000 robots cost ~0.3 ms
        have[np.asarray(chosen, dtype=np.int64)] = True
        for src in (np.asarray(pool, dtype=np.int64), np.arange(self.n)):
            rest = src[~have[src] & self.allowed[src]]  # in src's order (pools hold no repeats)
            if len(chosen) >= k or not rest.size:
                continue
            take = self.rng.choice(rest.size, size=min(k - len(chosen), rest.size), replace=False)
            for t in np.sort(take):
                chosen.append(int(rest[int(t)]))
                have[rest[int(t)]] = True
        return chosen[:k]

    def _agent_based(self) -> list[int]:
        delays = self.store.tK - self.p.lower_bounds
        by_delay = np.argsort(-delays, kind="stable")
        ok = (delays[by_delay] > 0) & ~np.isin(by_delay, np.asarray(self._tabu, dtype=np.int64))
        cand = by_delay[ok & self.allowed[by_delay]]
        if not cand.size:
            self._tabu = []
            return self._fill([], [])
        a = int(cand[0])
        self._tabu = ([*self._tabu, a])[-min(_TABU, max(1, self.n // 2)) :]
        o, K = int(self.store.toff[a]), int(self.store.tK[a])
        return self._fill([a], self._robots_at(self.store.cells[o : o + K + 1]))

    def _late_passers(self, a: int) -> npt.NDArray[np.int64]:
        """The robots that drive over robot ``a``'s goal cell at or after ``a``'s earliest arrival, latest
        pass first: while they keep their trajectories, ``a`` cannot finish before the last of them."""
        g = int(self.p._lattice_robot(a).goal_cell)
        ptr, rob = self._visit_index()
        lb, st = int(self.p.lower_bounds[a]), self.store
        found, last = [], []
        for j in rob[ptr[g] : ptr[g + 1]]:
            j = int(j)
            if j == a or not self.allowed[j]:
                continue
            o, K = int(st.toff[j]), int(st.tK[j])
            at = np.flatnonzero(st.cells[o + min(lb, K + 1) : o + K + 1] == g)
            if at.size:
                found.append(j)
                last.append(int(at[-1]))
        order = np.argsort(-np.asarray(last, dtype=np.int64), kind="stable")
        return np.asarray(found, dtype=np.int64)[order]

    def _goal_based(self) -> tuple[list[int], int | None]:
        """Goal-based (a variant of agent-based for the goal-holding delays): the most delayed robot that
        others pass at its goal after it could have arrived, with those robots, then robots on its path.
        Returns the neighbourhood and the robot to replan first (it takes its goal early; the others go
        around or wait). Without such a robot: agent-based."""
        delays = self.store.tK - self.p.lower_bounds
        by_delay = np.argsort(-delays, kind="stable")
        tabu = np.asarray(self._goal_tabu, dtype=np.int64)
        st = self.store
        if self._last_pass is None:
            self._last_pass = lcore.late_passes(st.cells, st.toff, st.tK, self._goal_owner(), self.p.lower_bounds)
        d = delays[by_delay]
        ok = (d > 0) & (self._last_pass[by_delay] >= 0) & ~np.isin(by_delay, tabu) & self.allowed[by_delay]
        for a in by_delay[ok][:_GOAL_CANDIDATES]:
            a = int(a)
            passers = self._late_passers(a)
            if passers.size:  # (a passer that may not be replanned does not count)
                self._goal_tabu = ([*self._goal_tabu, a])[-min(_TABU, max(1, self.n // 2)) :]
                chosen = [a, *(int(j) for j in passers[: self.size - 1])]
                return self._fill(chosen, self._robots_at(self._cells(a))), a
        self._goal_tabu = []
        return self._agent_based(), None

    def _goal_owner(self) -> npt.NDArray[np.int64]:
        """``(ncp,)`` the robot whose goal cell each padded cell is (-1: none)."""
        if self._owner is None:
            owner = np.full(self.p._ncp, -1, dtype=np.int64)
            for i in range(self.n):
                owner[self.p._lattice_robot(i).goal_cell] = i
            self._owner = owner
        return self._owner

    def _intersection_cells(self) -> npt.NDArray[np.int64]:
        cells = self._intersections
        if cells is None:
            kind = self.p._kind(self.p._lattice_robot(0).clearance)
            free = np.flatnonzero(kind == FREE)
            wp = self.p._wp
            deg = sum((kind[free + d] == FREE).astype(int) for d in (1, -1, wp, -wp))
            cells = self._intersections = free[deg >= 3] if (deg >= 3).any() else free
        return cells

    def _intersection_based(self) -> list[int]:
        cells = self._intersection_cells()
        kind = self.p._kind(self.p._lattice_robot(0).clearance)
        wp = self.p._wp
        start = int(cells[int(self.rng.integers(len(cells)))])
        ptr, rob = self._visit_index()
        seen, frontier, chosen, have = {start}, [start], [], set()
        k = self.size
        while frontier and len(chosen) < k:
            nxt = []
            for c in frontier:
                here = [int(j) for j in rob[ptr[c] : ptr[c + 1]] if int(j) not in have and self.allowed[j]]
                for t in self.rng.permutation(len(here)):
                    if len(chosen) < k:
                        chosen.append(here[int(t)])
                        have.add(here[int(t)])
                for d in (1, -1, wp, -wp):
                    v = c + d
                    if kind[v] == FREE and v not in seen:
                        seen.add(v)
                        nxt.append(v)
            frontier = nxt
        return self._fill(chosen, [])

    def _neighborhood(self, heuristic: str) -> tuple[npt.NDArray[np.int64], int | None]:
        """The robots to replan and the one to replan first (None: all in a random order)."""
        first = None
        if heuristic == "agent":
            chosen = self._agent_based()
        elif heuristic == "intersection":
            chosen = self._intersection_based()
        elif heuristic == "goal":
            chosen, first = self._goal_based()
        else:
            chosen = self._fill([], [])
        return np.array(sorted(chosen), dtype=np.int64), first

    def _pick(self, weights: dict[str, float]) -> str:
        names = list(weights)
        w = np.array([weights[h] for h in names])
        return names[int(self.rng.choice(len(names), p=w / w.sum()))]

    @staticmethod
    def _reward(weights: dict[str, float], h: str, gain: float) -> None:
        weights[h] = max((1 - REACTION) * weights[h] + REACTION * max(gain, 0.0), _MIN_WEIGHT)

    # ------------------------------------------------------------------ refinement
    def _cells(self, i: int) -> npt.NDArray[np.int64]:
        o, K = int(self.store.toff[i]), int(self.store.tK[i])
        return self.store.cells[o : o + K + 1]

    def _replan(self, nbhd: npt.NDArray[np.int64], old_value: float, first: int | None = None) -> bool:
        """Replan ``nbhd`` against the others (``first`` first, the rest in a random order); keep the new
        paths if the objective improves."""
        old = [self.paths[i] for i in nbhd]
        visits = (self._visits, self._last_pass)
        sipp = self.sipp
        if sipp is not None:
            for i in nbhd:
                sipp.vacate(int(i), self._cells(int(i)))
        else:
            self.hard.build(self.store, self._others(nbhd))
        replanned = []
        order = self.rng.permutation(nbhd)
        if first is not None:
            order = np.concatenate([[first], order[order != first]])
        lb = self.p.lower_bounds
        soc = self.objective is Objective.SOC
        budget = int(self.store.tK[nbhd].sum()) - 1
        rest = int(lb[nbhd].sum())
        used = 0
        ok = True
        for i in order:
            i = int(i)
            rest -= int(lb[i])
            limit = budget - used - rest if soc else int(core.INF_STEPS)
            path = self._hard(i, limit) if limit >= lb[i] else None
            if path is None:
                ok = False
                break
            self._set(i, path)
            replanned.append(i)
            if sipp is not None:
                sipp.occupy(i, self._cells(i))
            else:
                self.hard.add(self.store, i)
            used += path.arrival
        if ok and self.value() < old_value - _EPS:
            return True
        if sipp is not None:
            for i in replanned:
                sipp.vacate(i, self._cells(i))
        self._restore(nbhd, old, visits)
        if sipp is not None:
            for i in nbhd:
                sipp.occupy(int(i), self._cells(int(i)))
        return False

    def _restore(self, nbhd: npt.NDArray[np.int64], old: list[LatticePath | None], visits) -> None:
        """Put the neighbourhood's old paths back (the visit index of before stays valid)."""
        for i, path in zip(nbhd, old, strict=True):
            if self.paths[int(i)] is not path:
                self._set(int(i), path)
        self._visits, self._last_pass = visits

    def refine(self) -> None:
        """Improve the current (collision-free) trajectories until the deadline or ``max_iterations``."""
        best = self.value()
        done = 0
        if self.sipp is not None:  # the store may have changed since (load, repair): reserve it afresh
            st = self.store
            self.sipp = SafeIntervalTable(self.p._ncp, self.p._wp, int(st.tK.max()) + 1)
            self.sipp.occupy_all(st.cells, st.toff, st.tK, np.arange(self.n, dtype=np.int64))
        while self.max_iterations is None or done < self.max_iterations:
            self.ctx.check_cancel()
            if self.ctx.expired() or not (self.store.tK - self.p.lower_bounds).any():
                break  # time is up, or every robot arrives as early as it could alone: optimal
            h = self._pick(self.weights)
            nbhd, first = self._neighborhood(h)
            accepted = self._replan(nbhd, best, first)
            done += 1
            self.stats.iterations += 1
            self.stats.uses[h] = self.stats.uses.get(h, 0) + 1
            gain = 0.0
            if accepted:
                new = self.value()
                gain = best - new
                best = new
                self.stats.accepted += 1
                self.stats.gains[h] = self.stats.gains.get(h, 0.0) + gain
            self._reward(self.weights, h, gain)
            self._report(best)

    def _report(self, best: float | None) -> None:
        limit = self.ctx.deadline - self.ctx.started
        elapsed = time.monotonic() - self.ctx.started
        frac = elapsed / limit if math.isfinite(limit) and limit > 0 else 0.0
        if self.max_iterations is not None:
            frac = max(frac, self.stats.iterations / self.max_iterations)
        self.ctx.report(frac, best)

    # ------------------------------------------------------------------ repair
    def _conflicts(self, i: int) -> set[int]:
        """The robots robot ``i`` collides with, against the soft table of everybody."""
        mode = self.p.mode.kernel_mode
        st = self.store
        o, K = int(st.toff[i]), int(st.tK[i])
        pos = st.tpos[o : o + K + 1]
        hits = lcore.robot_hits(mode, i, pos, self.p._lattice_robot(i).radius, self.soft.arrays(st), self.soft.params())
        return {int(j) for j in np.unique(hits)}

    def _graph(self) -> dict[int, set[int]]:
        self.soft.build(self.store, np.arange(self.n, dtype=np.int64))
        return {i: c for i in range(self.n) if (c := self._conflicts(i))}

    @staticmethod
    def _pairs(graph: dict[int, set[int]]) -> int:
        return sum(len(c) for c in graph.values()) // 2

    def initial_soft(self) -> dict[int, set[int]] | None:
        """LNS2's initial solution: robots longest first, each with the fewest collisions with those before;
        its collision graph (None when the deadline came first)."""
        self.soft.build(self.store, np.zeros(0, dtype=np.int64))
        for i in self.p.longest_first():
            self.ctx.check_cancel()
            if self.ctx.expired():
                return None
            path, _ = self._soft(i)
            self._set(i, path)
            self.soft.add(self.store, i)
        return self._graph()

    def _repair_neighborhood(self, heuristic: str, graph: dict[int, set[int]]) -> npt.NDArray[np.int64]:
        colliding = sorted(graph)
        k = min(self.k, self.n)  # the repair may replan everybody: the perturbation changes the outcome
        if heuristic == "collision":  # a connected piece of the collision graph, then robots in its way
            a = colliding[int(self.rng.integers(len(colliding)))]
            chosen, seen, frontier = [a], {a}, [a]
            while frontier and len(chosen) < k:
                nxt = []
                for u in frontier:
                    for v in sorted(graph.get(u, ())):
                        if v not in seen and len(chosen) < k:
                            seen.add(v)
                            chosen.append(v)
                            nxt.append(v)
                frontier = nxt
            o, K = int(self.store.toff[a]), int(self.store.tK[a])
            chosen = self._fill(chosen, self._robots_at(self.store.cells[o : o + K + 1]), k)
        else:
            chosen = self._fill([], colliding, k)
        return np.array(sorted(chosen), dtype=np.int64)

    def repair(self, graph: dict[int, set[int]]) -> dict[int, set[int]]:
        """Replan neighbourhoods of colliding robots until none collide or the deadline; the remaining graph."""
        self.stats.initial_colliding_pairs = self._pairs(graph)
        pairs = self.stats.initial_colliding_pairs
        while graph and not self.ctx.expired():
            self.ctx.check_cancel()
            h = self._pick(self.repair_weights)
            nbhd = self._repair_neighborhood(h, graph)
            old = [self.paths[int(i)] for i in nbhd]
            visits = (self._visits, self._last_pass)
            self.soft.build(self.store, self._others(nbhd))
            # Perturbation: sometimes one robot leaves its start late. Best responses alone can cycle when
            # two robots must give way to each other (one waits while the other dodges).
            late = int(self.rng.choice(nbhd)) if self.rng.random() < _DELAY_PROB else -1
            for i in self.rng.permutation(nbhd):
                delay = int(self.rng.integers(1, _MAX_DELAY + 1)) if int(i) == late else 0
                path, _ = self._soft(int(i), delay)
                self._set(int(i), path)
                self.soft.add(self.store, int(i))
            members = set(int(i) for i in nbhd)
            new = {u: {v for v in vs if v not in members} for u, vs in graph.items() if u not in members}
            for i in members:
                for j in self._conflicts(i):
                    new.setdefault(i, set()).add(j)
                    new.setdefault(j, set()).add(i)
            new = {u: vs for u, vs in new.items() if vs}
            new_pairs = self._pairs(new)
            self.stats.repair_iterations += 1
            self._reward(self.repair_weights, h, pairs - new_pairs)
            if new_pairs <= pairs:
                graph, pairs = new, new_pairs
            else:
                self._restore(nbhd, old, visits)
            self._report(None)
        return graph

    def diagnostics(self) -> dict[str, Any]:
        s = self.stats
        return {
            "objective": self.objective.value,
            "neighborhood_size": self.k,
            "iterations": s.iterations,
            "accepted_moves": s.accepted,
            "repair_iterations": s.repair_iterations,
            "initial_colliding_pairs": s.initial_colliding_pairs,
            "heuristic_uses": dict(s.uses),
            "heuristic_gains": dict(s.gains),
            "heuristic_weights": dict(self.weights),
        }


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
) -> PlanResult:
    """Improve a solved plan of ``scenario`` by LNS until the time limit; never worse than ``plan``.

    A plan that is not on the scenario's space-time lattice (see :func:`lattice_paths`) is returned as it is,
    with ``diagnostics["lns"]`` saying so. ``planner``: the scenario's planner to search with (default: a new
    one; plan repair passes one whose robots mid-move go on, see ``start_cells``); ``movable``: the robot
    indices that may be replanned (default: all).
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
        max_iterations=max_iterations, movable=movable,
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
        max_iterations=max_iterations,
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
