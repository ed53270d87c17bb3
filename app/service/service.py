"""The supervisor: :class:`PlanningService` takes requests, checks them against the limits, queues them,
hands them to the pool's slots and enforces time limits and cancels (see the package docstring)."""

from __future__ import annotations

import dataclasses
import itertools
import logging
import threading
import time
import uuid
from collections import OrderedDict, deque
from collections.abc import Callable, Mapping
from typing import Any

from planner import InputError, PlanResult, Registry, Scenario, Status, default_registry

from ..settings import Settings
from .errors import QueueFull, ServiceUnavailable, UnknownJob
from .jobs import Job, JobState, JobView, cut
from .pool import Pool, ProcessPool

__all__ = ["CANCEL_GRACE_S", "MAX_LAUNCHES", "MAX_RETRIES", "OVERRUN", "PlanningService", "kill_after_s"]

log = logging.getLogger(__name__)

OVERRUN = 1.10  # a job may run 10 % (at least ``stop_grace_s``) past its time limit before its worker is killed
CANCEL_GRACE_S = 0.5  # a cancelled job that does not stop by itself within this is killed
MAX_LAUNCHES = 3  # a job whose worker died before it started is given to another worker, this often at most
MAX_RETRIES = 1  # a job whose worker died while running it (killed, out of memory) runs again this often at most
EVICT_EVERY_S = 1.0  # how often the supervisor drops finished jobs past their TTL


def _cells(job: Job) -> int:
    h, w = job.scenario.grid.shape
    return h * w


def _kept_bytes(job: Job) -> int:
    """What a finished job holds in memory, roughly: its map (occupancy, terrain) and its plan's trajectories
    (a plan can hold far more than its map: a robot's trajectory has a sample a cell it drives through)."""
    grid = job.scenario.grid
    held = grid.occupancy.nbytes + (grid.heightmap.nbytes if grid.heightmap is not None else 0)
    if job.result is not None:
        held += sum(t.samples.nbytes for t in job.result.trajectories)
    return held


def kill_after_s(time_limit_s: float, grace_s: float) -> float:
    """Seconds after its start at which a job's worker is killed: the limit plus max(10 %, ``grace_s``)."""
    return time_limit_s + max((OVERRUN - 1.0) * time_limit_s, grace_s)


