"""Distributed selection (Guo & Parker 2002): every robot's candidate schedule, and the lowest Γ for all.

Robot i computes the candidate with its own yield penalty; the candidates run through an
:class:`~planner.executor.Executor` (in-process, or local worker processes when the work pays for their
start-up), each "broadcasts" its schedule and Γ = γ1·max T_i + γ2·Σ I_i, and the lowest Γ is assigned to
all (ties: the lowest robot index).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from ..base import SolveContext
from ..executor import ProcessExecutor, SerialExecutor, default_workers
from ..result import Status, Trajectory, compute_metrics
from .diagnostics import CandidateReport
from .problem import CoordinationOptions, CoordinationProblem
from .search import ScheduleResult, search_schedule
from .trajectories import schedule_trajectories

__all__ = ["Candidate", "CandidateTask", "run_candidate", "run_candidates", "select"]

log = logging.getLogger(__name__)

_GAMMA_TIE = 1e-9  # relative: candidates this close in Γ are tied (the lower robot index wins)


@dataclass(frozen=True, eq=False)
class Candidate:
    """One robot's broadcast: its search result, and Γ and the trajectories when solved."""

    result: ScheduleResult
    performance_index: float | None = None
    trajectories: tuple[Trajectory, ...] = ()

    def report(self, robot_ids: Sequence[str]) -> CandidateReport:
        """The broadcast as the diagnostics record it."""
        r = self.result
        solved = r.status is Status.SOLVED
        return CandidateReport(
            owner=robot_ids[r.owner] if r.owner >= 0 else None,
            status=r.status,
            performance_index=self.performance_index,
            expanded=r.expanded,
            generated=r.generated,
            memory_bytes=r.memory_bytes,
            time_s=r.time_s,
            cost=r.cost if solved else None,
            lower_bound=r.lower_bound,
            optimal_on_lattice=r.optimal,
            reason=r.reason,
        )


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

    A caller's executor runs them all, each with a fair share of the time. Without one (``ctx.executor`` None),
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

    if ctx.executor is None:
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


def _run_default(
    owners: list[int], task: Callable[[int, float, bool], CandidateTask], ctx: SolveContext, opts: CoordinationOptions
) -> tuple[list[Candidate], str]:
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
