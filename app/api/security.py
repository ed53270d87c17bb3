"""Who may call the API, and the headers every answer carries (ASGI middleware, installed by ``create_app``).

- :class:`HostCheck`: a request whose ``Host`` the server was not started for is a ``400`` before anything else
  runs (DNS rebinding: without a token, the ``make run`` default, a page of another site could otherwise drive
  the API from the operator's browser). Which hosts: :meth:`app.settings.Settings.host_rule`, the rule the
  scene's handshake uses too (loopback names on a loopback host; ``FLEETPLAN_ALLOWED_HOSTS`` otherwise).
- :class:`TokenAuth`: with a token configured (``FLEETPLAN_TOKEN``, required by ``fleetplan serve`` on a
  non-loopback address), every ``/api/...`` request but ``GET /api/health`` needs ``Authorization: Bearer
  <token>``, else ``401`` with ``WWW-Authenticate: Bearer``. The docs and the OpenAPI schema stay open (they
  hold no data). The comparison takes the same time whatever the guess.
- :class:`SecurityHeaders`: ``nosniff``, no framing, no referrer, and a Content-Security-Policy: nothing at all
  for the JSON API, the page's own files for the docs (Swagger UI and ReDoc are served locally).
- CORS is off (browsers refuse cross-origin calls) unless ``cors_origins`` lists origins; then Starlette's
  ``CORSMiddleware`` answers for those only.
"""

from __future__ import annotations

from typing import Any

from ..auth import token_matches
from ..settings import AllowedHosts, host_name
from .errors import send_detail

__all__ = ["OPEN_PATHS", "HostCheck", "SecurityHeaders", "TokenAuth", "bearer_token", "token_matches"]

OPEN_PATHS = frozenset({"/api/health"})

_API_CSP = b"default-src 'none'; frame-ancestors 'none'"
_PAGE_CSP = (
    b"default-src 'self'; script-src 'self' 'unsafe-inline'; style-src 'self' 'unsafe-inline'; "
    b"img-src 'self' data:; worker-src 'self' blob:; frame-ancestors 'none'"
)
_COMMON = [
    (b"x-content-type-options", b"nosniff"),
    (b"x-frame-options", b"DENY"),
    (b"referrer-policy", b"no-referrer"),
    (b"cross-origin-opener-policy", b"same-origin"),
]


def bearer_token(headers: Any) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header in ASGI ``headers`` (``[(name, value)]``)."""
    for name, value in headers:
        if name == b"authorization":
            scheme, _, token = value.decode("latin-1").partition(" ")
            if scheme.lower() == "bearer" and token.strip():
                return token.strip()
    return None


class HostCheck:
    """``400`` for an HTTP request or websocket whose ``Host`` header ``rule`` does not allow (exactly one
    ``Host`` header is needed)."""

    def __init__(self, app: Any, rule: AllowedHosts) -> None:
        self.app = app
        self.rule = rule

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        hosts = [v.decode("latin-1") for n, v in scope.get("headers", ()) if n == b"host"]
        if len(hosts) == 1 and self.rule.allows(hosts[0]):
            await self.app(scope, receive, send)
            return
        if scope["type"] == "websocket":
            await send({"type": "websocket.close", "code": 1008})
            return
        shown = repr((host_name(hosts[0]) or hosts[0])[:80]) if len(hosts) == 1 else f"{len(hosts)} Host headers"
        why = f"this server does not answer to host {shown} (its allowed hosts: FLEETPLAN_ALLOWED_HOSTS)"
        await send_detail(send, 400, why)


class TokenAuth:
    """``401`` for an ``/api/...`` request without the right bearer token (see the module docstring)."""

    def __init__(self, app: Any, token: str) -> None:
        self.app = app
        self.token = token

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http" or not _protected(scope["path"], scope["method"]):
            await self.app(scope, receive, send)
            return
        if token_matches(bearer_token(scope.get("headers", ())), self.token):
            await self.app(scope, receive, send)
            return
        why = "missing or wrong API token: send Authorization: Bearer <token>"
        await send_detail(send, 401, why, ((b"www-authenticate", b'Bearer realm="fleetplan"'),))


def _protected(path: str, method: str) -> bool:
    if method == "OPTIONS":  # CORS preflights carry no credentials; CORSMiddleware (outside) answers them
        return False
    return (path == "/api" or path.startswith("/api/")) and path not in OPEN_PATHS


class SecurityHeaders:
    """Adds the standard security headers to every HTTP answer (see the module docstring)."""

    def __init__(self, app: Any) -> None:
        self.app = app

    async def __call__(self, scope: dict[str, Any], receive: Any, send: Any) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        csp = _API_CSP if scope["path"].startswith("/api") else _PAGE_CSP

        async def send_with_headers(message: dict[str, Any]) -> None:
            if message["type"] == "http.response.start":
                have = {name.lower() for name, _ in message.get("headers", ())}
                extra = [(n, v) for n, v in [*_COMMON, (b"content-security-policy", csp)] if n not in have]
                message = {**message, "headers": [*message.get("headers", ()), *extra]}
            await send(message)

        await self.app(scope, receive, send_with_headers)
