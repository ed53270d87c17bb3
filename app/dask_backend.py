"""Scale-out on Dask: planning jobs and their candidate evaluations on a ``distributed`` cluster.

Two pieces behind the interfaces the rest of fleetplan already uses:

- :class:`DaskPool`, a second implementation of the service's ``Pool`` (``app/service/pool.py``): each job is one
  Dask task that calls :func:`planner.solve`. Progress and "started" travel as Dask events
  (``Worker.log_event`` → ``Client.subscribe_topic``: pushed, no polling); the result comes back through the
  task's future; a cancel sets a ``distributed.Event`` the task polls; a job that overruns its limit by 10 % or
  ignores a cancel is dropped and the worker running it is restarted by its nanny (Dask cannot kill one task).
- :class:`DaskExecutor`, a ``planner.Executor``: inside a job it sends the planner's independent tasks
  (coordination candidates, hill-climbing restarts) to the cluster from the task (``worker_client``, which
  secedes from the worker's thread pool, so a one-thread worker does not deadlock).

Start a cluster by hand (fleetplan must be installed where the workers run)::

    dask scheduler                                  # listens on tcp://<host>:8786
    dask worker tcp://<host>:8786 --nworkers 4 --nthreads 1
    fleetplan serve --dask-scheduler tcp://<host>:8786 --workers 4

``distributed`` is an optional dependency (``pip install fleetplan[dask]``); this module imports it only when
used.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any, TypeVar

from planner import FleetplanError, Registry, Scenario, default_registry
from planner.warmup import warm_up

from .service import PROGRESS_EVERY_S, Job
from .service.jobs import cut

__all__ = ["DaskExecutor", "DaskPool", "run_job"]

log = logging.getLogger(__name__)

T = TypeVar("T")
R = TypeVar("R")
CANCEL_POLL_S = 0.1  # a cancel check is a round trip to the scheduler: at most this often
RESTART_TIMEOUT_S = 30.0
CONNECT_TIMEOUT_S = 10.0


# ---------------------------------------------------------------------------------------------- executor
class DaskExecutor:
    """``planner.Executor`` on a Dask cluster: ``map`` submits one task per item and gathers them in order.

    With ``client=None`` it must run inside a Dask task (a planning job on :class:`DaskPool`) and uses that
    worker's client; otherwise it uses the given client. Single-item batches run in place.
    """

    #: its workers load the planners before they take work (the service warms them): ``auto`` may ship its
    #: members there
    warm = True

    def __init__(self, client: Any = None, *, owns_client: bool = False) -> None:
        self._client = client
        self._owns = owns_client
        self._workers: int | None = None

    @classmethod
    def connect(cls, address: str) -> DaskExecutor:
        """An executor with its own client of the scheduler at ``address`` (closed by :meth:`close`)."""
        from distributed import Client

        return cls(Client(address), owns_client=True)

    @property
    def workers(self) -> int:
        if self._workers is None:
            with self._connected() as client:
                self._workers = max(1, sum(client.nthreads().values()))
        return self._workers

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        batch = list(items)
        if len(batch) <= 1:
            return [fn(x) for x in batch]
        with self._connected() as client:
            return client.gather(client.map(fn, batch, pure=False))

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[int, R]]:
        """``(index, result)`` pairs as the cluster finishes them."""
        from distributed import as_completed

        batch = list(items)
        with self._connected() as client:
            futures = client.map(fn, batch, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                yield index[fut.key], fut.result()

    @contextlib.contextmanager
    def _connected(self) -> Any:
        if self._client is not None:
            yield self._client
        else:
            from distributed import worker_client

            with worker_client() as client:  # secedes: this task's thread waits without holding a slot
                yield client

    def close(self) -> None:
        if self._owns and self._client is not None:
            self._client.close()
            self._client = None


# ---------------------------------------------------------------------------------------------- the task
def run_job(
    job_id: str,
    scenario: Scenario,
    method: str,
    time_limit_s: float,
    paths: Mapping[str, Any] | None,
    make_registry: Callable[[], Registry],
    topic: str,
    repair: Any = None,
) -> tuple:
    """One planning job, as a Dask task: the same protocol as the local workers (``app/service/worker.py``)."""
    from distributed import Event, get_worker

    from planner import SolveContext, solve

    worker = get_worker()
    worker.log_event(topic, ["started", job_id, time.time(), worker.address])
    cancel = Event(_cancel_name(topic, job_id))
    last = {"progress": 0.0, "poll": 0.0, "stop": False}

    def progress(fraction: float, best: float | None) -> None:
        now = time.monotonic()
        if now - last["progress"] >= PROGRESS_EVERY_S or fraction >= 1.0:
            last["progress"] = now
            worker.log_event(topic, ["progress", job_id, float(fraction), None if best is None else float(best)])

    def should_stop() -> bool:
        now = time.monotonic()
        if not last["stop"] and now - last["poll"] >= CANCEL_POLL_S:
            last["poll"] = now
            last["stop"] = bool(cancel.is_set())
        return bool(last["stop"])

    ctx = SolveContext(progress=progress, should_stop=should_stop, executor=DaskExecutor(), paths=paths)
    try:
        if repair is not None:
            return ("done", job_id, repair.run(time_limit_s=time_limit_s, context=ctx))
        return (
            "done",
            job_id,
            solve(scenario, method=method, time_limit_s=time_limit_s, context=ctx, registry=make_registry()),
        )
    except FleetplanError as exc:
        return ("failed", job_id, str(exc))


def _warm_worker(make_registry: Callable[[], Registry]) -> None:
    warm_up()
    make_registry()


def _cancel_name(topic: str, job_id: str) -> str:
    return f"{topic}-cancel-{job_id}"


# ---------------------------------------------------------------------------------------------- the pool
class DaskPool:
    """``capacity`` job slots on a Dask cluster (the service's queue stays in front of them)."""

    def __init__(
        self,
        client: Any,
        capacity: int,
        *,
        make_registry: Callable[[], Registry] = default_registry,
        owns_client: bool = False,
    ) -> None:
        self.capacity = int(capacity)
        self._client = client
        self._owns_client = owns_client
        self._make_registry = make_registry
        self._topic = f"fleetplan-{uuid.uuid4().hex[:12]}"
        self._inbox: queue.Queue[tuple] = queue.Queue()
        self._slots: list[dict[str, Any] | None] = [None] * self.capacity
        self._workers_of: dict[str, str] = {}  # job id → address of the worker running it
        self._cancelled: set[str] = set()  # jobs whose cancel event is set on the scheduler
        client.subscribe_topic(self._topic, self._on_event)
        # Load the compiled planners on every worker now, not inside the first job's time limit.
        self._warm = [
            client.submit(_warm_worker, make_registry, workers=[w], allow_other_workers=False, pure=False)
            for w in client.nthreads()
        ]

    @classmethod
    def connect(
        cls, address: str, capacity: int, *, make_registry: Callable[[], Registry] = default_registry
    ) -> DaskPool:
        """A pool on the scheduler at ``address`` (e.g. ``tcp://host:8786``), with its own client."""
        from distributed import Client

        client = Client(address, set_as_default=False, timeout=CONNECT_TIMEOUT_S)
        return cls(client, capacity, make_registry=make_registry, owns_client=True)

    # ------------------------------------------------------------------ the Pool protocol
    def idle_slot(self) -> int | None:
        for i, s in enumerate(self._slots):
            if s is None:
                return i
        return None

    def ready_count(self) -> int:
        """Dask workers warm up inside their first task; every slot takes work at once."""
        return self.capacity

    def launch(self, slot: int, job: Job) -> None:
        args = (
            job.id, job.scenario, job.method, job.time_limit_s, job.paths, self._make_registry, self._topic, job.repair,
        )  # fmt: skip
        future = self._client.submit(run_job, *args, pure=False, key=f"fleetplan-job-{job.id}")
        self._slots[slot] = {"job": job.id, "future": future}
        future.add_done_callback(lambda f, job_id=job.id: self._on_done(job_id, f))

    def release(self, slot: int) -> None:
        s = self._slots[slot]
        if s is not None:
            self._forget(s["job"])
        self._slots[slot] = None

    def alive(self, slot: int) -> bool:
        return True  # a lost worker's task is rescheduled by Dask, or its future errs (→ a failed job)

    def request_cancel(self, slot: int) -> None:
        s = self._slots[slot]
        if s is not None:
            from distributed import Event

            Event(_cancel_name(self._topic, s["job"]), client=self._client).set()
            self._cancelled.add(s["job"])

    def kill(self, slot: int) -> None:
        s = self._slots[slot]
        self._slots[slot] = None
        if s is None:
            return
        s["future"].cancel()
        worker = self._workers_of.get(s["job"])
        self._forget(s["job"])
        if worker is not None:  # the task may still be running in that worker's thread: restart it
            threading.Thread(target=self._restart, args=(worker,), name="fleetplan-dask-restart", daemon=True).start()

    def messages(self, timeout: float) -> list[tuple]:
        out = []
        try:
            out.append(self._inbox.get(timeout=timeout))
            while True:
                out.append(self._inbox.get_nowait())
        except queue.Empty:
            pass
        return out

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.unsubscribe_topic(self._topic)
        for s in self._slots:
            if s is not None:
                s["future"].cancel()
        for f in self._warm:
            f.cancel()
        if self._owns_client:
            self._client.close()

    # ------------------------------------------------------------------ callbacks (Dask's threads)
    def _on_event(self, event: tuple) -> None:
        _, msg = event
        kind, job_id, *rest = msg
        if kind == "started":
            wall_time, address = rest
            self._workers_of[job_id] = address
            self._inbox.put(("started", job_id, wall_time))
        else:
            self._inbox.put((kind, job_id, *rest))

    def _on_done(self, job_id: str, future: Any) -> None:
        if future.status == "cancelled":
            return  # killed or closed: the service has already decided what became of the job
        try:
            self._inbox.put(future.result())
        except Exception as exc:  # the task raised (a planner bug) or its worker died for good
            log.error("Dask planning job %s failed: %s", job_id, cut(repr(exc), 4000))
            self._inbox.put(("failed", job_id, f"internal error: {exc.__class__.__name__}: {exc}"))

    def _forget(self, job_id: str) -> None:
        self._workers_of.pop(job_id, None)
        if job_id in self._cancelled:  # drop the scheduler's event (only set ones exist there)
            self._cancelled.discard(job_id)
            from distributed import Event

            with contextlib.suppress(Exception):
                Event(_cancel_name(self._topic, job_id), client=self._client).clear()

    def _restart(self, worker: str) -> None:
        try:
            self._client.restart_workers([worker], timeout=RESTART_TIMEOUT_S, raise_for_error=False)
        except Exception as exc:
            log.warning("could not restart Dask worker %s: %r", worker, exc)
