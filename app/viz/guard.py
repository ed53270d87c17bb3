"""Who may open the scene's websocket: the one place fleetplan reaches into viser's server (viser 1.1.1).

Anyone who can open the scene's websocket can press its buttons (save a scenario into the store, replan), so
the handshake is checked before viser accepts it:

- ``Origin`` (sent by every browser) must be the scene's own ``http(s)://<Host>``: a page of another site
  cannot drive the scene from the operator's browser. A client without ``Origin`` (a script) passes this check.
- The ``Host`` must be one the server was started for (:meth:`app.settings.Settings.host_rule`, the API's rule
  too): on a loopback-bound scene a loopback name (``127.0.0.1``, ``localhost``, ``[::1]``), so a DNS-rebound
  name pointing at 127.0.0.1 is refused; elsewhere ``FLEETPLAN_ALLOWED_HOSTS``.
- With a token (``FLEETPLAN_TOKEN``) the handshake must carry it: ``?token=`` on the websocket URL, or the
  ``fleetplan_token`` cookie, which the scene sets (``HttpOnly; SameSite=Strict``) when its page is opened as
  ``http://host:port/?token=<token>`` (viser's client opens its websocket without the page's query).

A refusal is an HTTP answer to the handshake (403 or 401), so no websocket is opened and no message is read.
Every page the scene serves also says it may not be framed (no click-jacking of its buttons), may not be
content-sniffed (``nosniff``) and sends no referrer (a URL with ``?token=`` must not leak to another site).

viser builds its ``process_request`` hook inside its server thread and passes it to
``websockets.asyncio.server.serve``; fleetplan wraps that call for viser's module alone (nothing else in the
process is touched) while :func:`guarded_viser_server` constructs a server. The wrapper is installed once, and
checks viser's version: another version must be checked against this hook before it is used.
"""

from __future__ import annotations

import http
import http.cookies
import threading
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs, urlsplit

import viser
import viser.infra._infra as _viser_infra
import websockets.asyncio.server

from app.auth import token_matches
from app.settings import AllowedHosts, Settings
from planner import InputError

__all__ = ["COOKIE", "SceneGuard", "guarded_viser_server"]

VISER_VERSION = "1.1.1"  # the version whose handshake this module wraps (pinned in pyproject.toml)
COOKIE = "fleetplan_token"
_PAGE_HEADERS = (
    ("X-Frame-Options", "DENY"),
    ("Content-Security-Policy", "frame-ancestors 'none'"),
    ("X-Content-Type-Options", "nosniff"),
    ("Referrer-Policy", "no-referrer"),
)
_LOOPBACK = AllowedHosts(frozenset(), False)


@dataclass(frozen=True)
class SceneGuard:
    """The handshake rules of one scene (see the module docstring)."""

    token: str | None = None
    loopback: bool = True
    hosts: AllowedHosts | None = None  # default: loopback names on a loopback scene, any host elsewhere

    @classmethod
    def from_settings(cls, settings: Settings) -> SceneGuard:
        """The scene's rules; InputError for a non-loopback address without a token (nobody may serve so)."""
        exposed = settings.exposure_error()
        if exposed is not None:
            raise InputError(exposed, field="token")
        return cls(settings.token_value(), settings.loopback, settings.host_rule())

    def refusal(self, headers: Any, path: str) -> tuple[http.HTTPStatus, str] | None:
        """Why a websocket handshake with these headers and request path is refused, or None to accept it."""
        hosts, origins = headers.get_all("Host"), headers.get_all("Origin")
        if len(hosts) != 1 or len(origins) > 1:
            return http.HTTPStatus.BAD_REQUEST, "one Host header and at most one Origin header, please\n"
        host = hosts[0]
        rule = self.hosts or (_LOOPBACK if self.loopback else None)
        if rule is not None and not rule.allows(host):
            return http.HTTPStatus.FORBIDDEN, "this scene does not answer to this host (FLEETPLAN_ALLOWED_HOSTS)\n"
        origin = origins[0] if origins else None
        if origin is not None and not _same_origin(origin, host):
            return http.HTTPStatus.FORBIDDEN, "websocket from another origin refused\n"
        if self.token is not None and not (
            token_matches(_query_token(path), self.token) or token_matches(_cookie_token(headers), self.token)
        ):
            return http.HTTPStatus.UNAUTHORIZED, "missing or wrong token (open the scene with ?token=...)\n"
        return None

    def wrap(self, inner: Any) -> Any:
        """viser's ``process_request`` with the handshake checked first and the page answers amended."""

        def process_request(connection: Any, request: Any) -> Any:
            if request.headers.get("Upgrade", "").lower() == "websocket":
                refused = self.refusal(request.headers, request.path)
                if refused is not None:
                    return connection.respond(*refused)
                return None
            response = inner(connection, request) if inner is not None else None
            if response is not None:
                for name, value in _PAGE_HEADERS:
                    response.headers[name] = value
                given = _query_token(request.path)
                if self.token is not None and token_matches(given, self.token):
                    response.headers["Set-Cookie"] = f"{COOKIE}={given}; HttpOnly; SameSite=Strict; Path=/"
            return response

        return process_request


