"""Plan versions on a job: ``POST /api/plans/{id}/events`` repairs the newest version from time t (a new
version, planned as a job of the service: progress, cancel and limits as any job), ``GET /api/plans/{id}``
(in :mod:`.plans`) shows the newest version or ``?version=k``, and ``GET /api/plans/{id}/stream`` is a
Server-Sent Events stream of progress and new versions, so a fleet manager need not poll.

Version 0 is the job ``POST /api/plans`` created; version k is a repair (:class:`planner.replan.RepairJob`)
of version k-1's plan with the events posted, its scenario the one that plan solves
(:func:`planner.replan.scenario_after`).

Concurrent posts on one plan are serialised: reading the newest version, checking that it is a solved plan,
and creating the next version are one step under the plan's lock (:meth:`PlanVersions.writing`), so no post is
ever applied to a version another post has already superseded (three parallel ``remove_robot`` posts made two
versions of version 0, the second without the first's removal). While a new version is being planned the
next post is a ``409`` naming it ("version 1 ... is queued"); a post that says which version its events are
based on (``"version": k``) is a ``409`` naming the newest version once k is no longer the newest. A client
that gets a ``409`` waits for the newest version (``GET /api/plans/{id}``, or the stream), re-reads the fleet,
and posts again.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import json
import threading
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse, StreamingResponse
from pydantic import AfterValidator, BaseModel, Field, Strict
from starlette.concurrency import run_in_threadpool

from planner import InputError, Scenario
from planner.events import Event, events_from_list
from planner.limits import MAX_TIME_S
from planner.replan import FleetState, RepairJob, scenario_after

from ...service import FINAL, Job, JobState, JobView, PlanningService, UnknownJob
from ..convert import job_to_dict
from ..deps import ServiceDep, app_object
from ..documents import documents_of, is_large, plan_document, response
from ..models import MessageOut, free_form_texts

__all__ = ["PlanVersions", "VersionConflict", "router", "versions_of"]

router = APIRouter(tags=["plans"])

KEEPALIVE_S = 15.0


class VersionConflict(InputError):
    """The newest version cannot be repaired (yet): not done, or not solved."""


@dataclass
class _Version:
    job_id: str
    parent_scenario: Scenario | None  # the scenario the repaired plan was of (None for version 0)
    events: tuple[Event, ...]


_STRIPES = 64  # locks that serialise the posts of events, a plan id hashed to one (bounded, whatever the ids)


class PlanVersions:
    """Plan versions per job id (thread-safe), and the listeners of new versions (the streams)."""

    def __init__(self) -> None:
        self._writers = tuple(threading.Lock() for _ in range(_STRIPES))
        self._lock = threading.Lock()
        self._versions: dict[str, list[_Version]] = {}
        self._listeners: dict[str, list[Callable[[int, str], None]]] = {}

    def writing(self, plan_id: str) -> threading.Lock:
        """The lock held while a new version of ``plan_id`` is checked and created (see the module docstring)."""
        return self._writers[hash(plan_id) % _STRIPES]

    def chain(self, service: PlanningService, plan_id: str) -> list[_Version]:
        with self._lock:
            if plan_id in self._versions:
                return list(self._versions[plan_id])
        service.get(plan_id)  # UnknownJob unless it is a job of the service
        return [_Version(plan_id, None, ())]

    def job_id(self, service: PlanningService, plan_id: str, version: int | None) -> tuple[int, str]:
        chain = self.chain(service, plan_id)
        k = len(chain) - 1 if version is None else version
        if not 0 <= k < len(chain):
            raise InputError(f"plan {plan_id!r} has versions 0..{len(chain) - 1}, not {version}", field="version")
        return k, chain[k].job_id

    def scenario_of(self, service: PlanningService, plan_id: str, k: int) -> Scenario:
        """The scenario version k's plan solves (k: the newest version; older ones keep no scenario)."""
        chain = self.chain(service, plan_id)
        if k != len(chain) - 1:
            raise ValueError(f"only the newest version ({len(chain) - 1}) of plan {plan_id!r} keeps its scenario")
        v = chain[k]
        job = service.get(v.job_id)
        if v.parent_scenario is None:
            return job.scenario
        return scenario_after(v.parent_scenario, v.events, job.view().result)

    def add(self, plan_id: str, version: _Version, service: PlanningService | None = None) -> int:
        """Append a version. Only the newest is ever repaired, so the one before it lets its scenario go; and
        chains whose newest job ``service`` no longer knows (past its TTL) are dropped: what is kept stays
        bounded by the service's own job history."""
        with self._lock:
            chain = self._versions.setdefault(plan_id, [_Version(plan_id, None, ())])
            if len(chain) > 1:
                chain[-1] = dataclasses.replace(chain[-1], parent_scenario=None, events=())
            chain.append(version)
            k = len(chain) - 1
            listeners = list(self._listeners.get(plan_id, ()))
            if service is not None:
                known = {v.id for v in service.jobs()}
                for other in [pid for pid, c in self._versions.items() if c[-1].job_id not in known]:
                    del self._versions[other]
        for fn in listeners:
            fn(k, version.job_id)
        return k

    def listen(self, plan_id: str, fn: Callable[[int, str], None]) -> Callable[[], None]:
        with self._lock:
            self._listeners.setdefault(plan_id, []).append(fn)

        def stop() -> None:
            with self._lock, contextlib.suppress(ValueError):
                self._listeners.get(plan_id, []).remove(fn)

        return stop


