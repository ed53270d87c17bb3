"""Dependencies of the routes, as ``Annotated`` aliases; the objects live on ``app.state`` (set by the lifespan)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from ..catalog import MapCatalog
from ..service import PlanningService
from ..settings import Settings
from ..store import ScenarioStore

__all__ = ["CatalogDep", "ServiceDep", "SettingsDep", "StoreDep"]


def _service(request: Request) -> PlanningService:
    return request.app.state.service


def _settings(request: Request) -> Settings:
    return request.app.state.settings


def _store(request: Request) -> ScenarioStore:
    return request.app.state.store


def _catalog(request: Request) -> MapCatalog:
    return request.app.state.catalog


ServiceDep = Annotated[PlanningService, Depends(_service)]
SettingsDep = Annotated[Settings, Depends(_settings)]
StoreDep = Annotated[ScenarioStore, Depends(_store)]
CatalogDep = Annotated[MapCatalog, Depends(_catalog)]
