"""``GET /api/methods``: the registry's method names (the same list as ``fleetplan methods``)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException

from ..deps import ServiceDep
from ..models import MessageOut, MethodOut

router = APIRouter(tags=["methods"])


@router.get("/methods", operation_id="list_methods", response_model=list[str], summary="Planning method names")
def list_methods(service: ServiceDep) -> list[str]:
    return service.registry.names()


@router.get(
    "/methods/{name}",
    operation_id="get_method",
    response_model=MethodOut,
    responses={404: {"model": MessageOut}},
    summary="One method's description and robot limit",
)
def get_method(name: str, service: ServiceDep) -> dict[str, Any]:
    if name not in service.registry:
        raise HTTPException(404, f"no planning method {name!r}; GET /api/methods lists them")
    info = service.registry.get(name)
    return {"name": info.name, "description": info.description, "max_robots": info.max_robots}
