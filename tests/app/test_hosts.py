"""Issue 22: the Host check shared by the API and the scene (DNS rebinding), and the token kept out of logs."""

from __future__ import annotations

import logging

import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.auth import REDACTED, TokenRedaction, redact
from app.settings import AllowedHosts, Settings, host_name
from app.viz.guard import SceneGuard

from .api.conftest import tiny

TOKEN = "hosts-token-0123456789"


@pytest.mark.parametrize(
    ("header", "name"),
    [("127.0.0.1:8000", "127.0.0.1"), ("[::1]:80", "::1"), ("LocalHost.", "localhost"), ("a b", None), ("", None)],
)
def test_host_name(header, name):
    assert host_name(header) == name


def test_the_rule_on_a_loopback_host_is_loopback_names_only():
    rule = Settings(host="127.0.0.1").host_rule()
    assert all(rule.allows(h) for h in ("127.0.0.1:8000", "localhost", "[::1]:8000", "127.0.0.2"))
    assert not any(rule.allows(h) for h in ("evil.example", "evil.example:8000", "10.0.0.1", "", None))


def test_the_rule_elsewhere_is_the_setting_or_the_machines_own_names_and_addresses():
    rule = Settings(host="0.0.0.0", token=TOKEN).host_rule()
    assert rule.allows("192.0.2.7:8000") and rule.allows("localhost") and not rule.allows("evil.example")
    named = Settings(host="0.0.0.0", token=TOKEN, allowed_hosts=["fleet.example.com", "*.robots.example"])
    rule = named.host_rule()
    assert rule.allows("fleet.example.com:443") and rule.allows("a.robots.example") and rule.allows("localhost")
    assert not rule.allows("robots.example.evil") and not rule.allows("192.0.2.7") and not rule.allows("evil.example")
    assert AllowedHosts(frozenset({"*"}), False).allows("anything.example")


def test_the_api_refuses_a_host_it_was_not_started_for(tmp_path, monkeypatch):
    """Without a token (the `make run` default) a page of another site could drive the API by DNS rebinding:
    `Host: evil.example` got 200 and its jobs were accepted."""
    from app.service import PlanningService

    settings = Settings(workers=1, db_path=tmp_path / "s.sqlite3")
    with PlanningService(settings) as svc:
        app = create_app(settings, service=svc)
        with TestClient(app, base_url="http://127.0.0.1:8000") as c:
            assert c.get("/api/health").status_code == 200
            for path in ("/api/health", "/api/plans", "/docs", "/openapi.json"):
                r = c.get(path, headers={"Host": "evil.example"})
                assert r.status_code == 400 and "evil.example" in r.json()["detail"], (path, r.text)
                assert r.headers["x-content-type-options"] == "nosniff"
            r = c.post("/api/plans", json=tiny(), headers={"Host": "evil.example:8000"})
            assert r.status_code == 400
            assert c.get("/api/plans").json() == []  # no job was accepted
            assert c.get("/api/health", headers={"Host": "localhost:8000"}).status_code == 200


def test_the_scene_shares_the_rule():
    guard = SceneGuard.from_settings(Settings(host="0.0.0.0", token=TOKEN, allowed_hosts=["fleet.example.com"]))

    class Headers(dict):
        def get_all(self, key):
            return [self[key]] if key in self else []

    path = f"/?token={TOKEN}"
    assert guard.refusal(Headers(Host="fleet.example.com:8080"), path) is None
    assert guard.refusal(Headers(Host="evil.example:8080"), path)[0] == 403
    loopback = SceneGuard.from_settings(Settings())
    assert loopback.refusal(Headers(Host="evil.example"), "/")[0] == 403
    assert loopback.refusal(Headers(Host="localhost:8080"), "/") is None


# ---------------------------------------------------------------------------------------------- logs
@pytest.mark.parametrize(
    "line",
    [
        f'127.0.0.1:5000 - "GET /?token={TOKEN} HTTP/1.1" 307',
        f"< GET /?x=1&token={TOKEN} HTTP/1.1",
        f"< Cookie: fleetplan_token={TOKEN}; other=1",
        f"< Authorization: Bearer {TOKEN}",
        f"a log line that names {TOKEN} itself",
    ],
)
def test_a_log_line_never_holds_the_token(line):
    assert TOKEN not in redact(line, TOKEN) and REDACTED in redact(line, TOKEN)
    if "itself" not in line:  # in a query, a cookie or a header, a wrong guess is somebody's secret too
        assert "wrong-guess" not in redact(line.replace(TOKEN, "wrong-guess"))


def test_the_redaction_filter_cleans_messages_and_their_arguments(caplog):
    log = logging.getLogger("issue22.redaction")
    handler = logging.Handler()
    seen = []
    handler.emit = lambda record: seen.append(record.getMessage())  # type: ignore[method-assign]
    handler.addFilter(TokenRedaction(TOKEN))
    log.addHandler(handler)
    try:
        log.warning('%s - "%s %s HTTP/%s" %d', "127.0.0.1:1", "GET", f"/?token={TOKEN}", "1.1", 200)
        log.warning(f"Cookie: fleetplan_token={TOKEN}")
    finally:
        log.removeHandler(handler)
    assert len(seen) == 2 and not any(TOKEN in s for s in seen), seen