def versions_of(request: Request) -> PlanVersions:
    """The app's plan versions (created on first use: the app factory needs no change)."""
    return app_object(request, "plan_versions", PlanVersions)


class EventsIn(BaseModel):
    t: Annotated[float, Strict()] = Field(
        ge=0,
        le=MAX_TIME_S,
        allow_inf_nan=False,
        description="the time (s) from which the plan is repaired; it is kept up to t (a JSON number)",
    )
    version: Annotated[int, Strict()] | None = Field(
        None,
        ge=0,
        le=2**31,
        description="the version the events are based on (optional): once a newer version exists, the post is a "
        "409 naming it",
    )
    events: Annotated[list[dict[str, Any]], AfterValidator(free_form_texts)] = Field(
        max_length=10_000,
        description="events, each with a `kind`: block_cells / free_cells / sensed (`cells`: [[row, col], ...]), "
        "set_goal (`robot`, `goal`: [x, y]), delay (`robot`, `duration` s), stop (`robot`), "
        "add_robot (`robot`: {id, start, goal, radius?, speed?}), remove_robot (`robot`)",
    )


class VersionCreatedOut(BaseModel):
    id: str
    version: int


def _submit_repair(service: PlanningService, versions: PlanVersions, plan_id: str, body: EventsIn) -> int:
    events = events_from_list(body.events)
    with versions.writing(plan_id):  # the newest version read, checked and superseded in one step
        k, job_id = versions.job_id(service, plan_id, None)
        if body.version is not None and body.version != k:
            raise VersionConflict(
                f"the events are based on version {body.version} of plan {plan_id!r}, but its newest version is {k}"
            )
        view = service.get(job_id).view()
        if view.state is not JobState.DONE or view.result is None or not view.result.solved:
            state = view.result.status.value if view.state is JobState.DONE and view.result else view.state.value
            raise VersionConflict(f"version {k} of plan {plan_id!r} is {state}: only a solved plan can be repaired")
        scenario = versions.scenario_of(service, plan_id, k)
        FleetState(scenario, view.result).check(float(body.t), events)  # bad events: 422 now, not a failed job
        repair = RepairJob(scenario, view.result, float(body.t), events)
        job = service.submit(scenario, view.method, time_limit_s=view.time_limit_s or None, repair=repair)
        return versions.add(plan_id, _Version(job.id, scenario, events), service)


@router.post(
    "/plans/{plan_id}/events",
    status_code=202,
    operation_id="post_plan_events",
    response_model=VersionCreatedOut,
    responses={
        404: {"model": MessageOut, "description": "no such plan"},
        409: {
            "model": MessageOut,
            "description": "the newest version is not a solved plan (yet), or the events are based on an older "
            "version (`version`); the message names the newest version",
        },
    },
    summary="Repair the plan from time t after events: a new version",
)
def post_events(plan_id: str, body: EventsIn, request: Request, response: Response, service: ServiceDep) -> Any:
    """The new version is planned as a job; poll `GET /api/plans/{id}` (the newest version) or subscribe to
    `GET /api/plans/{id}/stream`. The repaired plan keeps the old trajectories up to t."""
    try:
        k = _submit_repair(service, versions_of(request), plan_id, body)
    except VersionConflict as exc:
        return JSONResponse({"detail": str(exc)}, status_code=409)
    response.headers["Location"] = f"/api/plans/{plan_id}?version={k}"
    return {"id": plan_id, "version": k}


