"""The planning service: planning jobs on a bounded pool of worker processes.

One :class:`PlanningService` serves both the REST API (``app/api``) and the viser scene (``app/viz``), so every
plan, whoever asks for it, goes through the same limits, queue and workers, and planning never runs on the
web server's event loop or in the scene's thread.

A job is queued (a bounded queue: :class:`QueueFull` beyond it), then runs in a worker process that calls
:func:`planner.solve`; it reports progress (hill climbing's callback), can be cancelled (cooperatively, then by
killing the worker), and is stopped at its time limit: planners stop themselves at the limit, and the service
kills a worker that overruns it by 10 % and starts a fresh one. Finished jobs keep their
:class:`~planner.result.PlanResult` (with diagnostics) for ``GET /api/plans/{id}``.

The pool is pluggable (the :class:`Pool` protocol): :class:`ProcessPool` here, ``app.dask_backend.DaskPool`` on
a Dask cluster.
"""

from __future__ import annotations

import contextlib
import enum
import itertools
import logging
import multiprocessing as mp
import os
import queue
import threading
import time
import uuid
from collections import OrderedDict, deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from planner import FleetplanError, InputError, PlanResult, Registry, Scenario, Status, default_registry
from planner.warmup import warm_up

from .settings import Settings

__all__ = [
    "FINAL",
    "Job",
    "JobState",
    "JobView",
    "PlanningService",
    "Pool",
    "ProcessPool",
    "QueueFull",
    "ServiceUnavailable",
    "UnknownJob",
]

log = logging.getLogger(__name__)

OVERRUN = 1.10  # a job may run 10 % past its time limit before its worker is killed
CANCEL_GRACE_S = 0.5  # a cancelled job that does not stop by itself within this is killed
PROGRESS_EVERY_S = 0.05  # workers throttle progress messages


