"""The schedule search: A* (and weighted A*) over the coordination diagram, anytime.

The search runs over lazily generated nodes (:mod:`planner._coordination_core`) with an admissible,
consistent heuristic (straight line or collision-free relaxation for d, plus exact pairwise idle bounds).
:func:`search_schedule` is anytime: a weighted A* finds a schedule in milliseconds, then the optimal A*,
bounded by it, improves it to the optimum or proves it optimal; a deadline that cuts the proof short leaves
the best schedule with a proven lower bound.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _coordination_core as core
from ..base import Cancelled
from ..collision import PairRegion
from ..result import Status
from .problem import CoordinationProblem

__all__ = ["ANYTIME_RUNS", "CoordinationSearch", "ScheduleResult", "search_schedule", "warm_up"]


@dataclass(frozen=True, eq=False)
class ScheduleResult:
    """One search's answer.

    Attributes:
        owner: the robot index whose yield penalty the search used (-1: none).
        status: solved, infeasible (the diagram holds no schedule) or timeout (deadline or node limit).
        schedule: ``(T + 1, N)`` int64 lattice coordinates per time step (row t at t·Δt); ``(0, N)`` unless
            solved.
        cost: the schedule's f_vp total (inf unless solved).
        lower_bound: a proven lower bound of the optimal cost (equal to ``cost`` when ``optimal``).
        optimal: whether ``cost`` is proven optimal.
        expanded: nodes expanded.  generated: nodes created.  memory_bytes: the largest search's arrays.
        time_s: wall time.  reason: why not solved (None when solved).
    """

    owner: int
    status: Status
    schedule: npt.NDArray[np.int64]
    cost: float
    lower_bound: float
    optimal: bool
    expanded: int
    generated: int
    memory_bytes: int
    time_s: float
    reason: str | None = None


class CoordinationSearch:
    """One A* (or weighted A*) run over the diagram: explicit, resumable state whose arrays grow by
    doubling up to ``max_nodes``.

    Args:
        problem: the diagram.
        owner: robot index whose halting costs the yield penalty β3 (-1: nobody).
        max_nodes: node limit.
        weight: heuristic weight w of the queue key g + w·h (1: optimal A*; the first schedule found then
            costs at most w times the optimum).
        bound: only schedules cheaper than this are searched for (nodes with g + h ≥ bound are pruned); an
            incumbent's cost, so that an exhausted search proves the incumbent optimal.
    """

    _INITIAL_CAP = 1 << 14

    def __init__(
        self,
        problem: CoordinationProblem,
        owner: int,
        *,
        max_nodes: int = 10_000_000,
        weight: float = 1.0,
        bound: float = math.inf,
    ) -> None:
        self.problem = problem
        self.owner = int(owner)
        self.weight = float(weight)
        self.bound = min(float(bound), problem.weights.rho)
        lat = problem.lattice
        n = lat.n_robots
        self.max_nodes = max(int(max_nodes), (1 << n) + 1)
        self._goal_k = lat.steps.copy()
        self._lengths = lat.lengths
        short_last = [
            a.size > 1 and a[-1] - a[-2] < (1 - 1e-6) * li for a, li in zip(lat.arcs, lat.step_length, strict=True)
        ]
        self._n_full = self._goal_k - np.array(short_last, dtype=np.int64)  # steps of full length ℓ_i
        self._ell2 = lat.step_length**2
        self._arc = np.empty((n, int(lat.steps.max()) + 2))
        for r, a in enumerate(lat.arcs):
            self._arc[r, : a.size] = a
            self._arc[r, a.size :] = a[-1]
        self._pairs(problem.pair_costs(self.owner))
        self._w_idle = problem.idle_weights(self.owner)
        self._stats = np.zeros(core.N_STATS, dtype=np.int64)
        self._heap_size = np.zeros(1, dtype=np.int64)
        self._alloc(min(self._INITIAL_CAP, self.max_nodes))
        self._queued = core.push_start(*self._problem_args(), *self._state())
        self.start_bound = float(self._heap_h[0]) if self._queued else math.inf  # h(origin): a lower bound

    def _pairs(self, tables: list[tuple[PairRegion, npt.NDArray[np.float64]]]) -> None:
        self._pair_i = np.array([r.i for r, _ in tables], dtype=np.int64)
        self._pair_j = np.array([r.j for r, _ in tables], dtype=np.int64)
        self._pair_shapes = np.array([c.shape for _, c in tables], dtype=np.int64).reshape(-1, 2)
        sizes = np.array([c.size for _, c in tables], dtype=np.int64)
        self._pair_offsets = (np.cumsum(sizes) - sizes).astype(np.int64)
        self._pair_costs = np.concatenate([c.ravel() for _, c in tables]) if tables else np.zeros(0)
        # Disjoint pairs whose bounds add up: greedily the pairs needing the most idle from the start.
        order = sorted(range(len(tables)), key=lambda p: -tables[p][1][0, 0])
        used: set[int] = set()
        match = []
        for p in order:
            r = tables[p][0]
            if r.i not in used and r.j not in used and tables[p][1][0, 0] > 0:
                match.append(p)
                used.update((r.i, r.j))
        self._match = np.array(match, dtype=np.int64)

    def _alloc(self, cap: int) -> None:
        n = self.problem.n_robots
        small = int(self._goal_k.max(initial=0)) < np.iinfo(np.int16).max  # halves the node store's footprint
        self._coords = np.empty((cap, n), dtype=np.int16 if small else np.int32)
        self._g = np.empty(cap)
        self._parent = np.empty(cap, dtype=np.int32)
        self._pos = np.full(cap, -1, dtype=np.int32)
        # the open list: an indexed binary heap of nodes keyed (g + w·h, h)
        self._heap_f = np.empty(cap)
        self._heap_h = np.empty(cap)
        self._heap_nodes = np.empty(cap, dtype=np.int32)
        self._table = np.full(1 << max(4, (2 * cap - 1).bit_length()), -1, dtype=np.int32)

    def _grow(self) -> bool:
        cap = self._g.size
        if cap >= self.max_nodes:
            return False
        old = (self._coords, self._g, self._parent, self._pos, self._heap_f, self._heap_h, self._heap_nodes)
        self._alloc(min(2 * cap, self.max_nodes))
        new = (self._coords, self._g, self._parent, self._pos, self._heap_f, self._heap_h, self._heap_nodes)
        for dst, src in zip(new, old, strict=True):
            dst[:cap] = src
        core.rebuild_table(self._table, self._coords, int(self._stats[core.N_NODES]))
        return True

    def _problem_args(self) -> tuple:
        w = self.problem.weights
        return (self._goal_k, self._arc, self._lengths, self._n_full, self._ell2, self._pair_i, self._pair_j,
                self._pair_costs, self._pair_offsets, self._pair_shapes, self._match, float(w.beta[0]), self._w_idle,
                self.bound, self.weight)  # fmt: skip

    def _state(self) -> tuple:
        return (self._coords, self._g, self._parent, self._pos, self._heap_f, self._heap_h, self._heap_nodes,
                self._heap_size, self._table, self._stats)  # fmt: skip

    @property
    def expanded(self) -> int:
        return int(self._stats[core.EXPANDED])

    @property
    def generated(self) -> int:
        return int(self._stats[core.N_NODES])

    @property
    def memory_bytes(self) -> int:
        return int(sum(a.nbytes for a in (*self._state(), self._pair_costs, self._arc)))

    @property
    def progress(self) -> float:
        """The deepest expanded node's Σk over Σ K_i."""
        total = int(self._goal_k.sum())
        return 1.0 if total == 0 else float(self._stats[core.DEPTH]) / total

    def _open_bound(self) -> float:
        """A lower bound of the optimal cost from the open list (optimal A* expands in f order)."""
        if self.weight == 1.0 and self._heap_size[0] > 0:
            return float(self._heap_f[0])
        return self.start_bound

    def run(
        self,
        *,
        deadline: float = math.inf,
        should_stop: Callable[[], bool] | None = None,
        progress: Callable[[float], None] | None = None,
        slice_s: float = 0.05,
    ) -> ScheduleResult:
        """Search until a schedule is found, the diagram is exhausted (below ``bound``), ``deadline``
        (``time.monotonic()``) passes or the node limit is hit. ``should_stop()`` True raises
        :class:`~planner.base.Cancelled`."""
        t0 = time.perf_counter()
        budget = max(4, 150_000 >> self.problem.n_robots)  # ~2^N successors an expansion: a first slice of ~50 ms
        code = core.CONTINUE if self._queued else core.EXHAUSTED
        while code in (core.CONTINUE, core.GROW):
            if time.monotonic() >= deadline:
                return self._result(Status.TIMEOUT, t0, f"time limit reached after {self.expanded} expansions")
            if should_stop is not None and should_stop():
                raise Cancelled("planning was cancelled")
            ts = time.perf_counter()
            code = core.astar_run(*self._problem_args(), *self._state(), budget)
            if code == core.GROW and not self._grow():
                return self._result(Status.TIMEOUT, t0, f"node limit of {self.max_nodes} nodes reached")
            if code == core.CONTINUE:  # aim each compiled slice at slice_s seconds
                took = max(time.perf_counter() - ts, 1e-6)
                budget = int(min(max(budget * slice_s / took, 100), 50 * budget))
            if progress is not None:
                progress(self.progress)
        if code == core.EXHAUSTED:
            return self._result(Status.INFEASIBLE, t0, "the coordination diagram holds no cheaper schedule")
        goal = int(self._stats[core.GOAL])
        schedule = core.extract_schedule(self._coords, self._parent, goal)
        return self._result(Status.SOLVED, t0, None, schedule, float(self._g[goal]))

    def _result(self, status: Status, t0: float, reason: str | None, schedule=None, cost=math.inf) -> ScheduleResult:
        n = self.problem.n_robots
        solved = status is Status.SOLVED
        return ScheduleResult(
            owner=self.owner,
            status=status,
            schedule=schedule if solved else np.zeros((0, n), dtype=np.int64),
            cost=cost,
            lower_bound=cost if solved and self.weight == 1.0 else self._open_bound(),
            optimal=solved and self.weight == 1.0,
            expanded=self.expanded,
            generated=self.generated,
            memory_bytes=self.memory_bytes,
            time_s=time.perf_counter() - t0,
            reason=reason,
        )


