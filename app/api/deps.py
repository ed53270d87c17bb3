"""Dependencies of the routes, as ``Annotated`` aliases; the objects live on ``app.state`` (set by the lifespan)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Annotated, TypeVar

from fastapi import Depends, Request

from ..catalog import MapCatalog
from ..service import PlanningService
from ..settings import Settings
from ..store import ScenarioStore

__all__ = ["CatalogDep", "ServiceDep", "SettingsDep", "StoreDep", "app_object"]

T = TypeVar("T")
_CREATE = threading.Lock()


def app_object(request: Request, name: str, make: Callable[[], T]) -> T:
    """``app.state.<name>``, made by ``make()`` on first use (once, under a lock): app-wide objects that the
    app factory and the lifespan need not know about."""
    state = request.app.state
    with _CREATE:
        if getattr(state, name, None) is None:
            setattr(state, name, make())
    return getattr(state, name)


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
