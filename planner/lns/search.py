"""One seeded LNS run (:class:`LNSSearch`): refinement (MAPF-LNS) and repair (MAPF-LNS2); see
:mod:`planner.lns`."""

from __future__ import annotations

import concurrent.futures as cf
import math
import os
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
from ..sipp import Group, SafeIntervalTable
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
#: the tables cover the makespan + 2 × this (rounded up to 64 steps), and grow when the makespan comes within
#: this of their end: a replanned robot may arrive at least 63 steps after the makespan, never beyond the horizon
_SLACK_STEPS = 64
_MAX_WORKERS = 4  # parallel neighbourhoods per round at most: more of them collide with each other


# ---------------------------------------------------------------------------------------------- the search
@dataclass
class _Stats:
    iterations: int = 0
    accepted: int = 0
    repair_iterations: int = 0
    reused_paths: int = 0  # robots replanned that kept their old path (still free, as early as a search's)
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
        workers: neighbourhoods replanned at once in MAPF mode with SIPP, in threads, each against its own
            copy of the reservation table (None: the context executor's workers, at most this machine's
            cores, else its cores; at most 4). A seed's result is reproducible for a given number of workers.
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
        workers: int | None = None,
    ) -> None:
        checks = (
            ("neighborhood_size", neighborhood_size, 1),
            ("max_iterations", max_iterations, 0),
            ("workers", workers, 1),
        )
        for name, v, lo in checks:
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
        if workers is None:
            ex = self.ctx.executor
            cores = os.cpu_count() or 1  # the threads run here, whatever the executor's own workers are
            workers = min(ex.workers, cores) if ex is not None else cores
        self.workers = max(1, min(_MAX_WORKERS, int(workers))) if self.sipp is not None else 1
        self._tables: list[SafeIntervalTable] = []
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
        return self._value_with(self.store.tK, self.lengths)

    def _value_with(self, tK: npt.NDArray[np.int64], lengths: npt.NDArray[np.float64]) -> float:
        """The objective of trajectories arriving at steps ``tK`` with path lengths ``lengths`` (m)."""
        arrivals = tK * self.p.time_step
        if self.objective is Objective.SOC:
            return float(arrivals.sum())
        idle = float(np.maximum(arrivals - lengths / self.speeds, 0.0).sum())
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
        """Robot ``i``'s earliest collision-free path against the hard table (disc mode, or MAPF mode without
        SIPP), arriving by ``max_arrival``."""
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
    def _order(self, nbhd: npt.NDArray[np.int64], first: int | None) -> npt.NDArray[np.int64]:
        """The replanning order: ``first`` first (if given), the rest in a random order."""
        order = self.rng.permutation(nbhd)
        if first is not None:
            order = np.concatenate([[first], order[order != first]])
        return order.astype(np.int64)

    def _budget(self, nbhd: npt.NDArray[np.int64]) -> int:
        """The largest sum of arrivals that still improves the sum of costs."""
        return int(self.store.tK[nbhd].sum()) - 1

    def _replan(self, nbhd: npt.NDArray[np.int64], old_value: float, first: int | None = None) -> bool:
        """Replan ``nbhd`` against the others with the space-time A* (disc mode, or MAPF mode without SIPP;
        ``first`` first, the rest in a random order); keep the new paths if the objective improves. In disc
        mode a robot whose old path arrives as early as it could alone and is still free keeps it without a
        search (the A* would find the same arrival)."""
        old = [self.paths[i] for i in nbhd]
        visits = (self._visits, self._last_pass)
        self.hard.build(self.store, self._others(nbhd))
        order = self._order(nbhd, first)
        lb = self.p.lower_bounds
        soc = self.objective is Objective.SOC
        budget = self._budget(nbhd)
        rest = int(lb[nbhd].sum())
        used = 0
        ok = True
        for i in order:
            i = int(i)
            rest -= int(lb[i])
            limit = budget - used - rest if soc else int(core.INF_STEPS)
            was = self.paths[i]
            if self.hard.lists and was is not None and was.arrival == lb[i] <= limit and self._free(i):
                path = was  # unchanged in the store
                self.stats.reused_paths += 1
            else:
                path = self._hard(i, limit) if limit >= lb[i] else None
                if path is None:
                    ok = False
                    break
                self._set(i, path)
            self.hard.add(self.store, i)
            used += path.arrival
        if ok and self.value() < old_value - _EPS:
            return True
        self._restore(nbhd, old, visits)
        return False

    def _free(self, i: int) -> bool:
        """Whether robot ``i``'s stored trajectory (then resting at its goal for good) collides with nobody in
        the hard table (its disc-mode layout: lists of robots per step and bucket, as the collision count
        reads them; in MAPF mode the hard table is a (step, cell) hash and SIPP has its own test)."""
        st = self.store
        o, K = int(st.toff[i]), int(st.tK[i])
        r = self.p._lattice_robot(i)
        hits = lcore.robot_hits(
            self.p.mode.kernel_mode, i, st.tpos[o : o + K + 1], r.radius, self.hard.arrays(st), self.hard.params()
        )
        return hits.size == 0

    def _restore(self, nbhd: npt.NDArray[np.int64], old: list[LatticePath | None], visits) -> None:
        """Put the neighbourhood's old paths back (the visit index of before stays valid)."""
        for i, path in zip(nbhd, old, strict=True):
            if self.paths[int(i)] is not path:
                self._set(int(i), path)
        self._visits, self._last_pass = visits

    # ------------------------------------------------------------------ refinement with SIPP, in parallel
    def _reserve(self) -> None:
        """Every robot's reservation in one SIPP table per worker (the store may have changed since the last
        refinement: load, repair)."""
        st = self.store
        table = SafeIntervalTable(self.p._ncp, self.p._wp, self._horizon())
        table.occupy_all(st.cells, st.toff, st.tK, np.arange(self.n, dtype=np.int64))
        self.sipp = table
        self._tables = [table] + [table.copy() for _ in range(self.workers - 1)]

    def _horizon(self) -> int:
        """Steps the tables cover: no replanned path arrives later (the makespan and 128 steps; a table is
        ``ncp`` bytes a step, and there is one per worker)."""
        return int(self.store.tK.max()) + 2 * _SLACK_STEPS

    def _disjoint_neighbourhoods(self, count: int) -> list[tuple[str, npt.NDArray[np.int64], int | None]]:
        """Up to ``count`` neighbourhoods without a robot in common: ``(heuristic, robots, first)`` each."""
        allowed = self.allowed.copy()
        picks = []
        try:
            while len(picks) < count and self.allowed.any():
                h = self._pick(self.weights)
                nbhd, first = self._neighborhood(h)
                if not nbhd.size:
                    break
                picks.append((h, nbhd, first))
                self.allowed[nbhd] = False
        finally:
            self.allowed[:] = allowed
        return picks

    def _group(self, nbhd: npt.NDArray[np.int64], first: int | None) -> Group:
        order = self._order(nbhd, first)
        p = self.p
        rs = [p._lattice_robot(int(i)) for i in order]
        old = [self._cells(int(i)) for i in order]
        return Group(
            order=order,
            kinds=np.stack([p._kind(r.clearance) for r in rs]),
            hs=np.stack([p._heuristic(int(i)) for i in order]),
            dirs=p._dirs,
            starts=np.array([r.start_cell for r in rs], dtype=np.int64),
            goals=np.array([r.goal_cell for r in rs], dtype=np.int64),
            lbs=p.lower_bounds[order].astype(np.int64),
            old_cells=np.concatenate(old),
            old_off=np.concatenate([[0], np.cumsum([c.size for c in old])]).astype(np.int64),
            soc=self.objective is Objective.SOC,
            budget=self._budget(nbhd) if self.objective is Objective.SOC else int(core.INF_STEPS),
        )

    def _round(self, picks: list, pool: cf.ThreadPoolExecutor | None, best: float) -> list[tuple[str, float]]:
        """One round of refinement with SIPP: the disjoint neighbourhoods ``picks`` (see
        :meth:`_disjoint_neighbourhoods`), each replanned in its own table against the current plan (the first
        in this thread, the others in the pool's). The improving ones are kept, best first, unless one's new
        paths collide with those of a group kept before it. Returns ``(heuristic, gain)`` for each
        neighbourhood.

        While the threads search, this one waits: drawing the next neighbourhoods meanwhile (Python, holding
        the GIL) made the threads wait for it to return their results, and was measured slower (132 against
        173 iterations/s, random-64-64-10 with 1000 agents)."""
        groups = [self._group(nbhd, first) for _, nbhd, first in picks]
        if int(self.store.tK.max()) + _SLACK_STEPS > self._tables[0].horizon:  # the makespan grew: all alike
            for t in self._tables:
                t.reserve_horizon(self._horizon())
        cap = min(self.p.max_expansions, _SIPP_EXPANSIONS)
        tables = self._tables

        def run(k: int) -> None:  # table k replans group k, then puts its old paths back (one compiled call)
            tables[k].replan_group(groups[k], max_expansions=cap, restore=True)

        futures = [pool.submit(run, k) for k in range(1, len(groups))] if pool else []
        run(0)
        for f in futures:
            f.result()
        res = self.p._origin[2]
        st = self.store
        # each complete group's new path lengths (m): a reused path keeps its own
        new_lengths = {
            k: np.where(g.reused, self.lengths[g.order], g.moves() * res) for k, g in enumerate(groups) if g.complete
        }

        def applied(tK, lengths, k: int):
            tK, lengths = tK.copy(), lengths.copy()
            tK[groups[k].order] = groups[k].arrivals()
            lengths[groups[k].order] = new_lengths[k]
            return tK, lengths

        alone = [self._value_with(*applied(st.tK, self.lengths, k)) if k in new_lengths else math.inf
                 for k in range(len(groups))]  # fmt: skip
        self.stats.reused_paths += sum(int(g.reused[: g.done].sum()) for g in groups)
        kept: list[int] = []
        gains = [0.0] * len(groups)  # what each kept group adds to the round's improvement
        tK, lengths, current = st.tK, self.lengths, best
        for k in sorted(range(len(groups)), key=lambda k: alone[k]):
            g = groups[k]
            if not alone[k] < best - _EPS or any(g.collides_with(groups[j]) for j in kept):
                continue
            tK2, lengths2 = applied(tK, lengths, k)
            v = self._value_with(tK2, lengths2)
            if v < current - _EPS:
                kept.append(k)
                gains[k] = current - v
                tK, lengths, current = tK2, lengths2, v
        for t in tables:  # every table holds the kept paths
            for k in kept:
                t.vacate_old(groups[k])
                t.occupy_group(groups[k])
        for k in kept:
            g = groups[k]
            for a, i in enumerate(g.order):
                if g.reused[a]:
                    continue  # its old path, unchanged
                nodes = g.nodes[g.node_off[a] : g.node_off[a + 1]].copy()
                steps = g.steps[g.node_off[a] : g.node_off[a + 1]].copy()
                self._set(int(i), LatticePath(nodes, steps, float(new_lengths[k][a])))
        return [(h, gains[k]) for k, (h, _, _) in enumerate(picks)]

    def refine(self) -> None:
        """Improve the current (collision-free) trajectories until the deadline or ``max_iterations``."""
        best = self.value()
        done = 0
        pool = None
        if self.sipp is not None:
            self._reserve()
            if self.workers > 1:
                pool = cf.ThreadPoolExecutor(self.workers - 1, thread_name_prefix="fleetplan-lns")
        try:
            while self.max_iterations is None or done < self.max_iterations:
                self.ctx.check_cancel()
                if self.ctx.expired() or not (self.store.tK - self.p.lower_bounds).any():
                    break  # time is up, or every robot arrives as early as it could alone: optimal
                if self.sipp is not None:
                    picks = self._disjoint_neighbourhoods(self._width(done))
                    outcomes = self._round(picks, pool, best) if picks else []
                else:
                    h = self._pick(self.weights)
                    nbhd, first = self._neighborhood(h)
                    old = best
                    outcomes = [(h, old - self.value() if self._replan(nbhd, old, first) else 0.0)]
                if not outcomes:
                    break  # no robot may be replanned
                for h, gain in outcomes:
                    done += 1
                    self.stats.iterations += 1
                    self.stats.uses[h] = self.stats.uses.get(h, 0) + 1
                    if gain > 0:
                        self.stats.accepted += 1
                        self.stats.gains[h] = self.stats.gains.get(h, 0.0) + gain
                    self._reward(self.weights, h, gain)
                best = self.value()
                self._report(best)
        finally:
            if pool is not None:
                pool.shutdown()

    def _width(self, done: int) -> int:
        """Neighbourhoods in a round, after ``done`` iterations: one per worker, within ``max_iterations``."""
        return self.workers if self.max_iterations is None else max(0, min(self.workers, self.max_iterations - done))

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
            "workers": self.workers,
            "iterations": s.iterations,
            "accepted_moves": s.accepted,
            "repair_iterations": s.repair_iterations,
            "reused_paths": s.reused_paths,
            "initial_colliding_pairs": s.initial_colliding_pairs,
            "heuristic_uses": dict(s.uses),
            "heuristic_gains": dict(s.gains),
            "heuristic_weights": dict(self.weights),
        }