def version_view(request: Request, service: PlanningService, plan_id: str, version: int | None, **kw: Any) -> dict:
    """``GET /api/plans/{id}``'s body for a version (used by :mod:`.plans`)."""
    k, job_id = versions_of(request).job_id(service, plan_id, version)
    return _versioned(job_to_dict(service.get(job_id).view(), **kw), plan_id, k, job_id)


def version_answer(
    request: Request, service: PlanningService, plan_id: str, version: int | None, *, diagnostics: bool = False
) -> dict | Response:
    """``GET /api/plans/{id}``'s answer: :func:`version_view`, or, for a finished large plan, its bytes written
    once and kept (``app/api/documents.py``)."""
    k, job_id = versions_of(request).job_id(service, plan_id, version)
    view = service.get(job_id).view()
    if view.state is not JobState.DONE or not is_large(view.result) or view.result is None:
        return _versioned(job_to_dict(view, diagnostics=diagnostics), plan_id, k, job_id)
    result = view.result
    around = _versioned(job_to_dict(dataclasses.replace(view, result=None)), plan_id, k, job_id)
    data = documents_of(request).kept(
        (job_id, plan_id, k, diagnostics), lambda: plan_document(result, diagnostics=diagnostics, around=around)
    )
    return response(data)


def _versioned(out: dict, plan_id: str, k: int, job_id: str) -> dict:
    out["id"] = plan_id
    out["version"] = k
    if job_id != plan_id:
        out["job"] = job_id
    return out


@router.get(
    "/plans/{plan_id}/stream",
    operation_id="stream_plan",
    responses={200: {"content": {"text/event-stream": {}}}, 404: {"model": MessageOut, "description": "no such plan"}},
    summary="Server-Sent Events: progress and new versions of a plan",
)
async def stream(plan_id: str, request: Request, service: ServiceDep) -> StreamingResponse:
    """Events: `version` (a new version was posted: `{"version", "job"}`), `progress`
    (`{"version", "status", "progress"}`), `done` (a version is final: `{"version", "status", "plan_status"}`).
    The first events describe the newest version as it is now. Comment lines keep the connection alive."""
    versions = versions_of(request)
    k, job_id = await run_in_threadpool(versions.job_id, service, plan_id, None)
    return StreamingResponse(
        _events(request, service, versions, plan_id, k, job_id),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


async def _events(
    request: Request, service: PlanningService, versions: PlanVersions, plan_id: str, k: int, job_id: str
) -> AsyncIterator[str]:
    loop = asyncio.get_running_loop()
    q: asyncio.Queue[tuple[str, dict]] = asyncio.Queue()

    def put(kind: str, data: dict) -> None:
        with contextlib.suppress(RuntimeError):  # the loop may be gone
            loop.call_soon_threadsafe(q.put_nowait, (kind, data))

    followed: list[tuple[Job, Callable[[JobView], None]]] = []

    def follow(version: int, jid: str) -> None:
        try:
            job = service.get(jid)
        except UnknownJob:
            return

        def on_view(view: JobView, version: int = version) -> None:
            put(*_job_event(version, view))

        job.add_listener(on_view)
        followed.append((job, on_view))
        put(*_job_event(version, job.view()))

    def on_version(version: int, jid: str) -> None:
        put("version", {"version": version, "job": jid})
        follow(version, jid)

    stop = versions.listen(plan_id, on_version)
    try:
        follow(k, job_id)
        while True:
            if await request.is_disconnected():
                return
            try:
                kind, data = await asyncio.wait_for(q.get(), KEEPALIVE_S)
            except TimeoutError:
                yield ": keep-alive\n\n"
                continue
            yield f"event: {kind}\ndata: {json.dumps(data)}\n\n"
    finally:
        stop()
        for job, fn in followed:
            job.remove_listener(fn)


def _job_event(version: int, view: JobView) -> tuple[str, dict]:
    if view.state in FINAL:
        plan_status = view.result.status.value if view.result is not None else None
        return "done", {"version": version, "status": view.state.value, "plan_status": plan_status}
    return "progress", {"version": version, "status": view.state.value, "progress": view.progress}
