"""``/api/scenarios``: scenarios users save (SQLite, see ``app/store.py``).

Ids are chosen by the server (``POST`` answers 201 with the id and a ``Location``); names are free text and
need not be unique. A scenario is checked on every save (422 as for planning, including the service's limits
and the method), and stored in canonical form; ``PUT`` replaces an existing one.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Response

from ..convert import saved_to_dict, scenario_document, scenario_from_request
from ..deps import CatalogDep, ServiceDep, StoreDep
from ..models import MessageOut, SavedScenarioOut, SavedScenarioSummaryOut, ScenarioIn

router = APIRouter(tags=["scenarios"])
NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"model": MessageOut, "description": "no such saved scenario"}}


def _checked(body: ScenarioIn, service: ServiceDep, catalog: CatalogDep) -> dict[str, Any]:
    scenario = scenario_from_request(body, service.settings, catalog.dirs)
    service.check(scenario)
    return scenario_document(scenario)


@router.post(
    "/scenarios",
    status_code=201,
    operation_id="create_scenario",
    response_model=SavedScenarioOut,
    summary="Save a scenario",
)
def create(
    body: ScenarioIn,
    response: Response,
    store: StoreDep,
    service: ServiceDep,
    catalog: CatalogDep,
) -> dict[str, Any]:
    saved = store.create(_checked(body, service, catalog))
    response.headers["Location"] = f"/api/scenarios/{saved.id}"
    return saved_to_dict(saved)


@router.get("/scenarios", operation_id="list_scenarios", response_model=list[SavedScenarioSummaryOut], summary="Saved")
def list_saved(store: StoreDep) -> list[dict[str, Any]]:
    return [saved_to_dict(s) for s in store.list()]


@router.get(
    "/scenarios/{scenario_id}",
    operation_id="get_scenario",
    response_model=SavedScenarioOut,
    responses=NOT_FOUND,
    summary="A saved scenario",
)
def get_saved(scenario_id: str, store: StoreDep) -> dict[str, Any]:
    return saved_to_dict(store.get(scenario_id))


@router.put(
    "/scenarios/{scenario_id}",
    operation_id="replace_scenario",
    response_model=SavedScenarioOut,
    responses=NOT_FOUND,
    summary="Replace a saved scenario",
)
def replace(
    scenario_id: str,
    body: ScenarioIn,
    store: StoreDep,
    service: ServiceDep,
    catalog: CatalogDep,
) -> dict[str, Any]:
    store.get(scenario_id)  # an unknown id is a 404 before the scenario is checked
    return saved_to_dict(store.replace(scenario_id, _checked(body, service, catalog)))


@router.delete(
    "/scenarios/{scenario_id}",
    status_code=204,
    operation_id="delete_scenario",
    responses=NOT_FOUND,
    summary="Delete a saved scenario",
)
def delete(scenario_id: str, store: StoreDep) -> Response:
    store.delete(scenario_id)
    return Response(status_code=204)
