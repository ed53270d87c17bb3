"""Fixtures of the REST API tests: one planning service (2 worker processes, a queue of 2, small limits) for
the whole session, apps built on it around a fresh SQLite file, and a live uvicorn server on the loopback."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.api.serving import serve_in_thread
from app.service import PlanningService
from app.settings import Settings

from ..slow_methods import make_registry

LIMITS = {"max_cells": 2000, "max_robots": 10, "max_time_limit_s": 5.0}


def service_settings(**changes) -> Settings:
    return Settings(workers=2, queue_size=2, retry_after_s=3, **{**LIMITS, **changes})


@pytest.fixture(scope="session")
def service() -> Iterator[PlanningService]:
    with PlanningService(service_settings(), make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300), "the workers did not warm up"
        yield svc


@pytest.fixture
def settings(tmp_path, service) -> Settings:
    return service.settings.model_copy(update={"db_path": tmp_path / "scenarios.sqlite3"})


@pytest.fixture
def client(settings, service) -> Iterator[TestClient]:
    with TestClient(create_app(settings, service=service), base_url="http://127.0.0.1") as c:
        yield c
    idle(service)


def idle(service: PlanningService, timeout: float = 10.0) -> None:
    """Cancel what a test left behind and wait for the pool to be free again."""
    for view in service.jobs():
        if not service.get(view.id).final:
            service.cancel(view.id)
    t0 = time.monotonic()
    while service.load["running"] or service.load["queued"]:
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"the service did not become idle: {service.load}")
        time.sleep(0.02)


def live_server(app):
    """``app`` served by uvicorn on the loopback (a free port); a context manager yielding the base URL."""
    return serve_in_thread(app)


def with_value(doc: dict, path: list, value) -> dict:
    """A deep copy of the JSON document ``doc`` with ``value`` at ``path`` (keys and list indices)."""
    out = json.loads(json.dumps(doc))
    target = out
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return out


def tiny(method: str = "independent", **changes) -> dict:
    """A 3 × 6 corridor scenario with one robot that plans in milliseconds."""
    doc = {
        "name": "tiny",
        "map": {"rows": ["......", "......", "......"]},
        "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}],
        "method": method,
    }
    return {**doc, **changes}
