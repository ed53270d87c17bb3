"""One seeded LNS run (:class:`LNSSearch`): refinement (MAPF-LNS) and repair (MAPF-LNS2); see
:mod:`planner.lns`."""

from __future__ import annotations

import math
import time
from collections.abc import Collection
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _lns_core as lcore
from .. import _spacetime_core as core
from ..base import SolveContext
from ..errors import NoPathError
from ..prioritized import CollisionModel, LatticePath, Objective, OrderResult, PrioritizedPlanner
from ..sipp import SafeIntervalTable
from .neighbourhoods import HEURISTICS, Neighbourhoods
from .storage import _Store, _Table

REPAIR_HEURISTICS = ("collision", "random-colliding")
DEFAULT_NEIGHBORHOOD = 8
_SOFT_PENALTY = 8  # fallback soft search: arrival + 8 steps per collision
_LEXI_EXPANSIONS = 20_000
_DELAY_PROB = 0.5  # repair: chance that one robot of the neighbourhood leaves its start late
_MAX_DELAY = 8
#: SIPP expansions per refinement replan (~3 µs each). A robot whose goal another robot passes late has a
#: plateau of equal f (every state that could still reach the goal in time), which an exact search exhausts
#: when that arrival turns out impossible: up to ~10^6 states, seconds, on warehouse-20-40-10-2-1 with 1000
#: agents. Cut off, the neighbourhood is rejected like any other that does not improve (docs/lns.md).
_SIPP_EXPANSIONS = 20_000
_EPS = 1e-9


# ---------------------------------------------------------------------------------------------- the search
@dataclass
class _Stats:
    iterations: int = 0
    accepted: int = 0
    repair_iterations: int = 0
    initial_colliding_pairs: int | None = None
    uses: dict[str, int] = field(default_factory=dict)
    gains: dict[str, float] = field(default_factory=dict)


class LNSSearch(Neighbourhoods):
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

    # ------------------------------------------------------------------ refinement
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
