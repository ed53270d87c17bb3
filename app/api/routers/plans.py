"""``/api/plans``: planning jobs. ``POST`` queues one (202), ``GET /{id}`` polls it (status, progress, plan),
``DELETE /{id}`` cancels it; ``GET`` lists the jobs the service remembers (``job_history``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from ...service import CANCEL_GRACE_S
from ..convert import job_to_dict, scenario_from_request
from ..deps import CatalogDep, ServiceDep
from ..jobs import wait_final
from ..models import JobCreatedOut, JobOut, JobSummaryOut, MessageOut, ScenarioIn
from .repairs import version_answer, version_view, versions_of

router = APIRouter(tags=["plans"])

_RETRY = {"Retry-After": {"description": "seconds to wait before trying again", "schema": {"type": "integer"}}}
BUSY: dict[int | str, dict[str, Any]] = {
    429: {"model": MessageOut, "description": "too much work queued", "headers": _RETRY},
    503: {"model": MessageOut, "description": "the service cannot plan now", "headers": _RETRY},
}
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": MessageOut, "description": "no such job"}}


@router.post(
    "/plans",
    status_code=202,
    operation_id="submit_plan_job",
    response_model=JobCreatedOut,
    responses=BUSY,
    summary="Queue a planning job",
)
def submit(body: ScenarioIn, response: Response, service: ServiceDep, catalog: CatalogDep) -> dict[str, Any]:
    """A job id to poll with `GET /api/plans/{id}` (also in the `Location` header)."""
    job = service.submit(scenario_from_request(body, service.settings, catalog.dirs))
    response.headers["Location"] = f"/api/plans/{job.id}"
    return {"id": job.id, "status": job.view().state.value}


@router.get("/plans", operation_id="list_plan_jobs", response_model=list[JobSummaryOut], summary="Known jobs")
def list_jobs(service: ServiceDep) -> list[dict[str, Any]]:
    return [job_to_dict(v, plan=False) for v in service.jobs()]


@router.get(
    "/plans/{job_id}",
    operation_id="get_plan_job",
    response_model=JobOut,
    response_model_exclude_unset=True,
    responses=NOT_FOUND,
    summary="A job's status, progress and (once done) plan",
)
def get_job(
    job_id: str, request: Request, service: ServiceDep, diagnostics: bool = False, version: int | None = None
) -> Any:
    """The newest version of the plan (see `POST /api/plans/{id}/events`), or `?version=k`."""
    return version_answer(request, service, job_id, version, diagnostics=diagnostics)


@router.delete(
    "/plans/{job_id}",
    operation_id="cancel_plan_job",
    response_model=JobOut,
    response_model_exclude_unset=True,
    responses=NOT_FOUND,
    summary="Cancel a queued or running job",
)
async def cancel_job(job_id: str, request: Request, service: ServiceDep) -> dict[str, Any]:
    """The job after the cancel: `cancelled` once it stopped (a finished job stays as it was). On a plan with
    versions (`POST /api/plans/{id}/events`) it cancels the newest version's job."""
    _, newest = await run_in_threadpool(versions_of(request).job_id, service, job_id, None)
    job = await run_in_threadpool(service.get, newest)
    await run_in_threadpool(service.cancel, newest)
    await wait_final(job, CANCEL_GRACE_S + 1.0)  # a running job stops by itself or is killed after the grace
    return await run_in_threadpool(version_view, request, service, job_id, None)
