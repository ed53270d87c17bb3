"""The REST API's app factory: :func:`create_app` builds the FastAPI app, its routers and error handlers.

The lifespan opens the saved-scenario store (SQLite), scans the map catalog, starts the
:class:`~app.service.PlanningService` (local worker processes, or a Dask cluster when ``dask_scheduler`` is
set) unless one is given, and starts the visualiser's scene if a ``scene_factory`` is given; it closes them
in reverse order on shutdown. Nothing is built at import.
"""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from typing import Any, Protocol
from urllib.parse import urlencode

from fastapi import FastAPI, Request
from fastapi.middleware.cors import CORSMiddleware
from fastapi.responses import RedirectResponse
from fastapi_offline import FastAPIOffline
from starlette.concurrency import run_in_threadpool

from planner import Registry, default_registry

from ..catalog import MapCatalog, catalog_dirs
from ..service import PlanningService
from ..settings import Settings
from ..store import ScenarioStore
from .errors import install_handlers
from .limits import BodyLimit
from .routers import health, maps, methods, plan, plans, repairs, scenarios
from .security import OPEN_PATHS, HostCheck, SecurityHeaders, TokenAuth, bearer_token, token_matches

__all__ = ["Scene", "SceneFactory", "create_app"]

log = logging.getLogger(__name__)

API_VERSION = "1.0.0"
DESCRIPTION = """Multi-robot motion planning as a service (fleetplan).

Scenario and plan JSON follow fleetplan's interface contract: positions in metres in the world frame, times in
seconds. Small problems plan synchronously (`POST /api/plan`); larger ones run as jobs (`POST /api/plans`, then
poll `GET /api/plans/{id}`). Bad input is a `422` whose `detail[].loc` names the field (and `robot` the robot);
a full queue is a `429` with `Retry-After`; a body over the server's `max_body_bytes` is a `413`, and a body
that finds `max_inflight_body_bytes` taken by others for 10 s a `429` with `Retry-After`. A server with a token
(`FLEETPLAN_TOKEN`) wants `Authorization: Bearer <token>` on every `/api` call but `/api/health` (`401`
otherwise).
"""


class Scene(Protocol):
    """What the visualiser's scene gives the API: where it is, and how to stop it."""

    url: str

    def close(self) -> None: ...


SceneFactory = Callable[[PlanningService, Settings], Scene]


def _start_service(settings: Settings, make_registry: Callable[[], Registry]) -> PlanningService:
    pool = None
    if settings.dask_scheduler:
        from ..dask_backend import DaskPool  # optional dependency: only when asked for

        pool = DaskPool.connect(settings.dask_scheduler, settings.workers, make_registry=make_registry)
    return PlanningService(settings, make_registry=make_registry, pool=pool).start()


def create_app(
    settings: Settings | None = None,
    *,
    service: PlanningService | None = None,
    scene_factory: SceneFactory | None = None,
    make_registry: Callable[[], Registry] = default_registry,
) -> FastAPI:
    """The REST API. ``service``: an already started PlanningService to use (the caller stops it); otherwise
    the app starts its own from ``settings`` and ``make_registry``. ``scene_factory(service, settings)``
    starts the 3D scene (``GET /`` then redirects there).

    Planning limits are the service's settings; ``settings`` (default: the given service's, else from the
    environment) also sets the database path, the map folders and the synchronous wait.
    """
    if settings is None:
        settings = service.settings if service is not None else Settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = ScenarioStore(
            settings.db_path, max_count=settings.max_saved_scenarios, max_bytes=settings.max_saved_bytes
        )
        svc = service
        scene: Scene | None = None
        try:
            app.state.settings = settings
            app.state.store = store
            app.state.catalog = await run_in_threadpool(MapCatalog, catalog_dirs(settings.map_dirs))
            if svc is None:
                svc = await run_in_threadpool(_start_service, settings, make_registry)
            app.state.service = svc
            scene = scene_factory(svc, settings) if scene_factory is not None else None
            app.state.scene = scene
            yield
        finally:
            if scene is not None:
                scene.close()
            if service is None and svc is not None:
                await run_in_threadpool(svc.stop)
            store.close()

    app = FastAPIOffline(  # FastAPI with Swagger UI and ReDoc served from the package's files, not a CDN
        title="fleetplan",
        version=API_VERSION,
        description=DESCRIPTION,
        lifespan=lifespan,
        openapi_tags=[
            {"name": "plan", "description": "plan synchronously"},
            {"name": "plans", "description": "planning jobs: queue, poll, cancel"},
            {"name": "scenarios", "description": "scenarios saved on the server"},
            {"name": "maps", "description": "the shipped maps and scenarios"},
            {"name": "methods", "description": "the planning methods"},
            {"name": "health", "description": "liveness and load"},
        ],
        # the body cap answers any route before the route runs (app/api/limits.py)
        responses={
            413: {"description": "the request body is larger than the server's max_body_bytes"},
            429: {"description": "too many bodies are being read at once (max_inflight_body_bytes); Retry-After"},
        },
    )
    install_handlers(app)
    for module in (health, methods, maps, plan, plans, repairs, scenarios):
        app.include_router(module.router, prefix="/api")
    _install_middleware(app, settings)
    token = settings.token_value()
    if token is not None:
        _document_bearer(app)

    @app.get("/", include_in_schema=False)
    def root(request: Request) -> Any:
        """To the scene; with the token (``?token=`` or a bearer header), to the scene's URL that carries it."""
        scene = getattr(request.app.state, "scene", None)
        if scene is None:
            return RedirectResponse("/docs", status_code=307)
        given = request.query_params.get("token") or bearer_token(request.scope["headers"])
        url = scene.url
        if token is not None and token_matches(given, token):
            url = f"{url.rstrip('/')}/?{urlencode({'token': token})}"  # the scene sets its cookie from it
        return RedirectResponse(url, status_code=307)

    return app


def _install_middleware(app: FastAPI, settings: Settings) -> None:
    """Outermost first: security headers, the Host check, CORS (only if configured), the token, the body cap."""
    app.add_middleware(
        BodyLimit,
        max_bytes=settings.max_body_bytes,
        budget_bytes=settings.max_inflight_body_bytes,
        retry_after_s=settings.retry_after_s,
    )
    token = settings.token_value()
    if token is not None:
        app.add_middleware(TokenAuth, token=token)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(settings.cors_origins),
            allow_methods=["GET", "POST", "PUT", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
            expose_headers=["Location", "Retry-After"],
        )
    app.add_middleware(HostCheck, rule=settings.host_rule())
    app.add_middleware(SecurityHeaders)


def _document_bearer(app: FastAPI) -> None:
    """The bearer scheme in the OpenAPI schema, so Swagger UI's "Authorize" sends the token; every operation that
    needs it documents its ``401``, and the open ones (``/api/health``) need no security."""
    make = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = make()
            schema.setdefault("components", {})["securitySchemes"] = {"bearer": {"type": "http", "scheme": "bearer"}}
            schema["security"] = [{"bearer": []}]
            message = {"$ref": "#/components/schemas/MessageOut"}
            for path, operations in schema.get("paths", {}).items():
                for op in operations.values():
                    if not isinstance(op, dict) or "responses" not in op:
                        continue
                    if path in OPEN_PATHS or not path.startswith("/api"):
                        op["security"] = []
                    else:
                        op["responses"]["401"] = {
                            "description": "missing or wrong API token (send Authorization: Bearer <token>)",
                            "headers": {"WWW-Authenticate": {"schema": {"type": "string"}}},
                            "content": {"application/json": {"schema": message}},
                        }
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
