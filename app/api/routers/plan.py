"""``POST /api/plan``: plan a scenario and answer with the plan JSON, synchronously.

The request becomes a job on the same bounded pool and queue as ``POST /api/plans``; the handler awaits it
(never blocking the event loop) for at most the time after which its worker would be killed (the capped
time limit plus max(10 %, ``stop_grace_s``)) plus ``sync_wait_slack_s``.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from ...service import JobState, ServiceUnavailable
from ..convert import plan_to_dict, scenario_from_request
from ..deps import CatalogDep, ServiceDep, SettingsDep
from ..documents import documents_of, is_large, plan_document, response
from ..jobs import wait_final
from ..models import PlanOut, ScenarioIn
from .plans import BUSY

router = APIRouter(tags=["plan"])
log = logging.getLogger(__name__)


@router.post(
    "/plan",
    operation_id="plan",
    response_model=PlanOut,
    response_model_exclude_unset=True,
    responses={**BUSY, 500: {"description": "the planner failed (a bug)"}},
    summary="Plan a scenario and return the plan (small problems)",
)
async def plan(
    body: ScenarioIn,
    request: Request,
    service: ServiceDep,
    settings: SettingsDep,
    catalog: CatalogDep,
    diagnostics: bool = False,
) -> Any:
    """The plan JSON, whatever its status (`solved`, `infeasible`, `unsolved` or `timeout`): a plan that cannot be
    made is an answer, not an error. The scenario's `time_limit_s` bounds the planning, capped by the server."""
    scenario = await run_in_threadpool(scenario_from_request, body, service.settings, catalog.dirs)
    job = await run_in_threadpool(service.submit, scenario)
    try:
        finished = await wait_final(job, service.kill_after_s(job) + settings.sync_wait_slack_s)
    finally:
        if not job.final:  # the wait timed out, or the client went away: nobody wants the plan any more
            asyncio.get_running_loop().run_in_executor(None, service.cancel, job.id)
    view = job.view()
    if not finished or view.state is JobState.CANCELLED:
        raise ServiceUnavailable(
            "no worker finished the plan in time (the queue is busy)", retry_after=settings.retry_after_s
        )
    if view.state is JobState.FAILED or view.result is None:
        log.error("planning job %s failed: %s", view.id, view.error)
        return JSONResponse({"detail": view.error or "internal error"}, status_code=500)
    result = view.result
    if is_large(result):  # written a chunk at a time, one such answer at a time (app/api/documents.py)
        data = await run_in_threadpool(
            documents_of(request).build, lambda: plan_document(result, diagnostics=diagnostics)
        )
        return response(data)
    return plan_to_dict(result, diagnostics=diagnostics)