def guarded_viser_server(guard: SceneGuard, **kwargs: Any) -> viser.ViserServer:
    """``viser.ViserServer(**kwargs)`` whose websocket handshakes ``guard`` checks."""
    _install()
    with _constructing:
        _pending.guard = guard
        try:
            return viser.ViserServer(**kwargs)
        finally:
            _pending.guard = None


# ---------------------------------------------------------------------------------------------- the hook
class _Pending:
    guard: SceneGuard | None = None


_pending = _Pending()
_constructing = threading.Lock()  # one server at a time: its thread calls serve() before the constructor returns
_installed = False


def _guarded_serve(handler: Any, *args: Any, process_request: Any = None, **kwargs: Any) -> Any:
    guard = _pending.guard
    if guard is not None:
        process_request = guard.wrap(process_request)
    return websockets.asyncio.server.serve(handler, *args, process_request=process_request, **kwargs)


class _Proxy:
    """A module seen through ``overrides``: viser's ``websockets`` name with ``asyncio.server.serve`` wrapped."""

    def __init__(self, target: Any, overrides: dict[str, Any]) -> None:
        self._target = target
        self._overrides = overrides

    def __getattr__(self, name: str) -> Any:
        if name in self._overrides:
            return self._overrides[name]
        return getattr(self._target, name)


def _install() -> None:
    global _installed
    with _constructing:
        if _installed:
            return
        if viser.__version__ != VISER_VERSION:
            raise RuntimeError(
                f"app/viz/guard.py wraps viser {VISER_VERSION}'s websocket handshake; viser {viser.__version__} "
                "is installed: check its server code and update the guard"
            )
        ws = _viser_infra.websockets  # pyright: ignore[reportPrivateImportUsage]
        server = _Proxy(ws.asyncio.server, {"serve": _guarded_serve})
        _viser_infra.websockets = _Proxy(  # pyright: ignore[reportPrivateImportUsage]
            ws, {"asyncio": _Proxy(ws.asyncio, {"server": server})}
        )
        _installed = True


# ---------------------------------------------------------------------------------------------- checks
def _same_origin(origin: str, host_header: str) -> bool:
    parts = urlsplit(origin)
    return parts.scheme in ("http", "https") and parts.netloc.lower() == host_header.lower() != ""


def _query_token(path: str) -> str | None:
    values = parse_qs(urlsplit(path).query).get("token")
    return values[0] if values else None


def _cookie_token(headers: Any) -> str | None:
    jar = http.cookies.SimpleCookie()
    try:
        for cookie in headers.get_all("Cookie"):
            jar.load(cookie)
    except http.cookies.CookieError:
        return None
    morsel = jar.get(COOKIE)
    return morsel.value if morsel is not None else None
