"""LNS's neighbourhoods and their adaptive choice (ALNS); see :mod:`planner.lns`."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _lns_core as lcore
from ..grid import FREE
from ..prioritized import PrioritizedPlanner
from .storage import _Store

HEURISTICS = ("random", "agent", "intersection", "goal")
REACTION = 0.1  # ALNS reaction factor
_TABU = 16  # agent-based: robots not chosen again before this many others
_MIN_WEIGHT = 1e-3
_GOAL_CANDIDATES = 32  # goal-based: the most delayed robots searched for one whose goal is passed late


class Neighbourhoods:
    """The refinement's neighbourhoods (random, agent-, intersection- and goal-based) and ALNS's choice among
    them, for :class:`planner.lns.search.LNSSearch` (which owns the state named below)."""

    p: PrioritizedPlanner
    store: _Store
    rng: np.random.Generator
    allowed: npt.NDArray[np.bool_]
    k: int
    n: int
    _visits: tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]] | None
    _tabu: list[int]
    _goal_tabu: list[int]
    _owner: npt.NDArray[np.int64] | None
    _last_pass: npt.NDArray[np.int64] | None
    _intersections: npt.NDArray[np.int64] | None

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

    def _cells(self, i: int) -> npt.NDArray[np.int64]:
        o, K = int(self.store.toff[i]), int(self.store.tK[i])
        return self.store.cells[o : o + K + 1]