class PlanningService:
    """Jobs, limits and the worker pool. ``start()`` before use, ``stop()`` at the end (or ``with``)."""

    def __init__(
        self,
        settings: Settings,
        *,
        make_registry: Callable[[], Registry] = default_registry,
        pool: Pool | None = None,
    ) -> None:
        """``make_registry`` builds the method registry here and in every worker (a picklable module-level
        function); ``pool`` replaces the local worker processes (e.g. with a Dask backend)."""
        self.settings = settings
        self._make_registry = make_registry
        self.registry = make_registry()
        self._pool_arg = pool
        self._pool: Pool | None = None
        self._lock = threading.RLock()
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._queue: deque[Job] = deque()
        self._running: dict[int, Job] = {}
        self._deadline: dict[str, float] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._ids = itertools.count(1)
        self._evicted_at = 0.0

    # ------------------------------------------------------------------ life
    def start(self) -> PlanningService:
        if self._thread is None:
            self._stop.clear()  # a stopped service can be started again
            s = self.settings
            self._pool = self._pool_arg or ProcessPool(
                s.workers, candidate_workers=s.candidate_workers, make_registry=self._make_registry
            )
            self._thread = threading.Thread(target=self._supervise, name="fleetplan-supervisor", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        with self._lock:
            events = [
                self._finish(job, JobState.CANCELLED, error="the service stopped")
                for job in list(self._queue) + list(self._running.values())
            ]
            self._queue.clear()
            self._running.clear()
            pool, self._pool = self._pool, None
        self._notify(events)  # waiters (e.g. synchronous API requests) learn at once
        if pool is not None:
            pool.close()

    def __enter__(self) -> PlanningService:
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    # ------------------------------------------------------------------ requests
    def check(
        self, scenario: Scenario, method: str | None = None, time_limit_s: float | None = None
    ) -> tuple[str, float]:
        """The method name and the capped time limit for a request; InputError (naming the field) if the
        request exceeds the service's limits or the method cannot take it."""
        s = self.settings
        h, w = scenario.grid.shape
        if h * w > s.max_cells:
            raise InputError(f"the map has {h * w} cells, this service plans on at most {s.max_cells}", field="map")
        if scenario.n_robots > s.max_robots:
            raise InputError(
                f"{scenario.n_robots} robots, this service plans for at most {s.max_robots}", field="robots"
            )
        info = self.registry.check(scenario, method)
        limit = scenario.time_limit_s if time_limit_s is None else float(time_limit_s)
        if not limit > 0:
            raise InputError(f"must be positive, got {limit}", field="time_limit_s")
        return info.name, min(limit, s.max_time_limit_s)

    def submit(
        self,
        scenario: Scenario,
        method: str | None = None,
        *,
        time_limit_s: float | None = None,
        listener: Callable[[JobView], None] | None = None,
        paths: Mapping[str, Any] | None = None,
        repair: Any = None,
    ) -> Job:
        """Queue a planning job. Raises InputError (bad request) or QueueFull (try later).

        ``listener(view)`` is called (in the supervisor thread: keep it short) on progress and at the end;
        ``paths`` are path hints for planners that keep fixed paths (see ``SolveContext.paths``); ``repair`` (a
        :class:`planner.replan.RepairJob`) makes the job repair a plan of ``scenario`` instead.
        """
        name, limit = self.check(scenario, method, time_limit_s)
        job = Job(f"{next(self._ids):06d}-{uuid.uuid4().hex[:8]}", scenario, name, limit, paths, repair)
        if listener is not None:
            job._listeners.append(listener)
        with self._lock:
            if self._pool is None or self._stop.is_set():
                raise ServiceUnavailable("the planning service is not running", retry_after=self.settings.retry_after_s)
            # A job that no ready worker takes at once waits in the bounded queue (also while workers warm up).
            if len(self._queue) >= self.settings.queue_size and self._pool.idle_slot() is None:
                raise QueueFull(
                    f"{len(self._queue)} jobs are already waiting for {self._pool.capacity} workers",
                    retry_after=self.settings.retry_after_s,
                )
            self._jobs[job.id] = job
            self._queue.append(job)
            self._evict()
            self._dispatch()
        return job

    def get(self, job_id: str) -> Job:
        with self._lock:
            try:
                return self._jobs[job_id]
            except KeyError:
                raise UnknownJob(job_id) from None

    def cancel(self, job_id: str) -> JobView:
        """Cancel a queued or running job (a finished job stays as it is)."""
        events = []
        with self._lock:
            job = self.get(job_id)
            if job.state is JobState.QUEUED:
                self._queue.remove(job)
                events.append(self._finish(job, JobState.CANCELLED, error="cancelled before it started"))
            elif job.state is JobState.RUNNING and job.cancel_requested is None:
                job.cancel_requested = time.monotonic()
                self._live_pool.request_cancel(self._slot_of(job))
            view = job.view()
        self._notify(events)
        return view

    def kill_after_s(self, job: Job) -> float:
        """Seconds after its start at which ``job``'s worker is killed (see :func:`kill_after_s`)."""
        return kill_after_s(job.time_limit_s, self.settings.stop_grace_s)

    def solve(self, scenario: Scenario, method: str | None = None, *, time_limit_s: float | None = None) -> JobView:
        """Submit and wait for the job to finish (for callers that may block, e.g. tests and scripts)."""
        job = self.submit(scenario, method, time_limit_s=time_limit_s)
        job.wait()
        return job.view()

    def jobs(self) -> list[JobView]:
        with self._lock:
            return [j.view() for j in self._jobs.values()]

    @property
    def load(self) -> dict[str, int]:
        with self._lock:
            cap = self._pool.capacity if self._pool else 0
            ready = self._pool.ready_count() if self._pool else 0
            return {"running": len(self._running), "queued": len(self._queue), "workers": cap, "ready": ready}

    def wait_ready(self, timeout: float | None = None) -> bool:
        """Block until every worker has loaded the planners (True) or the timeout passes (False)."""
        t_end = None if timeout is None else time.monotonic() + timeout
        while self._pool is None or self._pool.ready_count() < self._pool.capacity:
            if self._stop.is_set() or (t_end is not None and time.monotonic() > t_end):
                return False
            time.sleep(0.05)
        return True

    # ------------------------------------------------------------------ supervisor
    def _supervise(self) -> None:
        while not self._stop.is_set():
            try:
                msgs = self._live_pool.messages(timeout=0.05)
                events: list[tuple[Job, JobView]] = []
                with self._lock:
                    for m in msgs:
                        events.extend(self._handle(m))
                    events.extend(self._enforce_limits())
                    self._dispatch()
                    if time.monotonic() - self._evicted_at > EVICT_EVERY_S:
                        self._evict()
                        # notices (and replaces) workers that died without a job: idle or warming up
                        self._live_pool.idle_slot()
                self._notify(events)
            except Exception:  # the supervisor must survive anything a job does
                log.exception("planning supervisor error")
                time.sleep(0.1)

    def _handle(self, msg: tuple) -> list[tuple[Job, JobView]]:
        kind, job_id, *rest = msg
        job = self._jobs.get(job_id)
        if job is None or job.final or job.state is JobState.QUEUED:  # a late message of a killed worker
            return []
        if kind == "started":
            job.started = rest[0]
            self._deadline[job.id] = time.monotonic() + self.kill_after_s(job)
            return []
        if kind == "progress":
            job.progress, job.best = float(rest[0]), rest[1]
            return [(job, job.view())]
        if kind == "incumbent":
            job.incumbent = rest[0]
            return []
        slot = self._slot_of(job)
        self._running.pop(slot, None)
        self._live_pool.release(slot)
        if kind == "done":
            result: PlanResult = rest[0]
            if job.cancel_requested is not None:
                return [self._finish(job, JobState.CANCELLED, result=result, error="cancelled")]
            return [self._finish(job, JobState.DONE, result=result)]
        return [self._finish(job, JobState.FAILED, error=cut(str(rest[0])))]

    def _enforce_limits(self) -> list[tuple[Job, JobView]]:
        events = []
        now = time.monotonic()
        for slot, job in list(self._running.items()):
            over = job.id in self._deadline and now > self._deadline[job.id]
            cancel_late = job.cancel_requested is not None and now - job.cancel_requested > CANCEL_GRACE_S
            died = not self._live_pool.alive(slot)
            if not (over or cancel_late or died):
                continue
            self._running.pop(slot)
            self._live_pool.kill(slot)
            if cancel_late:
                events.append(self._finish(job, JobState.CANCELLED, error="cancelled"))
            elif over and job.incumbent is not None:
                events.append(self._keep_best(job))
            elif over:
                events.append(self._finish(job, JobState.DONE, result=self._timeout(job)))
            elif job.id not in self._deadline and job.launches < MAX_LAUNCHES:
                log.warning("the worker of job %s died before starting it; the job goes to another", job.id)
                job.state = JobState.QUEUED
                self._queue.appendleft(job)
            elif job.id in self._deadline and job.retries < MAX_RETRIES:
                log.warning("the worker of job %s died while running it; the job runs again on another", job.id)
                self._deadline.pop(job.id)
                job.retries += 1
                job.state, job.progress, job.best, job.incumbent = JobState.QUEUED, 0.0, None, None
                self._queue.appendleft(job)
                events.append((job, job.view()))
            else:
                again = f" (also when retried on another worker: {job.retries}x)" if job.retries else ""
                events.append(
                    self._finish(job, JobState.FAILED, error=f"internal error: the worker process died{again}")
                )
        return events

    @staticmethod
    def _timeout(job: Job) -> PlanResult:
        return PlanResult.failure(Status.TIMEOUT, job.method, f"stopped at the time limit of {job.time_limit_s:g} s")

    @property
    def _live_pool(self) -> Pool:
        """The worker pool of a started service (its loops run only between start() and stop())."""
        pool = self._pool
        if pool is None:
            raise RuntimeError("the planning service is not running")
        return pool

    def _keep_best(self, job: Job) -> tuple[Job, JobView]:
        """A job whose worker was killed past its limit ends with the best plan its planner had reported (the
        worker validated it before sending it: ``IncumbentChecker``)."""
        plan = job.incumbent
        if plan is None:
            raise RuntimeError(f"job {job.id} has no plan to keep")
        elapsed = time.time() - job.started if job.started is not None else job.time_limit_s
        result = dataclasses.replace(
            plan.with_planning_time(elapsed).with_diagnostics(stopped_after_limit=True),
            note=f"the planner overran its time limit of {job.time_limit_s:g} s and was stopped; this is the best "
            "plan it had found",
        )
        return self._finish(job, JobState.DONE, result=result)

    def _dispatch(self) -> None:
        while self._queue:
            slot = self._live_pool.idle_slot()
            if slot is None:
                return
            job = self._queue.popleft()
            job.state = JobState.RUNNING
            job.started = time.time()
            job.launches += 1
            self._running[slot] = job
            self._live_pool.launch(slot, job)

    def _slot_of(self, job: Job) -> int:
        for slot, j in self._running.items():
            if j is job:
                return slot
        raise KeyError(job.id)

    def _finish(
        self, job: Job, state: JobState, *, result: PlanResult | None = None, error: str | None = None
    ) -> tuple[Job, JobView]:
        job.state = state
        job.result = result
        job.error = error
        job.finished = time.time()
        if state is JobState.DONE:
            job.progress = 1.0
        self._deadline.pop(job.id, None)
        job.release_request()
        job._done.set()
        return (job, job.view())

    def _evict(self) -> None:
        """Drop finished jobs older than ``job_ttl_s``, and the oldest finished ones beyond ``job_history`` jobs,
        ``job_history_cells`` map cells or ``job_history_bytes`` of maps and plans, so the memory kept is bounded
        whatever was asked. The newest finished job stays whatever its size: its client has yet to read it."""
        self._evicted_at = time.monotonic()
        s = self.settings
        final = [j for j in self._jobs.values() if j.final]
        newest = max(final, key=lambda j: j.finished or 0.0, default=None)
        excess = len(self._jobs) - s.job_history
        cells = sum(_cells(j) for j in final)
        held = sum(_kept_bytes(j) for j in final)
        expired = time.time() - s.job_ttl_s
        for job in final:
            over = excess > 0 or cells > s.job_history_cells or (held > s.job_history_bytes and job is not newest)
            if over or (job.finished is not None and job.finished < expired):
                del self._jobs[job.id]
                excess -= 1
                cells -= _cells(job)
                held -= _kept_bytes(job)

    @staticmethod
    def _notify(events: list[tuple[Job, JobView]]) -> None:
        for job, view in events:
            for fn in list(job._listeners):
                try:
                    fn(view)
                except Exception:
                    log.exception("job listener failed")
