"""``GET /api/maps``: the shipped maps and scenarios; ``GET /api/maps/{name}``: one of them."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ..deps import CatalogDep
from ..models import CatalogEntryOut, CatalogItemOut, MessageOut

router = APIRouter(tags=["maps"])


@router.get("/maps", operation_id="list_maps", response_model=list[CatalogEntryOut], summary="Shipped maps")
def list_maps(catalog: CatalogDep) -> list[dict[str, Any]]:
    return [e.summary() for e in catalog.entries()]


@router.get(
    "/maps/{name}",
    operation_id="get_map",
    response_model=CatalogItemOut,
    responses={404: {"model": MessageOut}},
    summary="A shipped scenario's JSON, or a map's description",
)
def get_map(name: str, catalog: CatalogDep) -> dict[str, Any]:
    entry = catalog.get(name)
    return {**entry.summary(), **entry.detail}
