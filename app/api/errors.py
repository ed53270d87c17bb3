"""Exceptions → HTTP responses, in one place.

- bad input → ``422`` in FastAPI's shape, ``{"detail": [{"loc": [...], "msg": ..., "type": ...}]}``: the body's
  ``loc`` names the field (``["body", "robots", 1, "start"]``) and, for a robot's field, ``"robot"`` gives the
  robot's id. Pydantic's errors (malformed JSON, wrong types, NaN) and the planner's
  :class:`~planner.InputError` / :class:`~planner.ScenarioError` (``.field``, ``.robot``) both come out so.
- an unknown job, saved scenario or map → ``404``;
- a full queue → ``429`` with ``Retry-After``; a service that is stopping → ``503`` with ``Retry-After``;
- anything else is a bug: logged with its traceback, and a ``500``.
"""

from __future__ import annotations

import logging
import math
import re
from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException

from planner import InputError, ScenarioError
from planner.result import to_jsonable

from ..errors import NotFound
from ..service import QueueFull, ServiceUnavailable

__all__ = ["field_loc", "install_handlers"]

log = logging.getLogger(__name__)

_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def field_loc(field: str | None) -> list[str | int]:
    """``"robots[1].start"`` → ``["body", "robots", 1, "start"]``."""
    loc: list[str | int] = ["body"]
    for name, index in _PART.findall(field or ""):
        loc.append(int(index) if index else name)
    return loc


def _robot_at(body: Any, loc: tuple | list) -> str | None:
    """The id of the robot a pydantic error location points into, if the body names one there."""
    parts = list(loc)
    if len(parts) >= 3 and parts[0] == "body" and parts[1] == "robots" and isinstance(parts[2], int):
        robots = body.get("robots") if isinstance(body, Mapping) else None
        if isinstance(robots, list) and 0 <= parts[2] < len(robots) and isinstance(robots[parts[2]], Mapping):
            rid = robots[parts[2]].get("id")
            return rid if isinstance(rid, str) else None
    return None


def _clean(error: Mapping[str, Any], body: Any) -> dict[str, Any]:
    """A pydantic error made JSON-safe: no echo of large inputs, no non-finite numbers, no exception objects."""
    out: dict[str, Any] = {"loc": list(error.get("loc", ())), "msg": str(error.get("msg", "")), "type": error["type"]}
    value = error.get("input")
    if isinstance(value, float) and not math.isfinite(value):
        out["input"] = str(value)  # JSON has no NaN
    elif value is None or isinstance(value, int | float) or (isinstance(value, str) and len(value) <= 200):
        out["input"] = value  # scalars only: a whole body is not echoed back
    if "ctx" in error:
        out["ctx"] = {k: v if isinstance(v, int | float | str) else str(v) for k, v in error["ctx"].items()}
    robot = _robot_at(body, out["loc"])
    if robot is not None:
        out["robot"] = robot
    return to_jsonable(out)


async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    body = getattr(exc, "body", None)
    return JSONResponse({"detail": [_clean(e, body) for e in exc.errors()]}, status_code=422)


async def _http_error(request: Request, exc: HTTPException) -> Response:
    """FastAPI answers 400 for a body it cannot even decode (not UTF-8, nested too deep): malformed JSON, so a
    422 like the others; every other HTTPException as FastAPI would."""
    if exc.status_code == 400 and exc.__cause__ is not None:
        cause = exc.__cause__.__class__.__name__
        item = {"loc": ["body"], "msg": f"the body is not valid JSON ({cause})", "type": "json_invalid"}
        return JSONResponse({"detail": [item]}, status_code=422)
    return await http_exception_handler(request, exc)


async def _input_error(request: Request, exc: InputError) -> JSONResponse:
    item: dict[str, Any] = {
        "loc": field_loc(exc.field),
        "msg": exc.message,
        "type": "scenario_error" if isinstance(exc, ScenarioError) else "input_error",
    }
    robot = getattr(exc, "robot", None)
    if robot is not None:
        item["robot"] = robot
    return JSONResponse({"detail": [item]}, status_code=422)


async def _not_found(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse({"detail": str(exc)}, status_code=404)


async def _busy(request: Request, exc: QueueFull | ServiceUnavailable) -> JSONResponse:
    status = 429 if isinstance(exc, QueueFull) else 503
    retry = str(max(1, math.ceil(exc.retry_after)))
    return JSONResponse({"detail": str(exc)}, status_code=status, headers={"Retry-After": retry})


async def _bug(request: Request, exc: Exception) -> JSONResponse:
    log.error("internal error on %s %s", request.method, request.url.path, exc_info=exc)
    return JSONResponse({"detail": f"internal error: {exc.__class__.__name__}"}, status_code=500)


def install_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(HTTPException, _http_error)
    app.add_exception_handler(InputError, _input_error)
    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(QueueFull, _busy)
    app.add_exception_handler(ServiceUnavailable, _busy)
    app.add_exception_handler(Exception, _bug)
