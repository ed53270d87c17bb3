"""The code a worker process runs: warm up, say it is ready, then plan the jobs it is given, one at a time.

Messages to the service are tuples (see :class:`app.service.pool.Pool`); the worker throttles progress to one
message per :data:`PROGRESS_EVERY_S`, and passes on every better plan an anytime planner offers (see
:data:`planner.base.IncumbentFn`), so that a job stopped past its limit still has the best plan found.
"""

from __future__ import annotations

import logging
import os
import queue
import threading
import time
import traceback
from collections.abc import Callable
from typing import Any

from planner import FleetplanError, PlanResult, PlanViolation, Registry, Scenario, validate_plan
from planner.warmup import warm_up

from ..errors import without_paths
from .jobs import cut

__all__ = ["PROGRESS_EVERY_S", "IncumbentChecker", "worker_main"]

PROGRESS_EVERY_S = 0.05  # workers throttle progress messages


class IncumbentChecker:
    """Validates the best plan a planner offered, in a thread of the worker, and sends it on once it is safe.

    Only the newest offer counts (a newer one replaces one still waiting), so a burst of improvements costs
    one validation; the service then holds a validated plan to keep if it must kill this worker, and spends
    none of its own time checking it.
    """

    def __init__(self, results: Any) -> None:
        self._results = results
        self._lock = threading.Condition()
        self._pending: tuple[str, Scenario, PlanResult] | None = None
        self._current: str | None = None
        threading.Thread(target=self._run, name="fleetplan-incumbent", daemon=True).start()

    def offer(self, job_id: str, scenario: Scenario, plan: PlanResult) -> None:
        with self._lock:
            self._current = job_id
            self._pending = (job_id, scenario, plan)
            self._lock.notify()

    def drop(self) -> None:
        """The job is over: what is still waiting is not needed any more."""
        with self._lock:
            self._current = None
            self._pending = None

    def _run(self) -> None:
        while True:
            with self._lock:
                while self._pending is None:
                    self._lock.wait()
                job_id, scenario, plan = self._pending
                self._pending = None
            try:
                validate_plan(scenario, plan)
            except PlanViolation as exc:
                logging.getLogger(__name__).error("job %s: an offered plan is unsafe (%s); not kept", job_id, exc)
                continue
            except Exception:
                logging.getLogger(__name__).exception("job %s: checking an offered plan failed", job_id)
                continue
            with self._lock:
                if self._current == job_id:
                    self._results.put(("incumbent", job_id, plan))


def worker_main(
    tasks: Any,
    results: Any,
    cancel: Any,
    candidate_workers: int,
    parent: int,
    make_registry: Callable[[], Registry],
    token: str,
) -> None:
    """A worker process: warm up, say it is ready, then plan the jobs it is given, one at a time."""
    from planner import ProcessExecutor, SerialExecutor, SolveContext, solve

    logging.basicConfig(level=logging.WARNING)
    registry = make_registry()
    warm_up()  # the shipped planners (they honour time limits), not the test registries
    results.put(("ready", token))
    executor = ProcessExecutor(candidate_workers) if candidate_workers > 1 else SerialExecutor()
    checker = IncumbentChecker(results)
    while True:
        try:
            task = tasks.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # orphaned: the service is gone
                return
            continue
        if task is None:
            break
        job_id, scenario, method, limit, paths, repair = task
        results.put(("started", job_id, time.time()))
        last = [0.0]

        def progress(fraction: float, best: float | None, job_id: str = job_id, last: list = last) -> None:
            now = time.monotonic()
            if now - last[0] >= PROGRESS_EVERY_S or fraction >= 1.0:
                last[0] = now
                results.put(("progress", job_id, fraction, best))

        def incumbent(plan: PlanResult, job_id: str = job_id, scenario: Any = scenario) -> None:
            checker.offer(job_id, scenario, plan)

        ctx = SolveContext(
            progress=progress,
            should_stop=lambda: cancel.value == 1,
            executor=executor,
            paths=paths,
            incumbent=incumbent,
        )
        try:
            if repair is not None:
                result = repair.run(time_limit_s=limit, context=ctx)
            else:
                result = solve(scenario, method=method, time_limit_s=limit, context=ctx, registry=registry)
            checker.drop()
            results.put(("done", job_id, result))
        except FleetplanError as exc:
            checker.drop()
            results.put(("failed", job_id, without_paths(str(exc))))
        except Exception as exc:  # a planner bug must not take the worker down silently
            checker.drop()
            # the traceback, cut: an exception's text may hold a whole input (1 MB in was 2 MB of log)
            logging.getLogger(__name__).error("planning job %s crashed: %s", job_id, cut(traceback.format_exc(), 4000))
            results.put(("failed", job_id, cut(without_paths(f"internal error: {exc.__class__.__name__}: {exc}"))))
    close = getattr(executor, "close", None)
    if close:
        close()
