"""Method ``auto``: a portfolio of the registered methods; the lowest-Γ valid plan wins.

The seed paper's rule for distributed selection, "every candidate is computed and the lowest Γ is assigned to
all", applied across methods: within the time limit ``auto`` runs every member of :data:`PORTFOLIO` that is
registered and takes the robot count (coordination keeps the D* Lite paths and only schedules; hill climbing
plans in space-time and may change the paths; the complete and the repair methods of the scale issue join by
one entry each), validates each solved plan (:func:`planner.validate.validate_plan`) and returns the one with
the lowest objective (Γ, or the sum of costs when the scenario's options ask for it; ties: portfolio order).

Members run at once, each with the whole time limit: in threads of this process when the machine has two or
more cores (the compiled kernels release the GIL), or through the context's executor when it is warm (its
workers have the planners loaded: a Dask cluster, a :func:`~planner.warmup.warm_executor`), has two
or more workers and the time limit pays for shipping the work. With one core, or a one-worker executor (e.g.
``fleetplan bench``'s one core per run), they run one after another, each with its share of the time still left
(a member that finishes early leaves its time to the next). Members share the cores, so a member that would
only repeat another's work is skipped (:attr:`Member.repeats`), and ``lacam``, the complete fallback, stops
refining once another member has a plan (:attr:`~planner.base.SolveContext.rival_solved`). The plan's
``note`` and ``diagnostics["auto"]`` (:class:`AutoDiagnostics`) list every candidate's method, status and Γ.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from .base import SolveContext
from .executor import SerialExecutor, is_warm
from .objective import Objective
from .registry import Registry
from .result import PlanResult, Status
from .scenario import Scenario
from .solver import run_method

__all__ = ["METHOD", "PORTFOLIO", "AutoCandidate", "AutoDiagnostics", "Member", "Portfolio"]

log = logging.getLogger(__name__)

METHOD = "auto"


@dataclass(frozen=True)
class Member:
    """One portfolio entry: a registered method's name, its share of the time (its weight in the split when the
    members run one after another; at most that fraction of the limit, up to all of it, when they run at once in
    threads: coordination's anytime search then leaves the cores to the others for the second half), and whether its
    ``infeasible`` is a proof for the whole problem (coordination's covers its fixed paths only, hill
    climbing's one order). ``repeats``: another member's name and a test that says why this member would only
    repeat that one's work on a scenario (or None); where it does, and that member runs, this one is skipped
    and leaves its core to the others."""

    name: str
    share: float = 1.0
    proves_infeasible: bool = False
    repeats: tuple[str, Callable[[Scenario], str | None]] | None = None


def _lns_repeats_lacam(scenario: Scenario) -> str | None:
    """lns refines lacam's first plan on the space-time lattice; on an 8-connected grid lacam plans in disc mode
    with synchronous steps of res·√2/v_min, off that lattice, and lns then only reruns lacam's own anytime
    search (:func:`planner.lns.solve`)."""
    if scenario.connectivity == 8:
        return "lacam's 8-connected disc-mode plan is off lns's lattice, so lns would rerun lacam's search"
    return None


#: The members, in the order they run (and win ties). Names that are not registered are skipped, so a new
#: method joins with one line here.
PORTFOLIO: tuple[Member, ...] = (
    Member("coordination", share=0.5),
    Member("hill-climbing"),
    Member("lacam", proves_infeasible=True),  # infeasible only when its search is exhausted in MAPF mode
    Member("lns", repeats=("lacam", _lns_repeats_lacam)),
)

#: parallel members only when every one gets at least this long (shipping a scenario and a result to a warm
#: worker costs tens of milliseconds, a cold one seconds)
PARALLEL_MIN_S = 2.0


@dataclass(frozen=True)
class AutoCandidate:
    """What one member returned: its status, objective values and time (s), and its reason if not solved."""

    method: str
    status: Status
    performance_index: float | None
    sum_of_costs: float | None
    time_s: float
    reason: str | None

    def to_json(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "status": self.status.value,
            "performance_index": self.performance_index,
            "sum_of_costs": self.sum_of_costs,
            "time_s": self.time_s,
            "reason": self.reason,
        }

    def describe(self) -> str:
        if self.status is Status.SOLVED:
            return f"{self.method} Γ {self.performance_index:.2f}"
        return f"{self.method} {self.status.value} ({self.reason})"


@dataclass(frozen=True)
class AutoDiagnostics:
    """``diagnostics["auto"]``: the member that won (``ran``; None when none solved), why, every candidate, the
    objective compared and how the members ran (``"threads"``, ``"processes"`` or ``"serial"``)."""

    ran: str | None
    why: str
    candidates: tuple[AutoCandidate, ...]
    objective: Objective
    mode: str

    def to_json(self) -> dict[str, Any]:
        return {
            "ran": self.ran,
            "why": self.why,
            "objective": self.objective.value,
            "mode": self.mode,
            "candidates": [c.to_json() for c in self.candidates],
        }


@dataclass(frozen=True)
class _MemberTask:
    """Picklable work item of a parallel run: one member on the scenario until ``deadline`` (monotonic)."""

    registry: Registry
    name: str
    scenario: Scenario
    seed: int
    deadline: float


def _run_member_task(task: _MemberTask) -> PlanResult:
    ctx = SolveContext()
    ctx.started, ctx.deadline = time.monotonic(), task.deadline
    return run_method(task.registry.get(task.name), task.scenario, seed=task.seed, context=ctx)


class Portfolio:
    """The ``auto`` planner over a registry's methods (a registered planner; see the module docstring).

    Args:
        registry: where the members are looked up, at each call (methods registered later join).
        members: the portfolio (default :data:`PORTFOLIO`).
    """

    def __init__(self, registry: Registry, members: Sequence[Member] = PORTFOLIO) -> None:
        self.registry = registry
        self.members = tuple(members)

    def eligible(self, scenario: Scenario) -> tuple[list[Member], list[str]]:
        """The members that can take ``scenario``, and why the others cannot (registered ones only)."""
        ok, skipped = [], []
        for m in self.members:
            if m.name not in self.registry or m.name == METHOD:
                continue
            limit = self.registry.get(m.name).max_robots
            if limit is not None and scenario.n_robots > limit:
                skipped.append(f"{m.name} takes at most {limit} robots, not {scenario.n_robots}")
            else:
                ok.append(m)
        names = {m.name for m in ok}
        for m in list(ok):
            why = m.repeats[1](scenario) if m.repeats is not None and m.repeats[0] in names else None
            if why is not None:
                ok.remove(m)
                skipped.append(f"{m.name} skipped: {why}")
        return ok, skipped

    def __call__(
        self, scenario: Scenario, *, time_limit_s: float, seed: int, context: SolveContext | None = None
    ) -> PlanResult:
        ctx = context or SolveContext().start(time_limit_s)
        members, skipped = self.eligible(scenario)
        if not members:
            return PlanResult.failure(Status.UNSOLVED, METHOD, "no method takes this scenario: " + "; ".join(skipped))
        objective = scenario.options.objective or Objective.GAMMA
        mode = self.mode(ctx, len(members))
        # a NoPathError (a robot has no path at all) is a proof for every method: planner.solve makes it a result
        run = {"processes": self._parallel, "threads": self._threads, "serial": self._serial}[mode]
        results = run(scenario, seed, ctx, members)
        return _combine(results, members, skipped, objective, mode)

    def mode(self, ctx: SolveContext, n_members: int) -> str:
        """``"processes"`` (the context's executor is warm, has 2+ workers, and the time pays for shipping),
        ``"serial"`` (one member, one core, or a one-worker executor: e.g. one core per benchmark run), else
        ``"threads"``."""
        ex = ctx.executor
        if n_members < 2 or (ex is not None and ex.workers < 2) or (os.cpu_count() or 1) < 2:
            return "serial"
        if ex is not None and is_warm(ex) and ctx.time_left() >= PARALLEL_MIN_S:
            return "processes"
        return "threads"

    def _serial(self, scenario: Scenario, seed: int, ctx: SolveContext, members: Sequence[Member]) -> list[PlanResult]:
        out = []
        best = _Incumbents(ctx, scenario.options.objective or Objective.GAMMA)
        for k, m in enumerate(members):
            ctx.check_cancel()
            rest = members[k:]
            share = m.share / sum(x.share for x in rest)
            lo = k / len(members)
            offer = best.offer if ctx.incumbent is not None else None
            earlier = any(r.solved for r in out)  # one after another: the earlier members are done
            sub = ctx.sub(
                share * ctx.time_left(), lo, (k + 1) / len(members), incumbent=offer,
                rival_solved=lambda done=earlier: done,
            )  # fmt: skip
            out.append(best.done(run_method(self.registry.get(m.name), scenario, seed=seed, context=sub)))
        return out

    def _threads(self, scenario: Scenario, seed: int, ctx: SolveContext, members: Sequence[Member]) -> list[PlanResult]:
        fractions = [0.0] * len(members)
        solved = [False] * len(members)  # a member reported a best value (it has a plan), or returned one
        lock = threading.Lock()
        best = _Incumbents(ctx, scenario.options.objective or Objective.GAMMA)

        def member_context(k: int) -> SolveContext:
            def progress(fraction: float, best: float | None) -> None:
                with lock:  # the caller sees the members' mean progress, never going back
                    fractions[k] = max(fractions[k], fraction)
                    solved[k] = solved[k] or best is not None
                    ctx.report(sum(fractions) / len(fractions), None)

            def rival_solved() -> bool:
                return any(v for j, v in enumerate(solved) if j != k)

            # one core each: a member's own worker processes would starve the other threads
            offer = best.offer if ctx.incumbent is not None else None
            share = min(1.0, members[k].share) * ctx.time_left()
            return ctx.sub(
                share, progress=progress, executor=SerialExecutor(), incumbent=offer, rival_solved=rival_solved
            )

        def run(k: int) -> PlanResult:
            res = run_method(self.registry.get(members[k].name), scenario, seed=seed, context=member_context(k))
            solved[k] = solved[k] or res.solved
            return best.done(res)

        with cf.ThreadPoolExecutor(max_workers=len(members), thread_name_prefix="fleetplan-auto") as pool:
            return list(pool.map(run, range(len(members))))

    def _parallel(
        self, scenario: Scenario, seed: int, ctx: SolveContext, members: Sequence[Member]
    ) -> list[PlanResult]:
        deadline = ctx.deadline - 0.05 * ctx.time_left()  # collecting the results takes a moment
        tasks = [_MemberTask(self.registry, m.name, scenario, seed, deadline) for m in members]
        out: list[PlanResult | None] = [None] * len(tasks)
        done = 0
        ex = ctx.executor
        if ex is None:  # _mode() chooses "processes" only with a warm executor
            raise ValueError("running the members in processes needs the context's executor")
        for i, res in ex.imap_unordered(_run_member_task, tasks):
            out[i] = res
            done += 1
            ctx.report(done / len(tasks), None)
        return [r for r in out if r is not None]


class _Incumbents:
    """The members' anytime plans (and finished ones) passed on to the caller's incumbent listener only when they
    beat every plan passed on before (members offer concurrently, each only its own improvements)."""

    def __init__(self, ctx: SolveContext, objective: Objective) -> None:
        self._ctx = ctx
        self._objective = objective
        self._best = math.inf
        self._lock = threading.Lock()

    def offer(self, plan: PlanResult) -> None:
        if self._ctx.incumbent is None:
            return
        value = _value(plan, self._objective)
        with self._lock:
            if value >= self._best:
                return
            self._best = value
        self._ctx.incumbent(plan)

    def done(self, result: PlanResult) -> PlanResult:
        if result.solved:  # validated by run_method
            self.offer(result)
        return result


def _value(res: PlanResult, objective: Objective) -> float:
    m = res.metrics
    if not res.solved or m is None:
        return math.inf
    return m.sum_of_costs if objective is Objective.SOC else m.performance_index


def _combine(
    results: Sequence[PlanResult], members: Sequence[Member], skipped: Sequence[str], objective: Objective, mode: str
) -> PlanResult:
    cands = tuple(
        AutoCandidate(
            r.method if r.method else m.name,
            r.status,
            r.metrics.performance_index if r.solved and r.metrics else None,
            r.metrics.sum_of_costs if r.solved and r.metrics else None,
            r.metrics.planning_time_s if r.metrics else 0.0,
            r.reason,
        )
        for r, m in zip(results, members, strict=True)
    )
    listed = "; ".join([c.describe() for c in cands] + list(skipped))
    values = [_value(r, objective) for r in results]
    best = min(range(len(results)), key=lambda i: values[i])
    key = "Γ" if objective is Objective.GAMMA else "sum of costs"
    if math.isfinite(values[best]):
        win = results[best]
        why = f"lowest {key} of the candidates: {listed}"
        diag = AutoDiagnostics(win.method, why, cands, objective, mode)
        return replace(win.with_diagnostics(auto=diag), note=f"auto chose {win.method}: {why}")
    status = _failed_status(results, members)
    why = f"no candidate found a plan: {listed}"
    diag = AutoDiagnostics(None, why, cands, objective, mode)
    return PlanResult.failure(status, METHOD, why, diagnostics={"auto": diag})


def _failed_status(results: Sequence[PlanResult], members: Sequence[Member]) -> Status:
    """A proof of infeasibility beats a timeout (more time would not help), a timeout beats giving up."""
    if any(r.status is Status.INFEASIBLE and m.proves_infeasible for r, m in zip(results, members, strict=True)):
        return Status.INFEASIBLE
    if any(r.status is Status.TIMEOUT for r in results):
        return Status.TIMEOUT
    return Status.UNSOLVED  # an "infeasible" of a member that proves nothing for the whole problem is no proof