#: The anytime search's runs: (heuristic weight, share of the remaining time). A greedy weighted run finds
#: a schedule fast; the optimal A*, bounded by it, improves it to the optimum or proves it optimal.
#: (Intermediate weights were measured not to pay: when they find nothing cheaper they cost as much as
#: the proof.)
ANYTIME_RUNS: tuple[tuple[float, float], ...] = ((5.0, 1.0), (1.0, 1.0))


def search_schedule(
    problem: CoordinationProblem,
    owner: int = -1,
    *,
    deadline: float = math.inf,
    max_nodes: int = 10_000_000,
    runs: Sequence[tuple[float, float]] = ANYTIME_RUNS,
    should_stop: Callable[[], bool] | None = None,
    progress: Callable[[float], None] | None = None,
) -> ScheduleResult:
    """The f_vp-optimal schedule with ``owner``'s yield penalty (one candidate), anytime.

    Runs :class:`CoordinationSearch` for each ``(weight, time share)`` of ``runs`` (the last weight should
    be 1), each looking only for schedules cheaper than the best so far and stopping at the first one.
    The optimal run returns the optimum, or proves the incumbent optimal by exhausting every cheaper node.
    When the deadline cuts it short, the best schedule found is returned with ``optimal`` False and a
    proven ``lower_bound``.
    """
    t0 = time.perf_counter()
    best: ScheduleResult | None = None
    lower, expanded, generated, memory = 0.0, 0, 0, 0
    last: ScheduleResult | None = None
    for w, share in runs:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        bound = best.cost if best else math.inf
        search = CoordinationSearch(problem, owner, max_nodes=max_nodes, weight=w, bound=bound)
        run_deadline = min(deadline, time.monotonic() + share * left)
        last = search.run(deadline=run_deadline, should_stop=should_stop, progress=progress)
        expanded, generated = expanded + last.expanded, generated + last.generated
        memory = max(memory, last.memory_bytes)
        lower = max(lower, last.lower_bound)
        if last.status is Status.SOLVED:
            best = last
            if last.optimal:
                break
        elif last.status is Status.INFEASIBLE:
            if best is None:  # nothing reachable at all (every weight searches the whole reachable diagram)
                break
            if w == 1.0:  # the optimal A* exhausted every node cheaper than the incumbent: it is optimal
                lower = best.cost
                break
        elif w == 1.0:
            break
    took = time.perf_counter() - t0
    n = problem.n_robots
    if best is None:
        if last is not None and last.status is Status.INFEASIBLE:
            status, reason = (
                Status.INFEASIBLE,
                (
                    f"no schedule exists on the fixed paths: the coordination diagram has no collision-free "
                    f"monotone path to the goal ({generated} nodes searched)"
                ),
            )
        else:
            status = Status.TIMEOUT
            reason = last.reason if last is not None else "time limit reached before the search could start"
        empty = np.zeros((0, n), dtype=np.int64)
        return ScheduleResult(owner, status, empty, math.inf, lower, False, expanded, generated, memory, took, reason)
    optimal = lower >= best.cost * (1 - 1e-12)
    return ScheduleResult(
        owner, Status.SOLVED, best.schedule, best.cost, min(lower, best.cost), optimal, expanded, generated,
        memory, took,
    )  # fmt: skip


def warm_up() -> None:
    """Compile (or load) the kernel a large search needs only when its node store grows
    (:meth:`CoordinationSearch._grow`), for both node-coordinate types: tiny searches never reach it."""
    for dtype in (np.int16, np.int32):
        core.rebuild_table(np.full(16, -1, dtype=np.int32), np.zeros((4, 2), dtype=dtype), 1)
