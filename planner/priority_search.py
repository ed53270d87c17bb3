"""Hill climbing over priority orders (method ``hill-climbing``): randomized search for a good order of
prioritized planning (Bennewitz, Burgard & Thrun 2002, "Finding and optimizing solvable priority schemes for
decoupled path planning techniques for teams of mobile robots").

A cycle starts from an order (the first: longest shortest-path first; later ones: random restarts) and
evaluates neighbours, each the current order with two robots swapped; a neighbour that improves the
objective becomes the current order. A cycle ends after ``max_jumps`` evaluated neighbours or when every
swap of the current order has been tried; there are at most ``max_cycles`` cycles. The objective is Γ
(``"gamma"``, default) or the sum of costs (``"soc"``); an order in which a robot cannot plan is worse than
every order with fewer such robots.

Neighbours are drawn (seeded) towards what delays robots. In a feasible order, a delayed robot (arrival
later than its shortest path) is swapped with a higher-priority robot that sits on its goal after it could
have arrived there (goal blocking is prioritized planning's main source of delay), or with any higher robot,
or two robots are picked at random. In an infeasible order the robots that could not plan are moved to the
front (the re-scheduling of Andreychuk & Yakovlev 2018, "Two techniques that enhance the performance of
multi-robot prioritized path planning"), and swapped with random higher robots.

Each batch of neighbours (a fixed size, so the result does not depend on the executor) is evaluated through
the context's executor; a swap of positions i < j reuses the first i robots' paths of the current order
(planning is deterministic). No order is planned twice: every evaluated order's result is memoised, random
restarts draw orders not evaluated yet, and the search ends once every order has been evaluated (on 2 robots
after 2 evaluations). Anytime: at the deadline it returns the best plan found.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .base import SolveContext
from .executor import SerialExecutor
from .objective import Objective
from .prioritized import OrderResult, PrioritizedPlanner
from .result import PlanResult, Status
from .scenario import Scenario

__all__ = ["PrioritySearch", "solve"]

log = logging.getLogger(__name__)

METHOD = "hill-climbing"
DEFAULT_MAX_CYCLES = 8
DEFAULT_MAX_JUMPS = 400
DEFAULT_BATCH = 4
_DRAW_TRIES = 50  # attempts to draw an untried swap before giving up on a batch slot

Candidate = tuple[tuple[int, ...], int]  # (order, positions reused from the current result)


@dataclass(frozen=True)
class _Scored:
    result: OrderResult
    score: tuple[int, float]  # (robots without a path, objective)


@dataclass(frozen=True)
class _Task:
    """One executor task: candidate orders to plan against the same current result and limits."""

    planner: PrioritizedPlanner
    base: OrderResult | None
    candidates: list[Candidate]
    budget_s: float
    max_failures: int | None
    bound: tuple[str, float] | None


def _evaluate_chunk(task: _Task) -> list[OrderResult]:
    """Executor task: evaluate candidate orders (module-level, so process pools can pickle it)."""
    deadline = time.monotonic() + task.budget_s
    return [
        task.planner.plan_order(
            order, base=task.base, keep=keep, deadline=deadline, max_failures=task.max_failures, bound=task.bound
        )
        for order, keep in task.candidates
    ]


class PrioritySearch:
    """One seeded hill-climbing run over the priority orders of a :class:`PrioritizedPlanner`.

    Args:
        planner: the scenario's precomputation.
        objective: an :class:`~planner.prioritized.Objective` (or its value).
        seed: seeds the run's one ``np.random.Generator``.
        context: deadline, progress, cancel and executor.
        max_cycles, max_jumps, batch_size: see the module docstring.
    """

    def __init__(
        self,
        planner: PrioritizedPlanner,
        *,
        objective: Objective | str,
        seed: int,
        context: SolveContext,
        max_cycles: int = DEFAULT_MAX_CYCLES,
        max_jumps: int = DEFAULT_MAX_JUMPS,
        batch_size: int = DEFAULT_BATCH,
    ) -> None:
        for name, v in (("max_cycles", max_cycles), ("max_jumps", max_jumps), ("batch_size", batch_size)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        self.planner = planner
        self.objective = Objective.parse(objective)
        self.ctx = context
        self.rng = np.random.default_rng(seed)
        self.max_cycles, self.max_jumps, self.batch_size = max_cycles, max_jumps, batch_size
        self.evaluations = 0
        self.expansions = 0
        self.accepted = 0
        self.cycles = 0
        self.best: _Scored | None = None
        self.initial: _Scored | None = None
        self.timed_out = False
        self._seen: dict[tuple[int, ...], _Scored] = {}
        self._n_orders = math.factorial(planner.n_robots) if planner.n_robots <= 20 else math.inf
        self._info: tuple[OrderResult, npt.NDArray[np.float64], dict[int, list[int]]] | None = None

    # ------------------------------------------------------------------ evaluation
    def _score(self, result: OrderResult) -> tuple[int, float]:
        if result.pruned and not result.failures and not result.feasible:
            # stopped by a bound: it cannot beat the plan it was compared with, so it is never accepted
            return (self.planner.n_robots + 1, math.inf)
        return (result.unplanned, self.planner.objective(result, self.objective) if result.feasible else 0.0)

    @property
    def orders_evaluated(self) -> int:
        """Distinct priority orders planned so far."""
        return len(self._seen)

    @property
    def exhausted(self) -> bool:
        """Every priority order has been evaluated."""
        return len(self._seen) >= self._n_orders

    def _evaluate(self, candidates: Sequence[Candidate], cur: _Scored | None) -> list[_Scored] | None:
        """Scored results in candidate order, or None when the deadline cut the batch short. Against a
        current result, a candidate stops as soon as it cannot beat it (its score is then worse). An order
        evaluated before is not planned again: its first evaluation is reused (memoised)."""
        self.ctx.check_cancel()
        budget = self.ctx.time_left()
        if budget <= 0:
            return None
        fresh: dict[tuple[int, ...], Candidate] = {}
        for order, keep in candidates:
            if order not in self._seen and order not in fresh:
                fresh[order] = (order, keep)
        if fresh:
            base, max_failures, bound = None, None, None
            if cur is not None:
                base = cur.result
                max_failures = cur.score[0]
                bound = (self.objective, cur.score[1]) if cur.score[0] == 0 else None
            todo = list(fresh.values())
            ex = self.ctx.executor or SerialExecutor()  # none chosen: in-process
            n_chunks = max(1, min(ex.workers, len(todo)))
            chunks = [c.tolist() for c in np.array_split(np.arange(len(todo)), n_chunks) if len(c)]
            tasks = [_Task(self.planner, base, [todo[i] for i in c], budget, max_failures, bound) for c in chunks]
            results = [r for part in ex.map(_evaluate_chunk, tasks) for r in part]
            self.evaluations += len(results)
            self.expansions += sum(r.expansions for r in results)
            improved = False
            for r in results:
                if not r.complete:  # cut by the deadline: not memoised, it was not really evaluated
                    continue
                s = _Scored(r, self._score(r))
                self._seen[r.order] = s
                if self.best is None or s.score < self.best.score:
                    self.best, improved = s, True
            if improved and self.best is not None and self.best.result.feasible:
                best = self.best
                self.ctx.offer(lambda: self.planner.to_plan(best.result, METHOD, incumbent=True))
            if not all(r.complete for r in results):
                return None
        return [self._seen[order] for order, _ in candidates]

    # ------------------------------------------------------------------ neighbours
    def _blockers(self, cur: OrderResult) -> dict[int, list[int]]:
        """For each delayed robot, the higher-priority robots that visit its goal cell after its shortest
        possible arrival (they keep it from finishing there)."""
        p = self.planner
        rank = np.empty(p.n_robots, dtype=np.int64)
        rank[list(cur.order)] = np.arange(p.n_robots)
        owner = np.full(p.n_nodes, -1, dtype=np.int64)
        owner[p.goal_cells] = np.arange(p.n_robots)
        out: dict[int, set[int]] = {}
        for j, path in enumerate(cur.paths):
            at = p.cells_visited(j, path)
            b = owner[at]
            t = np.flatnonzero((b >= 0) & (b != j))
            b = b[t]
            for bb in np.unique(b[(t >= p.lower_bounds[b]) & (rank[b] > rank[j])]).tolist():
                out.setdefault(bb, set()).add(j)
        return {b: sorted(js) for b, js in out.items()}

    def _swap(self, order: tuple[int, ...], a: int, b: int) -> Candidate:
        pos = list(order)
        i, j = sorted((pos.index(a), pos.index(b)))
        pos[i], pos[j] = pos[j], pos[i]
        return tuple(pos), i

    def _draw_feasible(
        self, order: tuple[int, ...], delays: npt.NDArray[np.float64], blockers: dict[int, list[int]]
    ) -> tuple[int, int]:
        n = len(order)
        rank = {r: k for k, r in enumerate(order)}
        u = self.rng.random()
        if blockers and u < 0.6:
            keys = sorted(blockers)
            w = delays[keys] + 1.0
            b = keys[int(self.rng.choice(len(keys), p=w / w.sum()))]
            a = blockers[b][int(self.rng.integers(len(blockers[b])))]
            return a, b
        if delays.sum() > 0 and u < 0.9:
            b = int(self.rng.choice(n, p=delays / delays.sum()))
            if rank[b] > 0:
                return order[int(self.rng.integers(rank[b]))], b
        a, b = self.rng.choice(n, size=2, replace=False)
        return int(a), int(b)

    def _promotion(self, cur: OrderResult) -> Candidate | None:
        """The robots that could not plan moved to the front (re-scheduling), or None if they are there."""
        failed = [i for i, _ in cur.failures]
        promoted = tuple(failed + [r for r in cur.order if r not in set(failed)])
        return (promoted, 0) if promoted != cur.order else None

    def _draw_infeasible(self, order: tuple[int, ...], failed: list[int]) -> tuple[int, int]:
        """A robot that could not plan and a random robot of higher priority (or any other robot)."""
        b = failed[int(self.rng.integers(len(failed)))]
        rank = order.index(b)
        if rank > 0:
            return order[int(self.rng.integers(rank))], b
        a, b = self.rng.choice(len(order), size=2, replace=False)
        return int(a), int(b)

    def _swaps(self, cur: OrderResult, tried: set[tuple[int, int]], count: int) -> list[Candidate]:
        """Up to ``count`` swaps of the current order not tried yet: drawn as the module says, and uniformly
        among the untried ones when the draws keep hitting tried swaps."""
        order = cur.order
        n = len(order)
        out: list[Candidate] = []
        if cur.feasible:
            delays, blockers = self._delays_and_blockers(cur)
            draw = lambda: self._draw_feasible(order, delays, blockers)  # noqa: E731
        else:
            failed = [i for i, _ in cur.failures]
            draw = lambda: self._draw_infeasible(order, failed)  # noqa: E731
        while len(out) < count and len(tried) < n * (n - 1) // 2:
            for _ in range(_DRAW_TRIES):
                a, b = draw()
                key = (min(a, b), max(a, b))
                if a != b and key not in tried:
                    break
            else:
                untried = [(a, b) for a in range(n) for b in range(a + 1, n) if (a, b) not in tried]
                key = untried[int(self.rng.integers(len(untried)))]
            tried.add(key)
            out.append(self._swap(order, *key))
        return out

    def _delays_and_blockers(self, cur: OrderResult) -> tuple[npt.NDArray[np.float64], dict[int, list[int]]]:
        """Of the current result, computed once while it stays current."""
        if self._info is None or self._info[0] is not cur:
            self._info = (cur, self.planner.delays(cur), self._blockers(cur))
        return self._info[1], self._info[2]

    # ------------------------------------------------------------------ the run
    def _report(self) -> None:
        budget = self.max_cycles * self.max_jumps
        elapsed = time.monotonic() - self.ctx.started
        limit = self.ctx.deadline - self.ctx.started
        frac = max(self.evaluations / budget, elapsed / limit if math.isfinite(limit) and limit > 0 else 0.0)
        best = self.best.score[1] if self.best is not None and self.best.score[0] == 0 else None
        self.ctx.report(frac, best)

    def _optimal(self, s: _Scored) -> bool:
        """Every robot arrives as early as it could alone: no order can do better."""
        return s.result.feasible and not self.planner.delays(s.result).any()

    def _climb(self, cur: _Scored) -> None:
        tried: set[tuple[int, int]] = set()
        promote = not cur.result.feasible
        used = 0
        while used < self.max_jumps and not self._optimal(cur) and not self.exhausted:
            cands: list[Candidate] = []
            promotion = self._promotion(cur.result) if promote else None
            promote = False
            if promotion is not None:
                cands.append(promotion)
            cands += self._swaps(cur.result, tried, self.batch_size - len(cands))
            cands = cands[: self.max_jumps - used]
            if not cands:
                return
            scored = self._evaluate(cands, cur)
            if scored is None:
                self.timed_out = True
                return
            used += len(scored)
            self._report()
            top = min(scored, key=lambda s: s.score)
            accept = top.score < cur.score
            if not accept and promotion is not None and scored[0].score[0] <= cur.score[0]:
                top, accept = scored[0], True  # re-scheduling may move sideways among infeasible orders
            if accept:
                cur = top
                tried = set()
                promote = not cur.result.feasible
                self.accepted += 1
                log.debug("accepted order %d: score %s after %d evaluations", self.accepted, cur.score, used)

    def _restart(self) -> tuple[int, ...] | None:
        """A random order not evaluated yet (None after a few draws that all were)."""
        for _ in range(_DRAW_TRIES):
            order = tuple(int(i) for i in self.rng.permutation(self.planner.n_robots))
            if order not in self._seen:
                return order
        return None

    def run(self) -> _Scored | None:
        """Search; the best result found (None if not even the first order could be evaluated)."""
        p = self.planner
        for cycle in range(self.max_cycles):
            if self.exhausted:
                break
            order = p.longest_first() if cycle == 0 else self._restart()
            if order is None:
                continue
            scored = self._evaluate([(order, 0)], None)
            if scored is None:
                self.timed_out = True
                break
            if cycle == 0:
                self.initial = scored[0]
            self.cycles += 1
            self._report()
            self._climb(scored[0])
            best = self.best.score if self.best is not None else None
            log.debug("cycle %d done: best %s, %d evaluations", cycle, best, self.evaluations)
            if self.timed_out or (self.best is not None and self._optimal(self.best)):
                break
        return self.best


def solve(
    scenario: Scenario,
    *,
    time_limit_s: float,
    seed: int,
    context: SolveContext | None = None,
    objective: Objective | str | None = None,
    max_cycles: int | None = None,
    max_jumps: int | None = None,
    batch_size: int = DEFAULT_BATCH,
) -> PlanResult:
    """Method ``hill-climbing``: the best priority order found before the time limit (see the module).
    ``objective``, ``max_cycles`` and ``max_jumps`` default to the scenario's options, then to Γ,
    :data:`DEFAULT_MAX_CYCLES` and :data:`DEFAULT_MAX_JUMPS`."""
    ctx = context or SolveContext().start(time_limit_s)
    opts = scenario.options
    objective = objective or opts.objective or Objective.GAMMA
    max_cycles = max_cycles or opts.max_cycles or DEFAULT_MAX_CYCLES
    max_jumps = max_jumps or opts.max_jumps or DEFAULT_MAX_JUMPS
    planner = PrioritizedPlanner(scenario)  # NoPathError: planner.solve() makes it a result
    search = PrioritySearch(
        planner,
        objective=objective,
        seed=seed,
        context=ctx,
        max_cycles=max_cycles,
        max_jumps=max_jumps,
        batch_size=batch_size,
    )
    best = search.run()
    diag = {
        "objective": search.objective,
        "evaluations": search.evaluations,
        "expansions": search.expansions,
        "accepted_moves": search.accepted,
        "cycles": search.cycles,
        "orders_evaluated": search.orders_evaluated,
        "initial_objective": search.initial.score[1] if search.initial and search.initial.score[0] == 0 else None,
        "best_objective": best.score[1] if best and best.score[0] == 0 else None,
        "stopped_by_time_limit": search.timed_out,
    }
    if best is None or not best.result.feasible:
        status = Status.TIMEOUT if search.timed_out else Status.UNSOLVED  # orders tried, no proof
        if best is None:
            spent = time.monotonic() - ctx.started
            return PlanResult.failure(
                status,
                METHOD,
                f"time limit reached before the first order was planned ({spent:.2f} s of the "
                f"{ctx.deadline - ctx.started:.2f} s limit, the space-time set-up included)",
            )
        why = planner.describe_failure(best.result)
        return PlanResult.failure(
            status,
            METHOD,
            f"no priority order found in which every robot can plan ({search.evaluations} orders tried); "
            f"in the best one, {why}",
            diagnostics={**planner.diagnostics(best.result), **diag},
        )
    return planner.to_plan(best.result, METHOD, **diag)
