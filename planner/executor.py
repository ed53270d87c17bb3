"""Where independent planning work runs: the small executor interface of distributed selection.

Guo & Parker's distributed selection has every robot compute its own candidate in parallel and broadcast
it; hill climbing evaluates many priority orders. Both hand a list of independent, picklable tasks to an
:class:`Executor` and get the results back in order. Backends: :class:`SerialExecutor` (in-process) and
:class:`ProcessExecutor` (local worker processes, the default for parallel work). The service adds a Dask
backend behind the same interface (``app/``), so this library does not depend on Dask.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, Protocol, TypeVar, runtime_checkable

__all__ = ["Executor", "ProcessExecutor", "SerialExecutor", "default_workers", "is_warm"]

T = TypeVar("T")
R = TypeVar("R")


@runtime_checkable
class Executor(Protocol):
    """Runs ``fn`` over ``items`` and returns the results in the items' order."""

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]: ...

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[int, R]]:
        """``(index, result)`` pairs as they finish (for progress reporting)."""
        ...

    @property
    def workers(self) -> int: ...


def is_warm(executor: Executor) -> bool:
    """Whether the executor's workers have the compiled planners loaded (``warm`` attribute; default False), so
    that shipping a whole planning run there costs no loading (``auto``'s members)."""
    return bool(getattr(executor, "warm", False))


class SerialExecutor:
    """Everything in the calling thread (tests, tiny problems, and inside worker processes)."""

    workers = 1

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        return [fn(x) for x in items]

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[int, R]]:
        for i, x in enumerate(items):
            yield i, fn(x)

    def close(self) -> None:
        pass


def default_workers() -> int:
    return max(1, min(8, os.cpu_count() or 1))


class ProcessExecutor:
    """A pool of local worker processes (``spawn``: safe beside threads, e.g. in the web service).

    The pool starts lazily on the first :meth:`map` and is reused; :meth:`close` (or a ``with`` block)
    shuts it down. Single-item batches run in-process: there is nothing to parallelise.
    """

    def __init__(self, workers: int | None = None, *, start_method: str = "spawn") -> None:
        self._workers = int(workers or default_workers())
        if self._workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self._ctx = mp.get_context(start_method)
        self._pool: cf.ProcessPoolExecutor | None = None
        #: the workers have the compiled planners loaded (:func:`planner.warmup.warm_executor` sets it)
        self.warm = False

    def run_in_every_worker(self, fn: Callable[[int], Any]) -> None:
        """Call ``fn(k)`` once in each worker (in this process with one worker): e.g. to load compiled code."""
        if self._workers > 1:
            list(self._ensure_pool().map(fn, range(self._workers)))
        else:
            fn(0)

    @property
    def workers(self) -> int:
        return self._workers

    def map(self, fn: Callable[[T], R], items: Iterable[T]) -> list[R]:
        batch: Sequence[T] = list(items)
        if len(batch) <= 1 or self._workers == 1:
            return [fn(x) for x in batch]
        return list(self._ensure_pool().map(fn, batch))

    def imap_unordered(self, fn: Callable[[T], R], items: Iterable[T]) -> Iterator[tuple[int, R]]:
        batch = list(items)
        if self._workers == 1:
            for i, x in enumerate(batch):
                yield i, fn(x)
            return
        pool = self._ensure_pool()
        futures = {pool.submit(fn, x): i for i, x in enumerate(batch)}
        try:
            for fut in cf.as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()

    def _ensure_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(max_workers=self._workers, mp_context=self._ctx)
        return self._pool

    def close(self, *, wait: bool = True) -> None:
        """Shut the pool down; ``wait=False`` returns at once and lets the idle workers exit in the
        background (their shutdown takes about half a second)."""
        if self._pool is not None:
            self._pool.shutdown(wait=wait, cancel_futures=True)
            self._pool = None
            self.warm = False

    def __enter__(self) -> ProcessExecutor:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
