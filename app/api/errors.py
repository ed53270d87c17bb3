"""Exceptions → HTTP responses, in one place.

- bad input → ``422`` in FastAPI's shape, ``{"detail": [{"loc": [...], "msg": ..., "type": ...}]}``: the body's
  ``loc`` names the field (``["body", "robots", 1, "start"]``) and, for a robot's field, ``"robot"`` gives the
  robot's id. Pydantic's errors (malformed JSON, wrong types, NaN) and the planner's
  :class:`~planner.InputError` / :class:`~planner.ScenarioError` (``.field``, ``.robot``) both come out so.
- an unknown job, saved scenario or map → ``404``;
- a full queue → ``429`` with ``Retry-After``; a service that is stopping → ``503`` with ``Retry-After``;
- a body over ``max_body_bytes`` → ``413`` (``app/api/limits.py``, before the body is read);
- the saved scenarios' budget: ``max_saved_bytes`` → ``413``, ``max_saved_scenarios`` → ``429``;
- anything else is a bug: logged with its traceback (inputs cut to a few hundred characters), and a ``500``.

Every error answer is made safe before it is encoded (:func:`safe_json`): echoed strings are cut to
:data:`MAX_ECHO` characters and anything UTF-8 cannot encode is escaped, so building the answer cannot fail.
"""

from __future__ import annotations

import json
import logging
import math
import re
import traceback
from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException

from planner import InputError, ScenarioError

from ..errors import NotFound, without_paths
from ..service import QueueFull, ServiceUnavailable
from ..store import StoreFull, TooManyScenarios

__all__ = ["MAX_ECHO", "field_loc", "install_handlers", "safe_json", "send_detail", "short"]

log = logging.getLogger(__name__)

MAX_ECHO = 80  # characters of an input string an error answer echoes
MAX_TEXT = 1000  # characters of any other string (messages) in an error answer
MAX_LOG = 4000  # characters of an exception's text (and traceback) a log record holds

_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def field_loc(field: str | None) -> list[str | int]:
    """``"robots[1].start"`` → ``["body", "robots", 1, "start"]``."""
    loc: list[str | int] = ["body"]
    for name, index in _PART.findall(field or ""):
        loc.append(int(index) if index else name)
    return loc


def short(text: str, limit: int = MAX_ECHO) -> str:
    """``text`` cut to ``limit`` characters (with "…"), with what UTF-8 cannot encode escaped."""
    if len(text) > limit:
        text = text[: limit - 1] + "…"
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        text = text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text


def safe_json(value: Any, *, limit: int = MAX_ECHO) -> Any:
    """``value`` made JSON-safe for an error answer: strings :func:`short`, no non-finite floats, containers
    walked (depth-bounded), anything else as its (short) ``str``."""
    return _safe(value, limit, 0)


def _safe(value: Any, limit: int, depth: int) -> Any:
    if value is None or isinstance(value, bool | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return short(value, limit)
    if depth < 8 and isinstance(value, Mapping):
        return {short(str(k), limit): _safe(v, limit, depth + 1) for k, v in list(value.items())[:50]}
    if depth < 8 and isinstance(value, list | tuple):
        return [_safe(v, limit, depth + 1) for v in list(value)[:50]]
    return short(str(value), limit)


def _error(content: Any, status_code: int, headers: Mapping[str, str] | None = None) -> JSONResponse:
    """Every error answer goes out through here: safe content, so rendering it cannot raise."""
    return JSONResponse(safe_json(content, limit=MAX_TEXT), status_code=status_code, headers=headers)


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
    if value is None or isinstance(value, int | float | str):
        out["input"] = safe_json(value)  # scalars only (strings cut short): a whole body is not echoed back
    if "ctx" in error:
        out["ctx"] = {k: v if isinstance(v, int | float | str) else str(v) for k, v in error["ctx"].items()}
    robot = _robot_at(body, out["loc"])
    if robot is not None:
        out["robot"] = robot
    return safe_json(out, limit=MAX_TEXT)


async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
    body = getattr(exc, "body", None)
    return _error({"detail": [_clean(e, body) for e in exc.errors()[:20]]}, 422)


async def _http_error(request: Request, exc: HTTPException) -> Response:
    """FastAPI answers 400 for a body it cannot even decode (not UTF-8, nested too deep): malformed JSON, so a
    422 like the others; every other HTTPException as FastAPI would."""
    if exc.status_code == 400 and exc.__cause__ is not None:
        cause = exc.__cause__.__class__.__name__
        item = {"loc": ["body"], "msg": f"the body is not valid JSON ({cause})", "type": "json_invalid"}
        return _error({"detail": [item]}, 422)
    if exc.status_code >= 500 or exc.status_code in (204, 304):
        return await http_exception_handler(request, exc)
    return _error({"detail": exc.detail}, exc.status_code, exc.headers)


async def _input_error(request: Request, exc: InputError) -> JSONResponse:
    item: dict[str, Any] = {
        "loc": field_loc(exc.field),
        "msg": without_paths(exc.message),
        "type": "scenario_error" if isinstance(exc, ScenarioError) else "input_error",
    }
    robot = getattr(exc, "robot", None)
    if robot is not None:
        item["robot"] = robot
    return _error({"detail": [item]}, 422)


async def _not_found(request: Request, exc: NotFound) -> JSONResponse:
    return _error({"detail": str(exc)}, 404)


async def _busy(request: Request, exc: QueueFull | ServiceUnavailable) -> JSONResponse:
    status = 429 if isinstance(exc, QueueFull) else 503
    retry = str(max(1, math.ceil(exc.retry_after)))
    return _error({"detail": str(exc)}, status, {"Retry-After": retry})


async def _store_budget(request: Request, exc: StoreFull | TooManyScenarios) -> JSONResponse:
    return _error({"detail": str(exc)}, 413 if isinstance(exc, StoreFull) else 429)


async def _bug(request: Request, exc: Exception) -> JSONResponse:
    """A bug: logged with a bounded traceback (an exception's text may hold a whole input), a fixed answer."""
    text = "".join(traceback.format_exception(exc))
    if len(text) > MAX_LOG:
        text = text[: MAX_LOG // 2] + "\n[... cut ...]\n" + text[-MAX_LOG // 2 :]
    log.error("internal error on %s %s\n%s", request.method, short(request.url.path, 200), short(text, MAX_LOG + 20))
    return JSONResponse({"detail": f"internal error: {exc.__class__.__name__}"}, status_code=500)


def install_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(HTTPException, _http_error)
    app.add_exception_handler(InputError, _input_error)
    app.add_exception_handler(NotFound, _not_found)
    app.add_exception_handler(QueueFull, _busy)
    app.add_exception_handler(ServiceUnavailable, _busy)
    app.add_exception_handler(StoreFull, _store_budget)
    app.add_exception_handler(TooManyScenarios, _store_budget)
    app.add_exception_handler(Exception, _bug)


async def send_detail(send: Any, status: int, detail: str, headers: tuple[tuple[bytes, bytes], ...] = ()) -> None:
    """Answer from ASGI middleware (before FastAPI's handlers run) in the API's error shape, ``{"detail": ...}``,
    with ``headers`` besides the content type and length."""
    body = json.dumps({"detail": detail}).encode()
    head = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()), *headers]
    await send({"type": "http.response.start", "status": status, "headers": head})
    await send({"type": "http.response.body", "body": body})