class JobState(enum.StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    DONE = "done"
    FAILED = "failed"
    CANCELLED = "cancelled"


FINAL = frozenset({JobState.DONE, JobState.FAILED, JobState.CANCELLED})


class QueueFull(FleetplanError):
    """Too much work queued; try again after ``retry_after`` seconds."""

    def __init__(self, message: str, *, retry_after: float) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class ServiceUnavailable(FleetplanError):
    """The service cannot take work now (not started, or stopping); try again after ``retry_after`` seconds."""

    def __init__(self, message: str, *, retry_after: float) -> None:
        super().__init__(message)
        self.retry_after = retry_after


class UnknownJob(FleetplanError, KeyError):
    def __str__(self) -> str:
        return f"no planning job {self.args[0]!r}"


@dataclass(frozen=True)
class JobView:
    """A consistent snapshot of a job for readers in other threads."""

    id: str
    state: JobState
    progress: float
    best: float | None
    method: str
    scenario_name: str
    result: PlanResult | None
    error: str | None
    created: float
    started: float | None
    finished: float | None
    time_limit_s: float = 0.0  # the capped limit the job runs under

    @property
    def final(self) -> bool:
        return self.state in FINAL


@dataclass(eq=False)
class Job:
    """A planning request and its life. Mutated only by the service's supervisor thread (under its lock)."""

    id: str
    scenario: Scenario
    method: str
    time_limit_s: float
    paths: Mapping[str, Any] | None = None
    repair: Any = None  # a planner.replan.RepairJob: the job repairs a plan instead of planning afresh
    created: float = field(default_factory=time.time)
    state: JobState = JobState.QUEUED
    progress: float = 0.0
    best: float | None = None
    result: PlanResult | None = None
    error: str | None = None
    started: float | None = None
    finished: float | None = None
    cancel_requested: float | None = None
    _done: threading.Event = field(default_factory=threading.Event, repr=False)
    _listeners: list[Callable[[JobView], None]] = field(default_factory=list, repr=False)

    def view(self) -> JobView:
        return JobView(
            self.id,
            self.state,
            self.progress,
            self.best,
            self.method,
            self.scenario.name,
            self.result,
            self.error,
            self.created,
            self.started,
            self.finished,
            self.time_limit_s,
        )

    def wait(self, timeout: float | None = None) -> bool:
        """Block until the job is final (True) or the timeout passes (False)."""
        return self._done.wait(timeout)

    def add_listener(self, fn: Callable[[JobView], None]) -> None:
        """Call ``fn(view)`` (in the supervisor thread) on every later progress or final event. A job that is
        already final sends no more events: check :attr:`final` after adding."""
        self._listeners.append(fn)

    def remove_listener(self, fn: Callable[[JobView], None]) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(fn)

    @property
    def final(self) -> bool:
        return self.state in FINAL


# ---------------------------------------------------------------------------------------------- workers
def _worker_main(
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
        cancel.value = 0
        results.put(("started", job_id, time.time()))
        last = [0.0]

        def progress(fraction: float, best: float | None, job_id: str = job_id, last: list = last) -> None:
            now = time.monotonic()
            if now - last[0] >= PROGRESS_EVERY_S or fraction >= 1.0:
                last[0] = now
                results.put(("progress", job_id, fraction, best))

        ctx = SolveContext(progress=progress, should_stop=lambda: cancel.value == 1, executor=executor, paths=paths)
        try:
            if repair is not None:
                result = repair.run(time_limit_s=limit, context=ctx)
            else:
                result = solve(scenario, method=method, time_limit_s=limit, context=ctx, registry=registry)
            results.put(("done", job_id, result))
        except FleetplanError as exc:
            results.put(("failed", job_id, str(exc)))
        except Exception as exc:  # a planner bug must not take the worker down silently
            logging.getLogger(__name__).exception("planning job %s crashed", job_id)
            results.put(("failed", job_id, f"internal error: {exc.__class__.__name__}: {exc}"))
    close = getattr(executor, "close", None)
    if close:
        close()


class Pool(Protocol):
    """What the service needs from a backend that runs jobs (:class:`ProcessPool`, ``app.dask_backend.DaskPool``).

    A slot runs one job at a time. Messages are tuples ``("started", job_id, wall_time)``, ``("progress", job_id,
    fraction, best)``, ``("done", job_id, PlanResult)`` and ``("failed", job_id, message)``. The service calls
    ``release(slot)`` after a job's final message and ``kill(slot)`` (which must leave the slot idle and usable)
    for a job that overran its limit, ignored a cancel, or whose slot is no longer ``alive``.
    """

    capacity: int

    def idle_slot(self) -> int | None: ...
    def ready_count(self) -> int: ...
    def launch(self, slot: int, job: Job) -> None: ...
    def release(self, slot: int) -> None: ...
    def alive(self, slot: int) -> bool: ...
    def request_cancel(self, slot: int) -> None: ...
    def kill(self, slot: int) -> None: ...
    def messages(self, timeout: float) -> list[tuple]: ...
    def close(self) -> None: ...


class ProcessPool:
    """``capacity`` local worker processes (spawn), each with its own task queue and cancel flag.

    A new worker first loads the planners' compiled code (seconds in a fresh install); it gets jobs only once
    it has said it is ready, so no job's time limit is spent compiling.
    """

    def __init__(
        self, capacity: int, *, candidate_workers: int = 1, make_registry: Callable[[], Registry] = default_registry
    ) -> None:
        self.capacity = capacity
        self._ctx = mp.get_context("spawn")
        self._results = self._ctx.Queue()
        self._candidate_workers = candidate_workers
        self._make_registry = make_registry
        self._slots: list[dict[str, Any]] = [self._spawn() for _ in range(capacity)]

    def _spawn(self) -> dict[str, Any]:
        tasks = self._ctx.Queue()
        cancel = self._ctx.Value("b", 0)
        token = uuid.uuid4().hex
        proc = self._ctx.Process(
            target=_worker_main,
            args=(tasks, self._results, cancel, self._candidate_workers, os.getpid(), self._make_registry, token),
            daemon=self._candidate_workers == 1,  # daemons may not start their own pools
            name="fleetplan-worker",
        )
        proc.start()
        return {"proc": proc, "tasks": tasks, "cancel": cancel, "busy": False, "token": token, "ready": False}

    def idle_slot(self) -> int | None:
        for i, s in enumerate(self._slots):
            if s["ready"] and not s["busy"]:
                return i
        return None

    def ready_count(self) -> int:
        return sum(1 for s in self._slots if s["ready"])

    def launch(self, slot: int, job: Job) -> None:
        s = self._slots[slot]
        s["busy"] = True
        s["tasks"].put((job.id, job.scenario, job.method, job.time_limit_s, job.paths, job.repair))

    def release(self, slot: int) -> None:
        self._slots[slot]["busy"] = False

    def alive(self, slot: int) -> bool:
        return bool(self._slots[slot]["proc"].is_alive())

    def request_cancel(self, slot: int) -> None:
        self._slots[slot]["cancel"].value = 1

    def kill(self, slot: int) -> None:
        proc = self._slots[slot]["proc"]
        proc.kill()
        proc.join(timeout=5)
        self._slots[slot] = self._spawn()

    def messages(self, timeout: float) -> list[tuple]:
        """Job messages for the service; a worker's "ready" is handled here."""
        got = []
        try:
            got.append(self._results.get(timeout=timeout))
            while True:
                got.append(self._results.get_nowait())
        except queue.Empty:
            pass
        out = []
        for m in got:
            if m[0] == "ready":
                for s in self._slots:
                    if s["token"] == m[1]:
                        s["ready"] = True
            else:
                out.append(m)
        return out

    def close(self) -> None:
        for s in self._slots:
            with contextlib.suppress(Exception):
                s["tasks"].put(None)
        for s in self._slots:
            s["proc"].join(timeout=3)
            if s["proc"].is_alive():
                s["proc"].kill()
                s["proc"].join(timeout=3)


# ---------------------------------------------------------------------------------------------- the service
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
                self._pool.request_cancel(self._slot_of(job))
            view = job.view()
        self._notify(events)
        return view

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
                msgs = self._pool.messages(timeout=0.05)
                events: list[tuple[Job, JobView]] = []
                with self._lock:
                    for m in msgs:
                        events.extend(self._handle(m))
                    events.extend(self._enforce_limits())
                    self._dispatch()
                self._notify(events)
            except Exception:  # the supervisor must survive anything a job does
                log.exception("planning supervisor error")
                time.sleep(0.1)

    def _handle(self, msg: tuple) -> list[tuple[Job, JobView]]:
        kind, job_id, *rest = msg
        job = self._jobs.get(job_id)
        if job is None or job.final:
            return []
        if kind == "started":
            job.started = rest[0]
            self._deadline[job.id] = time.monotonic() + OVERRUN * job.time_limit_s
            return []
        if kind == "progress":
            job.progress, job.best = float(rest[0]), rest[1]
            return [(job, job.view())]
        slot = self._slot_of(job)
        self._running.pop(slot, None)
        self._pool.release(slot)
        if kind == "done":
            result: PlanResult = rest[0]
            if job.cancel_requested is not None:
                return [self._finish(job, JobState.CANCELLED, result=result, error="cancelled")]
            return [self._finish(job, JobState.DONE, result=result)]
        return [self._finish(job, JobState.FAILED, error=str(rest[0]))]

    def _enforce_limits(self) -> list[tuple[Job, JobView]]:
        events = []
        now = time.monotonic()
        for slot, job in list(self._running.items()):
            over = job.id in self._deadline and now > self._deadline[job.id]
            cancel_late = job.cancel_requested is not None and now - job.cancel_requested > CANCEL_GRACE_S
            died = not self._pool.alive(slot)
            if not (over or cancel_late or died):
                continue
            self._running.pop(slot)
            self._pool.kill(slot)
            if cancel_late:
                events.append(self._finish(job, JobState.CANCELLED, error="cancelled"))
            elif over:
                reason = f"stopped at the time limit of {job.time_limit_s:g} s"
                events.append(
                    self._finish(job, JobState.DONE, result=PlanResult.failure(Status.TIMEOUT, job.method, reason))
                )
            else:
                events.append(self._finish(job, JobState.FAILED, error="internal error: the worker process died"))
        return events

    def _dispatch(self) -> None:
        while self._queue:
            slot = self._pool.idle_slot()
            if slot is None:
                return
            job = self._queue.popleft()
            job.state = JobState.RUNNING
            job.started = time.time()
            self._running[slot] = job
            self._pool.launch(slot, job)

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
        job._done.set()
        return (job, job.view())

    def _evict(self) -> None:
        excess = len(self._jobs) - self.settings.job_history
        for jid in [j for j, job in self._jobs.items() if job.final][: max(0, excess)]:
            del self._jobs[jid]

    @staticmethod
    def _notify(events: list[tuple[Job, JobView]]) -> None:
        for job, view in events:
            for fn in list(job._listeners):
                try:
                    fn(view)
                except Exception:
                    log.exception("job listener failed")
