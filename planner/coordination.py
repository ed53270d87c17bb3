"""Method ``coordination``: velocity planning in the coordination diagram with distributed selection
(Guo & Parker, "A distributed and optimal motion planning approach for multiple mobile robots", ICRA 2002).

Every robot keeps its D* Lite path (:func:`planner.paths.plan_paths`); the planner only decides, time step
by time step, which robots move at their fixed speed and which halt. The coordination diagram is the
lattice Π_i {0..K_i} of :class:`~planner.collision.Lattice`; its obstacles are the pairwise collision
regions of :class:`~planner.collision.CollisionRegions`, whose threshold makes every lattice step safe in
continuous time. A schedule is a monotone lattice path from the origin to (K_1..K_N) minimising

    f_vp = β1·d + β2·t_idle + β3·p    per step,

d the step's N-dimensional Euclidean length (m), t_idle the halted robots not yet at their goal × Δt, p the
time the search's owner halts while another robot moves (its yield penalty); collision regions (ρ) are
impassable. The search is A* over lazily generated nodes (:mod:`planner._coordination_core`) with an
admissible, consistent heuristic (straight line or collision-free relaxation for d, plus exact pairwise
idle bounds). It is anytime (:func:`search_schedule`): a weighted A* finds a schedule in milliseconds,
then the optimal A*, bounded by it, improves it to the optimum or proves it optimal; a deadline that
cuts the proof short leaves the best schedule with a proven lower bound.

Distributed selection: robot i computes the candidate with its own yield penalty; the candidates run
through an :class:`~planner.executor.Executor` (in-process, or local worker processes when the work pays
for their start-up), each "broadcasts" its schedule and Γ = γ1·max T_i + γ2·Σ I_i, and the lowest Γ is
assigned to all (ties: the lowest robot index).

Deadlock: a pair whose 2-D diagram admits no monotone path from (0, 0) to (K_i, K_j) (e.g. two robots
swapping the ends of a corridor) proves that no schedule exists; that test runs first and names the pair.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import sparse

from . import _coordination_core as core
from .base import Cancelled, SolveContext
from .collision import CollisionRegions, Lattice, PairRegion
from .errors import NoPathError
from .executor import DefaultExecutor, ProcessExecutor, SerialExecutor, default_workers
from .paths import RobotPath, plan_paths
from .result import PlanResult, Status, Trajectory, compute_metrics
from .scenario import Scenario, Weights

__all__ = [
    "ANYTIME_RUNS",
    "Candidate",
    "CandidateTask",
    "CoordinationOptions",
    "CoordinationProblem",
    "CoordinationSearch",
    "ScheduleResult",
    "explicit_lattice_graph",
    "run_candidate",
    "run_candidates",
    "schedule_trajectories",
    "search_schedule",
    "select",
    "solve",
]

log = logging.getLogger(__name__)

METHOD = "coordination"
MAX_ROBOTS = 10
_GAMMA_TIE = 1e-9  # relative: candidates this close in Γ are tied (the lower robot index wins)


@dataclass(frozen=True)
class CoordinationOptions:
    """Knobs of the coordination planner (the registered method uses the defaults).

    Attributes:
        step: sampling step Δs (m) of the fastest robot; None: half the smallest radius.
        max_nodes: node limit of one candidate's search (memory ≈ 44 + 2·N bytes a node).
        workers: worker processes when the planner picks its own executor; None: the cores (≤ 8).
        process_startup_s: start-up of fresh local worker processes until their first candidate runs (spawn,
            imports, loading the numba cache): measured 2.5-3.5 s on a busy 2-core machine.
        process_reserve_s: time kept before the deadline for collecting the candidates of worker processes.
    """

    step: float | None = None
    max_nodes: int = 10_000_000
    workers: int | None = None
    process_startup_s: float = 3.0
    process_reserve_s: float = 0.3


# ---------------------------------------------------------------------------------------------- problem
@dataclass(frozen=True, eq=False)
class CoordinationProblem:
    """The precomputed coordination diagram: lattice, collision regions and the f_vp weights.

    Build it with :meth:`from_scenario`; it is picklable (the candidates' worker processes receive it).
    """

    lattice: Lattice
    regions: CollisionRegions
    weights: Weights

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, paths: Sequence[RobotPath] | None = None, *, step: float | None = None
    ) -> CoordinationProblem:
        """Regions of ``paths`` (default: ``plan_paths(scenario)``, which may raise NoPathError)."""
        paths = plan_paths(scenario) if paths is None else paths
        regions = CollisionRegions.from_scenario(scenario, paths, step=step)
        return cls(regions.lattice, regions, scenario.weights)

    @property
    def n_robots(self) -> int:
        return self.lattice.n_robots

    def idle_weights(self, owner: int) -> npt.NDArray[np.float64]:
        """``(N,)`` cost of one halted step of each robot short of its goal: (β2 + β3·[owner])·Δt."""
        _, b2, b3 = self.weights.beta
        w = np.full(self.n_robots, b2 * self.lattice.dt)
        if 0 <= owner < self.n_robots:
            w[owner] += b3 * self.lattice.dt
        return w

    def pair_costs(self, owner: int) -> list[tuple[PairRegion, npt.NDArray[np.float64]]]:
        """Every non-empty region with its exact 2-D idle cost-to-go table (see
        :func:`planner._coordination_core.pair_cost_to_go`) under ``owner``'s weights."""
        w = self.idle_weights(owner)
        k = self.lattice.steps
        out = []
        for r in self.regions.nonempty():
            c = core.pair_cost_to_go(
                int(k[r.i]), int(k[r.j]), int(r.lo[0]), int(r.lo[1]), r.mask, float(w[r.i]), float(w[r.j])
            )
            out.append((r, c))
        return out

    def step_cost(self, k: Sequence[int], moving: Sequence[bool], owner: int) -> float:
        """f_vp of one step from lattice point ``k`` with the robots ``moving`` (not the hot loop: for
        tests and baselines)."""
        b1 = self.weights.beta[0]
        w = self.idle_weights(owner)
        d2, idle = 0.0, 0.0
        for r, (kr, m) in enumerate(zip(k, moving, strict=True)):
            if kr >= self.lattice.steps[r]:
                continue
            if m:
                d2 += float(self.lattice.arcs[r][kr + 1] - self.lattice.arcs[r][kr]) ** 2
            else:
                idle += float(w[r])
        return b1 * math.sqrt(d2) + idle

    def deadlock(self) -> str | None:
        """A reason naming the pair and the place when some pair's 2-D diagram has no monotone path from
        (0, 0) to (K_i, K_j), which proves that no schedule exists; None otherwise."""
        for r, c in self.pair_costs(-1):
            if math.isinf(c[0, 0]):
                return _deadlock_reason(self, r)
        return None

    def base_diagnostics(self) -> dict[str, Any]:
        """The problem's part of ``diagnostics["coordination"]`` (everything but the schedule)."""
        lat, ids = self.lattice, self.lattice.robot_ids
        return {
            "robots": list(ids),
            "dt": lat.dt,
            "step_length": {rid: float(lat.step_length[i]) for i, rid in enumerate(ids)},
            "steps": {rid: int(lat.steps[i]) for i, rid in enumerate(ids)},
            "paths": {rid: lat.paths[i].tolist() for i, rid in enumerate(ids)},
            "regions": self.regions.to_diagnostics(),
            "conflict_intervals": {
                rid: [list(iv) for iv in self.regions.conflict_intervals(i)] for i, rid in enumerate(ids)
            },
        }


def _deadlock_reason(problem: CoordinationProblem, r: PairRegion) -> str:
    lat = problem.lattice
    a, b = lat.robot_ids[r.i], lat.robot_ids[r.j]
    ki, kj = int(lat.steps[r.i]), int(lat.steps[r.j])
    p_i, p_j = lat.points[r.i], lat.points[r.j]
    need = f"{r.threshold:.3g} m (radii + max(safety margin, step))"
    if r.contains(0, 0):
        d = float(np.hypot(*(p_i[0] - p_j[0])))
        return f"robots {a!r} and {b!r} start {d:.3g} m apart; the coordination diagram needs {need}"
    if r.contains(ki, kj):
        d = float(np.hypot(*(p_i[-1] - p_j[-1])))
        return f"robots {a!r} and {b!r} have goals {d:.3g} m apart; the coordination diagram needs {need}"
    wa, wb = _blocking_cells(r, ki, kj)
    where = 0.5 * (p_i[wa] + p_j[wb]).mean(axis=0)
    si, sj = lat.arcs[r.i][wa], lat.arcs[r.j][wb]
    rest = []
    if np.any(wb == kj):
        rest.append(f"{b!r} rests at its goal there")
    if np.any(wa == ki):
        rest.append(f"{a!r} rests at its goal there")
    tail = f"; {' and '.join(rest)}" if rest else ""
    return (
        f"deadlock: robots {a!r} and {b!r} cannot pass each other on their fixed paths near "
        f"({where[0]:.2f}, {where[1]:.2f}) ({a!r} at {si.min():.2f}-{si.max():.2f} m of its path, {b!r} at "
        f"{sj.min():.2f}-{sj.max():.2f} m): every order of passing collides{tail}"
    )


def _blocking_cells(r: PairRegion, ki: int, kj: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """The region cells next to the part of the pair's diagram reachable from (0, 0): the wall that
    cuts the origin off from the goal."""
    ca, cb = np.nonzero(core.forward_reach(int(r.lo[0]), int(r.lo[1]), r.mask))
    a = np.concatenate([ca + 1, ca, ca + 1])
    b = np.concatenate([cb, cb + 1, cb + 1])
    h, w = r.mask.shape
    ra, rb = a - r.lo[0], b - r.lo[1]
    ok = (a <= ki) & (b <= kj) & (ra >= 0) & (ra < h) & (rb >= 0) & (rb < w)
    ok[ok] = r.mask[ra[ok], rb[ok]]
    cells = np.unique(np.stack([a[ok], b[ok]], axis=1), axis=0)
    return cells[:, 0], cells[:, 1]


# ---------------------------------------------------------------------------------------------- search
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
        self._k = lat.steps.copy()
        self._lengths = lat.lengths
        short_last = [
            a.size > 1 and a[-1] - a[-2] < (1 - 1e-6) * li for a, li in zip(lat.arcs, lat.step_length, strict=True)
        ]
        self._n_full = self._k - np.array(short_last, dtype=np.int64)  # steps of full length ℓ_i
        self._ell2 = lat.step_length**2
        self._arc = np.empty((n, int(lat.steps.max()) + 2))
        for r, a in enumerate(lat.arcs):
            self._arc[r, : a.size] = a
            self._arc[r, a.size :] = a[-1]
        self._pairs(problem.pair_costs(self.owner))
        self._w_idle = problem.idle_weights(self.owner)
        self._stats = np.zeros(core.N_STATS, dtype=np.int64)
        self._hsize = np.zeros(1, dtype=np.int64)
        self._alloc(min(self._INITIAL_CAP, self.max_nodes))
        self._queued = core.push_start(*self._problem_args(), *self._state())
        self.start_bound = float(self._hk2[0]) if self._queued else math.inf  # h(origin): a lower bound

    def _pairs(self, tables: list[tuple[PairRegion, npt.NDArray[np.float64]]]) -> None:
        self._pi = np.array([r.i for r, _ in tables], dtype=np.int64)
        self._pj = np.array([r.j for r, _ in tables], dtype=np.int64)
        self._pshape = np.array([c.shape for _, c in tables], dtype=np.int64).reshape(-1, 2)
        sizes = np.array([c.size for _, c in tables], dtype=np.int64)
        self._poff = (np.cumsum(sizes) - sizes).astype(np.int64)
        self._pc = np.concatenate([c.ravel() for _, c in tables]) if tables else np.zeros(0)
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
        small = int(self._k.max(initial=0)) < np.iinfo(np.int16).max  # halves the node store's cache footprint
        self._coords = np.empty((cap, n), dtype=np.int16 if small else np.int32)
        self._g = np.empty(cap)
        self._parent = np.empty(cap, dtype=np.int32)
        self._pos = np.full(cap, -1, dtype=np.int32)
        self._hk1 = np.empty(cap)
        self._hk2 = np.empty(cap)
        self._hs = np.empty(cap, dtype=np.int32)
        self._table = np.full(1 << max(4, (2 * cap - 1).bit_length()), -1, dtype=np.int32)

    def _grow(self) -> bool:
        cap = self._g.size
        if cap >= self.max_nodes:
            return False
        old = (self._coords, self._g, self._parent, self._pos, self._hk1, self._hk2, self._hs)
        self._alloc(min(2 * cap, self.max_nodes))
        new = (self._coords, self._g, self._parent, self._pos, self._hk1, self._hk2, self._hs)
        for dst, src in zip(new, old, strict=True):
            dst[:cap] = src
        core.rebuild_table(self._table, self._coords, int(self._stats[core.N_NODES]))
        return True

    def _problem_args(self) -> tuple:
        w = self.problem.weights
        return (self._k, self._arc, self._lengths, self._n_full, self._ell2, self._pi, self._pj, self._pc,
                self._poff, self._pshape, self._match, float(w.beta[0]), self._w_idle, self.bound,
                self.weight)  # fmt: skip

    def _state(self) -> tuple:
        return (self._coords, self._g, self._parent, self._pos, self._hk1, self._hk2, self._hs, self._hsize,
                self._table, self._stats)  # fmt: skip

    @property
    def expanded(self) -> int:
        return int(self._stats[core.EXPANDED])

    @property
    def generated(self) -> int:
        return int(self._stats[core.N_NODES])

    @property
    def memory_bytes(self) -> int:
        return int(sum(a.nbytes for a in (*self._state(), self._pc, self._arc)))

    @property
    def progress(self) -> float:
        """The deepest expanded node's Σk over Σ K_i."""
        total = int(self._k.sum())
        return 1.0 if total == 0 else float(self._stats[core.DEPTH]) / total

    def _open_bound(self) -> float:
        """A lower bound of the optimal cost from the open list (optimal A* expands in f order)."""
        if self.weight == 1.0 and self._hsize[0] > 0:
            return float(self._hk1[0])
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


# ---------------------------------------------------------------------------------------------- output
def schedule_trajectories(problem: CoordinationProblem, schedule: npt.ArrayLike) -> list[Trajectory]:
    """Timed trajectories of a schedule (``(T + 1, N)`` lattice coordinates, row t at t·Δt).

    Each robot follows its path polyline exactly at its speed or halts: samples at every start and stop
    and at every path vertex crossed while moving (a chord between lattice points could cut a corner).
    """
    sched = np.asarray(schedule, dtype=np.int64)
    lat = problem.lattice
    out = []
    for i, rid in enumerate(lat.robot_ids):
        t, s = _robot_profile(lat, i, sched[:, i])
        pts = np.stack([np.interp(s, lat.path_arcs[i], lat.paths[i][:, 0]),
                        np.interp(s, lat.path_arcs[i], lat.paths[i][:, 1])], axis=1)  # fmt: skip
        out.append(Trajectory(rid, float(lat.radii[i]), float(lat.speeds[i]), np.column_stack([t, pts])))
    return out


def _robot_profile(lat: Lattice, i: int, ks: npt.NDArray[np.int64]) -> tuple[np.ndarray, np.ndarray]:
    """``(times, arc lengths)`` of robot i's samples for its lattice coordinates per time step."""
    arc, v, dt, vertices = lat.arcs[i], float(lat.speeds[i]), lat.dt, lat.path_arcs[i]
    edges = np.diff(np.concatenate([[0], (np.diff(ks) > 0).astype(np.int8), [0]]))
    times, arcs = [np.zeros(1)], [np.zeros(1)]
    for t0, t1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        sa, sb = float(arc[ks[t0]]), float(arc[ks[t1]])
        ta = t0 * dt
        if ta > times[-1][-1]:
            times.append(np.array([ta]))
            arcs.append(np.array([sa]))
        inner = vertices[(vertices > sa + 1e-9) & (vertices < sb - 1e-9)]
        run = np.concatenate([inner, [sb]])
        times.append(ta + (run - sa) / v)
        arcs.append(run)
    return np.concatenate(times), np.concatenate(arcs)


# ---------------------------------------------------------------------------------------------- baseline
def explicit_lattice_graph(problem: CoordinationProblem, owner: int = -1) -> tuple[sparse.csr_matrix, int, int]:
    """The whole diagram as a ``scipy.sparse`` graph with the search's exact f_vp edge costs:
    ``(graph, start node, goal node)``, nodes numbered by ``np.ravel_multi_index`` over ``K + 1``.
    Region nodes have no edges. For baselines and tests only: it allocates the full lattice."""
    lat = problem.lattice
    k_goal = lat.steps
    shape = tuple(int(k) + 1 for k in k_goal)
    n = lat.n_robots
    free = np.ones(shape, dtype=bool)
    for r in problem.regions.nonempty():
        idx: list[slice] = [slice(None)] * n
        idx[r.i] = slice(int(r.lo[0]), int(r.hi[0]))
        idx[r.j] = slice(int(r.lo[1]), int(r.hi[1]))
        view = [1] * n
        view[r.i], view[r.j] = r.mask.shape
        free[tuple(idx)] &= ~r.mask.reshape(view)
    flat_free = free.ravel()
    coords = np.indices(shape).reshape(n, -1)
    active = coords < k_goal[:, None]
    steps = [np.diff(a) for a in lat.arcs]
    w = problem.idle_weights(owner)
    b1 = problem.weights.beta[0]
    src_all, dst_all, cost_all = [], [], []
    for action in range(1, 1 << n):
        mv = np.array([(action >> r) & 1 for r in range(n)], dtype=bool)
        ok = flat_free & np.all(active[mv], axis=0)
        src = np.flatnonzero(ok)
        kk = coords[:, src]
        dst = np.ravel_multi_index(tuple(kk + mv[:, None]), shape)
        keep = flat_free[dst]
        src, dst, kk = src[keep], dst[keep], kk[:, keep]
        d2 = sum(steps[r][kk[r]] ** 2 for r in range(n) if mv[r])
        idle = sum(w[r] * active[r, src] for r in range(n) if not mv[r])
        src_all.append(src)
        dst_all.append(dst)
        cost_all.append(b1 * np.sqrt(d2) + idle)
    size = int(np.prod(shape))
    graph = sparse.csr_matrix(
        (np.concatenate(cost_all), (np.concatenate(src_all), np.concatenate(dst_all))), shape=(size, size)
    )
    return graph, 0, size - 1


# ---------------------------------------------------------------------------------------------- selection
@dataclass(frozen=True, eq=False)
class Candidate:
    """One robot's broadcast: its search result, and Γ and the trajectories when solved."""

    result: ScheduleResult
    performance_index: float | None = None
    trajectories: tuple[Trajectory, ...] = ()

    def to_diagnostics(self, robot_ids: Sequence[str]) -> dict[str, Any]:
        r = self.result
        solved = r.status is Status.SOLVED
        return {
            "owner": robot_ids[r.owner] if r.owner >= 0 else None,
            "status": r.status.value,
            "performance_index": self.performance_index,
            "expanded": r.expanded,
            "generated": r.generated,
            "memory_bytes": r.memory_bytes,
            "time_s": r.time_s,
            "cost": r.cost if solved else None,
            "lower_bound": r.lower_bound,
            "optimal": r.optimal,
            "reason": r.reason,
        }


@dataclass(frozen=True)
class CandidateTask:
    """Picklable work item: robot ``owner``'s candidate, within ``time_cap_s`` of its start and before
    ``deadline`` (``time.monotonic()``, one clock for all local processes). ``should_stop`` only for
    in-process runs."""

    problem: CoordinationProblem
    owner: int
    deadline: float
    time_cap_s: float = math.inf
    max_nodes: int = 10_000_000
    should_stop: Callable[[], bool] | None = field(default=None, compare=False)
    progress: Callable[[float], None] | None = field(default=None, compare=False)


def run_candidate(task: CandidateTask) -> Candidate:
    """Search one candidate and evaluate its Γ (module-level: runs in worker processes)."""
    deadline = min(task.deadline, time.monotonic() + task.time_cap_s)
    res = search_schedule(
        task.problem, task.owner, deadline=deadline, max_nodes=task.max_nodes, should_stop=task.should_stop,
        progress=task.progress,
    )  # fmt: skip
    if res.status is not Status.SOLVED:
        return Candidate(res)
    trajs = tuple(schedule_trajectories(task.problem, res.schedule))
    return Candidate(res, compute_metrics(trajs, task.problem.weights).performance_index, trajs)


def select(candidates: Sequence[Candidate]) -> Candidate | None:
    """The solved candidate of lowest Γ; ties (within 1e-9 relative) go to the lowest robot index."""
    solved = [c for c in candidates if c.performance_index is not None]
    if not solved:
        return None
    best = min(c.performance_index for c in solved)
    tol = _GAMMA_TIE * max(1.0, abs(best))
    return min((c for c in solved if c.performance_index <= best + tol), key=lambda c: c.result.owner)


def run_candidates(
    problem: CoordinationProblem, ctx: SolveContext, opts: CoordinationOptions
) -> tuple[list[Candidate], str]:
    """Every robot's candidate, in robot order, and a note of where they ran.

    A caller's executor runs them all, each with a fair share of the time. With the default executor,
    robot 0's candidate runs in-process first and measures the work: the others follow in fresh local
    worker processes only when that pays for their start-up (:func:`_processes_pay`), else in-process.
    Without a yield penalty (β3 = 0) all candidates are the same search, which then runs once.
    """
    n = problem.n_robots
    identical = n == 1 or problem.weights.beta[2] == 0
    owners = [0] if identical else list(range(n))

    def task(owner: int, cap: float, in_process: bool) -> CandidateTask:
        def prog(f: float, done: int = owners.index(owner)) -> None:
            ctx.report((done + f) / len(owners))

        # Leave time to collect the results (worker processes also take a moment to shut down).
        deadline = ctx.deadline - (0.05 if in_process else opts.process_reserve_s)
        return CandidateTask(problem, owner, deadline, cap, opts.max_nodes,
                             ctx.should_stop if in_process else None, prog if in_process else None)  # fmt: skip

    if isinstance(ctx.executor, DefaultExecutor):
        found, where = _run_default(owners, task, ctx, opts)
    else:
        ex = ctx.executor
        cap = ctx.time_left() * min(1.0, ex.workers / len(owners))
        found = list(ex.map(run_candidate, [task(o, cap, isinstance(ex, SerialExecutor)) for o in owners]))
        where = type(ex).__name__
    if identical and n > 1:
        found = [Candidate(replace(found[0].result, owner=o), found[0].performance_index, found[0].trajectories)
                 for o in range(n)]  # fmt: skip
        where += " (one search: without a yield penalty every candidate is the same)"
    for c in found:
        r = c.result
        log.debug("candidate %d: %s, cost %.6g (>= %.6g), Γ %s, %d expanded, %.3f s, %s", r.owner, r.status.value,
                  r.cost, r.lower_bound, c.performance_index, r.expanded, r.time_s, where)  # fmt: skip
    return found, where


def _run_default(owners: list[int], task, ctx: SolveContext, opts: CoordinationOptions) -> tuple[list, str]:
    workers = max(1, min(len(owners) - 1, opts.workers or default_workers()))
    rounds = 1 + -(-(len(owners) - 1) // workers)  # the probe alone, then the others `workers` at a time
    first = run_candidate(task(owners[0], ctx.time_left() / rounds, True))
    rest = owners[1:]
    if not rest:
        return [first], "in-process"
    if workers > 1 and _processes_pay(first.result.time_s, len(rest), workers, ctx.time_left(), opts):
        cap = (ctx.time_left() - opts.process_startup_s - opts.process_reserve_s) / -(-len(rest) // workers)
        ex = ProcessExecutor(workers)
        try:
            others = ex.map(run_candidate, [task(o, cap, False) for o in rest])
        finally:
            ex.close(wait=False)  # the answer need not wait for the idle workers to exit
        return [first, *others], f"in-process + {workers} worker processes"
    others = []
    for k, o in enumerate(rest):
        others.append(run_candidate(task(o, ctx.time_left() / (len(rest) - k), True)))
    return [first, *others], "in-process"


def _processes_pay(per_candidate: float, n: int, workers: int, time_left: float, opts: CoordinationOptions) -> bool:
    """Whether ``n`` candidates of ~``per_candidate`` seconds each end sooner (or, when time is short, get
    more time each) in fresh worker processes than in-process."""
    overhead = opts.process_startup_s + opts.process_reserve_s
    rounds = -(-n // workers)
    if per_candidate * n <= time_left:  # in-process finishes them all
        return overhead + rounds * per_candidate < n * per_candidate
    return (time_left - overhead) / rounds > time_left / n


# ---------------------------------------------------------------------------------------------- planner
def solve(
    scenario: Scenario,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    options: CoordinationOptions | None = None,
) -> PlanResult:
    """Plan ``scenario`` by coordination-diagram velocity planning with distributed selection.

    Deterministic: ``seed`` is accepted for the common signature and not used.
    """
    ctx = context if context is not None else SolveContext().start(time_limit_s)
    opts = options or CoordinationOptions()
    try:
        paths = plan_paths(scenario, given=ctx.paths)
    except NoPathError as exc:
        return PlanResult.failure(Status.INFEASIBLE, METHOD, str(exc))
    problem = CoordinationProblem.from_scenario(scenario, paths, step=opts.step)
    diag = problem.base_diagnostics()
    reason = problem.deadlock()
    if reason is not None:  # a proof for these fixed paths only: other paths may well have a plan
        empty = {"coordination": {**diag, "schedule": [], "candidates": [], "selected": None}}
        why = f"{reason} (on the fixed paths; other paths may have a plan)"
        return PlanResult.failure(Status.UNSOLVED, METHOD, why, diagnostics=empty)
    candidates, where = run_candidates(problem, ctx, opts)
    ids = problem.lattice.robot_ids
    diag["candidates"] = [c.to_diagnostics(ids) for c in candidates]
    diag["executor"] = where
    best = select(candidates)
    if best is None:
        diag.update(schedule=[], selected=None)
        first = candidates[0].result
        status = Status.TIMEOUT if any(c.result.status is Status.TIMEOUT for c in candidates) else first.status
        why = next(c.result.reason for c in candidates if c.result.status is status)
        if status is Status.INFEASIBLE:  # no schedule on the fixed paths: not a proof for the scenario
            status, why = Status.UNSOLVED, f"{why} (on the fixed paths; other paths may have a plan)"
        return PlanResult.failure(status, METHOD, f"no candidate found a schedule: {why}",
                                  diagnostics={"coordination": diag})  # fmt: skip
    diag["schedule"] = best.result.schedule.tolist()
    diag["selected"] = ids[best.result.owner]
    return PlanResult.success(scenario, METHOD, best.trajectories, diagnostics={"coordination": diag})
