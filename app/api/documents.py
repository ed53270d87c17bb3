"""Answers that carry a large plan, encoded straight from its arrays, one at a time, and (for finished jobs) once.

A trajectory has a sample for every cell its robot drives through, so a plan on a long corridor holds a million
samples. The ordinary answer path builds a Python list for every sample and validates them all against the
response model: ~250 bytes and seconds a sample-million for each request, while holding the interpreter (the
event loop, and ``/api/health`` with it, stalled 9 s under 8 requests of a 300 000-sample plan, and the process
grew by 600 MB). Plans of :data:`LARGE_PLAN` samples or more are therefore answered by :class:`PlanDocuments`:

- the JSON is written a :data:`CHUNK` of samples at a time, so building it holds the answer's bytes and one
  chunk, and lets the event loop run between chunks;
- one answer is built at a time (a lock), so concurrent requests wait instead of multiplying the memory;
- a finished job's answer never changes: it is kept (least recently used first out, :data:`CACHE_BYTES` in
  all), so polling a large plan costs its bytes once;
- it is sent a :data:`SEND_SLICE` at a time, so a connection that does not read holds a slice, not a copy.

The JSON is the same as the ordinary path's (the same keys in the response model's order, the same encoder
settings); a test compares them.
"""

from __future__ import annotations

import dataclasses
import json
import secrets
import threading
from collections import OrderedDict
from collections.abc import AsyncIterator, Callable, Hashable
from typing import Any

import numpy as np
from fastapi import Request
from fastapi.responses import StreamingResponse

from planner import PlanResult
from planner.result import to_jsonable

from .deps import app_object
from .models import JobOut, PlanOut, RobotPlanOut

__all__ = [
    "CACHE_BYTES",
    "CHUNK",
    "LARGE_PLAN",
    "PlanDocuments",
    "documents_of",
    "is_large",
    "plan_document",
    "response",
]

LARGE_PLAN = 20_000  # samples in all trajectories from which a plan's answer is written this way
CHUNK = 4096  # samples encoded at a time
CACHE_BYTES = 64 * 1024 * 1024  # finished jobs' answers kept, in bytes together
SEND_SLICE = 256 * 1024  # bytes handed to the connection at a time

_ROBOT_KEYS = tuple(RobotPlanOut.model_fields)
_PLAN_KEYS = tuple(PlanOut.model_fields)
_JOB_KEYS = tuple(JobOut.model_fields)


def is_large(result: PlanResult | None) -> bool:
    return result is not None and sum(len(t.samples) for t in result.trajectories) >= LARGE_PLAN


def plan_document(result: PlanResult, *, diagnostics: bool = False, around: dict[str, Any] | None = None) -> bytes:
    """The plan JSON of ``result`` as bytes; with ``around`` (a job's answer without its plan), that answer with
    the plan in its ``"plan"``. Trajectories are written a chunk at a time (see the module docstring)."""
    mark = f"\u0000{secrets.token_hex(8)}\u0000"  # stands for each trajectory in the JSON written around them
    doc = _without_samples(result, diagnostics, mark)
    plan = to_jsonable({k: doc[k] for k in _PLAN_KEYS if k in doc})
    body = plan if around is None else {k: plan if k == "plan" else around[k] for k in _JOB_KEYS if k in around}
    head, *rest = _dumps(body).split(_dumps(mark))
    parts = [head]
    for t, tail in zip(result.trajectories, rest, strict=True):
        parts += [_samples(t.samples), tail]
    return "".join(parts).encode("utf-8")


def _without_samples(result: PlanResult, diagnostics: bool, mark: str) -> dict[str, Any]:
    """``result.to_dict()`` with every trajectory ``mark`` (the robots' other fields as ``to_dict`` gives them)."""
    doc = dataclasses.replace(result, trajectories=()).to_dict(diagnostics=diagnostics)
    if result.trajectories:
        robots = [
            {"id": t.robot_id, "radius": t.radius, "speed": t.speed, "arrival_time": t.arrival_time,
             "idle_time": t.idle_time, "trajectory": mark}
            for t in result.trajectories
        ]  # fmt: skip
        doc["robots"] = [{k: r[k] for k in _ROBOT_KEYS} for r in robots]
    return doc


def _samples(samples: np.ndarray) -> str:
    chunks = []
    for i in range(0, len(samples), CHUNK):
        part = samples[i : i + CHUNK]
        rows = part.tolist() if np.isfinite(part).all() else to_jsonable(part.tolist())
        chunks.append(_dumps(rows)[1:-1])
    return "[" + ",".join(c for c in chunks if c) + "]"


def response(data: bytes) -> StreamingResponse:
    """``data`` (JSON) sent a slice at a time: each connection then buffers a slice, not the whole answer (a
    client that does not read would otherwise hold a copy of it in the server's send buffer)."""
    view = memoryview(data)

    async def slices() -> AsyncIterator[bytes]:
        for i in range(0, len(view), SEND_SLICE):
            yield bytes(view[i : i + SEND_SLICE])

    return StreamingResponse(slices(), media_type="application/json", headers={"content-length": str(len(data))})


def _dumps(value: Any) -> str:
    # what Starlette's JSONResponse writes
    return json.dumps(value, ensure_ascii=False, allow_nan=False, indent=None, separators=(",", ":"))


class PlanDocuments:
    """Large answers built one at a time, finished jobs' kept up to ``max_bytes`` (see the module docstring)."""

    def __init__(self, max_bytes: int = CACHE_BYTES) -> None:
        self.max_bytes = max_bytes
        self._build = threading.Lock()
        self._lock = threading.Lock()
        self._kept: OrderedDict[Hashable, bytes] = OrderedDict()
        self._held = 0

    def build(self, make: Callable[[], bytes]) -> bytes:
        """``make()`` while no other answer is being built."""
        with self._build:
            return make()

    def kept(self, key: Hashable, make: Callable[[], bytes]) -> bytes:
        """The answer kept under ``key`` (a finished job's: it never changes), built by ``make()`` if need be."""
        with self._lock:
            if key in self._kept:
                self._kept.move_to_end(key)
                return self._kept[key]
        with self._build:
            with self._lock:  # built by another request while this one waited
                if key in self._kept:
                    return self._kept[key]
            data = make()
        with self._lock:
            if len(data) <= self.max_bytes and key not in self._kept:
                self._kept[key] = data
                self._held += len(data)
                while self._held > self.max_bytes:
                    _, old = self._kept.popitem(last=False)
                    self._held -= len(old)
        return data


def documents_of(request: Request) -> PlanDocuments:
    """The app's large answers (created on first use: the app factory needs no change)."""
    return app_object(request, "plan_documents", PlanDocuments)
