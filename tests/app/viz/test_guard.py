"""The scene's websocket handshake: another origin, a DNS-rebound host name or a missing token is refused before
any message is read; the scene's own page (same origin), a script without ``Origin``, and the token (URL or the
cookie the page sets) get in; the scene that ``start_scene`` starts is guarded."""

from __future__ import annotations

import asyncio
import urllib.request

import pytest
import websockets

from app.settings import Settings
from app.viz import start_scene
from app.viz.guard import COOKIE, SceneGuard, guarded_viser_server

TOKEN = "scene-token-0123456789"
PROTOCOL = ["viser-v1.1.1"]


def _attempt(port: int, path: str = "/", *, name: str = "127.0.0.1", **kwargs) -> int | str:
    """Open the scene's websocket (at 127.0.0.1, calling it ``name`` in the Host header): "open", or the HTTP
    status of the refusal."""

    async def go():
        uri = f"ws://{name}:{port}{path}"
        try:
            async with websockets.connect(uri, subprotocols=PROTOCOL, host="127.0.0.1", port=port, **kwargs):
                return "open"
        except websockets.exceptions.InvalidStatus as exc:
            return exc.response.status_code

    return asyncio.run(go())


@pytest.fixture(scope="module")
def open_scene():
    server = guarded_viser_server(SceneGuard(), host="127.0.0.1", port=0, verbose=False)
    yield server.get_port()
    server.stop()


@pytest.fixture(scope="module")
def locked_scene():
    server = guarded_viser_server(SceneGuard(token=TOKEN), host="127.0.0.1", port=0, verbose=False)
    yield server.get_port()
    server.stop()


def test_a_foreign_origin_is_refused_and_the_own_origin_gets_in(open_scene):
    port = open_scene
    assert _attempt(port, origin="http://evil.example") == 403
    assert _attempt(port, origin=f"http://evil.example:{port}") == 403
    assert _attempt(port, origin="null") == 403
    assert _attempt(port, origin=f"http://127.0.0.1:{port}") == "open"
    assert _attempt(port) == "open"  # a script sends no Origin


def test_a_rebound_host_name_is_refused_on_a_loopback_scene(open_scene):
    port = open_scene
    assert _attempt(port, name="evil.example", origin=f"http://evil.example:{port}") == 403
    assert _attempt(port, name="localhost", origin=f"http://localhost:{port}") == "open"
    assert _attempt(port, additional_headers={"Host": "127.0.0.1"}) == 400  # two Host headers


def test_with_a_token_the_handshake_must_carry_it(locked_scene):
    port = locked_scene
    own = f"http://127.0.0.1:{port}"
    assert _attempt(port, origin=own) == 401
    assert _attempt(port, f"/?token={'x' * len(TOKEN)}", origin=own) == 401
    assert _attempt(port, f"/?token={TOKEN}", origin=own) == "open"
    assert _attempt(port, origin="http://evil.example", additional_headers={"Cookie": f"{COOKIE}={TOKEN}"}) == 403
    # the page opened with ?token= sets the cookie its websocket then carries
    with urllib.request.urlopen(f"{own}/?token={TOKEN}") as r:
        cookie = r.headers["Set-Cookie"]
        assert r.headers["X-Frame-Options"] == "DENY"
    assert "HttpOnly" in cookie and "SameSite=Strict" in cookie
    assert _attempt(port, origin=own, additional_headers={"Cookie": cookie.split(";")[0]}) == "open"
    with urllib.request.urlopen(f"{own}/") as r:  # no token, no cookie
        assert r.headers["Set-Cookie"] is None


def test_a_scene_on_a_public_address_without_a_token_does_not_start():
    with pytest.raises(ValueError, match="FLEETPLAN_TOKEN"):
        SceneGuard.from_settings(Settings(host="0.0.0.0"))
    assert SceneGuard.from_settings(Settings(host="0.0.0.0", token=TOKEN)).token == TOKEN


def test_the_scene_start_scene_starts_is_guarded(service, lanes, tmp_path):
    handle = start_scene(service, Settings(viz_port=0, db_path=tmp_path / "s.sqlite3"), scenario=lanes)
    try:
        port = handle.server.get_port()
        assert _attempt(port, origin="http://evil.example") == 403
        assert _attempt(port, origin=f"http://127.0.0.1:{port}") == "open"
    finally:
        handle.close()
