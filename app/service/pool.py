"""Where jobs run: the :class:`Pool` protocol the service drives, and :class:`ProcessPool`, local worker
processes (``app.dask_backend.DaskPool`` is the other implementation)."""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import queue
import uuid
from collections.abc import Callable
from typing import Any, Protocol

from planner import Registry, default_registry

from .jobs import Job
from .worker import worker_main

__all__ = ["Pool", "ProcessPool"]

log = logging.getLogger(__name__)


class Pool(Protocol):
    """What the service needs from a backend that runs jobs (:class:`ProcessPool`, ``app.dask_backend.DaskPool``).

    A slot runs one job at a time. Messages are tuples ``("started", job_id, wall_time)``, ``("progress", job_id,
    fraction, best)``, ``("incumbent", job_id, PlanResult)`` (the best plan so far, validated; optional),
    ``("done", job_id, PlanResult)`` and ``("failed", job_id, message)``. The service calls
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
            target=worker_main,
            args=(tasks, self._results, cancel, self._candidate_workers, os.getpid(), self._make_registry, token),
            daemon=self._candidate_workers == 1,  # daemons may not start their own pools
            name="fleetplan-worker",
        )
        proc.start()
        return {"proc": proc, "tasks": tasks, "cancel": cancel, "busy": False, "token": token, "ready": False}

    def idle_slot(self) -> int | None:
        """A ready, idle worker that is alive; a worker without a job found dead (killed from outside, out of
        memory), whether idle or still warming up, is replaced here (all of them, whichever is returned), before
        any job is sent to it. (A busy one is the service's to notice: its job ends or goes to another.)"""
        found = None
        for i, s in enumerate(self._slots):
            if s["busy"]:
                continue
            if s["proc"].is_alive():
                if s["ready"] and found is None:
                    found = i
                continue
            log.warning(
                "worker %d (pid %s) died while %s (exit %s); starting another",
                i,
                s["proc"].pid,
                "idle" if s["ready"] else "warming up",
                s["proc"].exitcode,
            )
            s["proc"].join(timeout=1)
            self._slots[i] = self._spawn()
        return found

    def ready_count(self) -> int:
        return sum(1 for s in self._slots if s["ready"] and s["proc"].is_alive())

    def launch(self, slot: int, job: Job) -> None:
        s = self._slots[slot]
        s["busy"] = True
        s["cancel"].value = 0  # here, not in the worker: a cancel that comes before the worker reads the task holds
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
