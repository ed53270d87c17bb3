"""``GET /api/health``: the service answers, and how busy it is."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter

from ..deps import ServiceDep
from ..models import HealthOut

router = APIRouter(tags=["health"])


@router.get("/health", operation_id="health", response_model=HealthOut, summary="Liveness and load")
def health(service: ServiceDep) -> dict[str, Any]:
    return {"status": "ok", **service.load}
