"""Inputs schemathesis does not generate, and the edge of the API: lone surrogates and oversized texts in every
text field of every body route, the body cap (413, declared and streamed), error answers that cannot fail, the
token (401), the security headers, CORS off unless configured, and the docs served from local files."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from app.api import create_app
from app.api.convert import scenario_from_request
from app.api.errors import MAX_ECHO
from app.api.models import MAX_ID, MAX_METHOD, MAX_NAME, MAX_PATH, ScenarioIn
from app.settings import Settings
from planner import InputError
from planner.mapio import default_map_dirs

from .conftest import tiny, with_value

SURROGATE = "\ud800"
JSON = {"content-type": "application/json"}


def _escaped(doc: dict) -> bytes:
    return json.dumps(doc).encode()  # ensure_ascii: a surrogate travels as the escape \ud800, as a client sends it


TOKEN = "s3cret-token-for-tests"


def _text_fields(doc: dict) -> dict[str, callable]:
    """Every text field of a scenario body: name → a function putting a value there (on a copy)."""

    def setter(path):
        return lambda value: with_value(doc, path, value)

    return {
        "name": setter(["name"]),
        "method": setter(["method"]),
        "map.path": lambda v: {**doc, "map": {"path": v}},
        "map.rows[0]": setter(["map", "rows", 0]),
        "map.heightmap": lambda v: {**doc, "map": {**doc["map"], "heightmap": v}},
        "robots[0].id": setter(["robots", 0, "id"]),
    }


LIMITS = {
    "name": MAX_NAME,
    "method": MAX_METHOD,
    "map.path": MAX_PATH,
    "map.heightmap": MAX_PATH,
    "robots[0].id": MAX_ID,
}


def _body_routes(client: TestClient) -> list[tuple[str, str]]:
    saved = client.post("/api/scenarios", json=tiny()).json()["id"]
    return [
        ("POST", "/api/plan"),
        ("POST", "/api/plans"),
        ("POST", "/api/scenarios"),
        ("PUT", f"/api/scenarios/{saved}"),
    ]


def test_a_lone_surrogate_in_any_text_field_of_any_body_route_is_a_422_naming_it(client):
    for method, path in _body_routes(client):
        for field, put in _text_fields(tiny()).items():
            r = client.request(method, path, content=_escaped(put(SURROGATE)), headers=JSON)
            assert r.status_code == 422, (method, path, field, r.status_code, r.text)
            detail = r.json()["detail"]
            assert detail[0]["type"] == "string_unicode", (field, detail)
            assert detail[0]["loc"][1 : 1 + len(_loc(field))] == _loc(field), (field, detail)  # (+ a union member)
            r.content.decode("utf-8")  # the answer itself is valid UTF-8
    # nothing was kept: the job list and the saved scenarios still answer
    assert client.get("/api/plans").status_code == 200
    assert client.get("/api/scenarios").status_code == 200


def _loc(field: str) -> list:
    out: list = []
    for part in field.replace("]", "").split("."):
        name, _, index = part.partition("[")
        out.append(name)
        if index:
            out.append(int(index))
    return out


def test_a_surrogate_escape_in_raw_json_is_refused_and_the_connection_stays_usable(client):
    body = (
        b'{"seed":"\\ud800","name":"\\udfff","map":{"rows":["......"]},'
        b'"robots":[{"id":"\\ud800","start":[0.5,0.5],"goal":[5.5,0.5]}]}'
    )
    for _ in range(3):
        r = client.post("/api/plan", content=body, headers={"content-type": "application/json"})
        assert r.status_code == 422
        text = r.content.decode("utf-8")  # valid UTF-8: the echoed surrogates are escaped
        assert {tuple(d["loc"]) for d in json.loads(text)["detail"]} >= {("body", "seed"), ("body", "name")}
        assert client.get("/api/health").status_code == 200


def test_oversized_texts_are_a_422_whose_echo_is_cut_short(client):
    for field, put in _text_fields(tiny()).items():
        if field not in LIMITS:
            continue
        r = client.post("/api/plans", json=put("x" * 1_000_000))
        assert r.status_code == 422, (field, r.text[:300])
        d = r.json()["detail"][0]
        assert d["type"] == "string_too_long" and d["loc"][1 : 1 + len(_loc(field))] == _loc(field)
        assert len(d["input"]) <= MAX_ECHO
        assert len(r.content) < 2000


def test_too_many_hidden_obstacles_is_refused_before_the_scenario_is_built():
    body = ScenarioIn.model_validate(tiny(hidden_obstacles=[[2, 1], [2, 2], [2, 3], [2, 4]]))
    with pytest.raises(InputError, match="4 hidden obstacles, this service takes at most 3") as err:
        scenario_from_request(body, Settings(max_hidden_obstacles=3), default_map_dirs())
    assert err.value.field == "hidden_obstacles"


def test_a_long_unknown_id_is_a_404_with_a_short_message(client):
    r = client.get("/api/plans/" + "z" * 5000)
    assert r.status_code == 404 and len(r.json()["detail"]) < 200
    r = client.get("/api/maps/" + "%ED%A0%80")  # a percent-encoded surrogate in the path
    assert r.status_code == 404


def test_a_body_over_the_cap_is_a_413_declared_or_streamed(settings, service):
    small = settings.model_copy(update={"max_body_bytes": 4096})
    with TestClient(create_app(small, service=service), base_url="http://127.0.0.1") as c:
        big = json.dumps(tiny(name="x" * 100, map={"rows": ["." * 60] * 80})).encode()
        assert len(big) > 4096
        r = c.post("/api/plans", content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413 and "4096" in r.json()["detail"]

        def chunks():  # no Content-Length: counted as it streams in
            for _ in range(10):
                yield b" " * 1000

        r = c.post("/api/plans", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413
        assert c.post("/api/plans", json=tiny()).status_code == 202  # a body under the cap is fine


def test_with_a_token_every_api_call_but_health_needs_it(settings, service):
    with TestClient(
        create_app(settings.model_copy(update={"token": TOKEN}), service=service), base_url="http://127.0.0.1"
    ) as c:
        assert c.get("/api/health").status_code == 200
        for method, path in [
            ("GET", "/api/plans"),
            ("POST", "/api/plan"),
            ("GET", "/api/scenarios"),
            ("GET", "/api/maps"),
        ]:
            r = c.request(method, path, json=tiny() if method == "POST" else None)
            assert r.status_code == 401 and r.headers["www-authenticate"].startswith("Bearer"), (path, r.text)
            r = c.request(method, path, headers={"Authorization": "Bearer wrong-token-xxxxxxx"})
            assert r.status_code == 401
        ok = {"Authorization": f"Bearer {TOKEN}"}
        assert c.get("/api/plans", headers=ok).status_code == 200
        assert c.post("/api/plan", json=tiny(), headers=ok).json()["status"] == "solved"
        schema = c.get("/openapi.json").json()  # the docs stay open, and say how to authenticate
        assert schema["components"]["securitySchemes"]["bearer"]["scheme"] == "bearer"


def test_security_headers_and_cors_off_unless_configured(client, settings, service):
    r = client.get("/api/health", headers={"Origin": "http://evil.example"})
    assert r.headers["x-content-type-options"] == "nosniff"
    assert r.headers["x-frame-options"] == "DENY"
    assert "default-src 'none'" in r.headers["content-security-policy"]
    assert "access-control-allow-origin" not in r.headers
    pre = {"Origin": "http://evil.example", "Access-Control-Request-Method": "POST"}
    assert "access-control-allow-origin" not in client.options("/api/plans", headers=pre).headers
    allowed = settings.model_copy(update={"cors_origins": ["http://ui.example"]})
    with TestClient(create_app(allowed, service=service), base_url="http://127.0.0.1") as c:
        r = c.get("/api/health", headers={"Origin": "http://ui.example"})
        assert r.headers["access-control-allow-origin"] == "http://ui.example"
        r = c.get("/api/health", headers={"Origin": "http://evil.example"})
        assert "access-control-allow-origin" not in r.headers


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_the_docs_load_their_scripts_from_this_server(client, page):
    html = client.get(page).text
    assert "cdn.jsdelivr.net" not in html and "unpkg.com" not in html and "fonts.googleapis" not in html
    scripts = [part.split('"')[0] for part in html.split('src="')[1:]]
    assert scripts and all(s.startswith("/") for s in scripts), scripts
    for s in scripts:
        assert client.get(s).status_code == 200, s


def test_the_root_leads_to_the_scene_with_the_token_only_for_who_has_it(settings, service):
    class FakeScene:
        url = "http://127.0.0.1:9999"

        def close(self) -> None:
            pass

    app = create_app(
        settings.model_copy(update={"token": TOKEN}), service=service, scene_factory=lambda s, t: FakeScene()
    )
    with TestClient(app, follow_redirects=False, base_url="http://127.0.0.1") as c:
        assert c.get("/").headers["location"] == FakeScene.url
        assert c.get("/?token=wrong-token-xxxxxx").headers["location"] == FakeScene.url
        assert c.get(f"/?token={TOKEN}").headers["location"] == f"{FakeScene.url}/?token={TOKEN}"


def test_surrogates_and_oversized_texts_in_plan_events_are_422s(client):
    import time

    job = client.post("/api/plans", json=tiny()).json()["id"]
    t0 = time.monotonic()
    while client.get(f"/api/plans/{job}").json()["status"] != "done" and time.monotonic() - t0 < 30:
        time.sleep(0.05)
    bad_events = [
        [{"kind": SURROGATE}],
        [{"kind": "set_goal", "robot": SURROGATE, "goal": [1.5, 0.5]}],
        [{"kind": "add_robot", "robot": {"id": SURROGATE, "start": [1.5, 2.5], "goal": [4.5, 2.5]}}],
        [{"kind": "add_robot", "robot": {"id": "x" * 100_000, "start": [1.5, 2.5], "goal": [4.5, 2.5]}}],
        [{SURROGATE: 1}],
    ]
    for events in bad_events:
        r = client.post(f"/api/plans/{job}/events", content=_escaped({"t": 0.0, "events": events}), headers=JSON)
        assert r.status_code == 422, (events, r.status_code, r.text[:300])
        assert len(r.content) < 2000
    r = client.post(f"/api/plans/{job}/events", content=b'{"t": Infinity, "events": []}', headers=JSON)
    assert r.status_code == 422
    assert client.get(f"/api/plans/{job}").status_code == 200


def _open_chunked(url: str, path: str = "/api/plans"):
    """A request whose chunked body has begun and not ended (the server has admitted it and waits for more)."""
    import socket

    host, port = url.removeprefix("http://").split(":")
    sock = socket.create_connection((host, int(port)), timeout=30)
    head = (
        f"POST {path} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n"
    )
    sock.sendall(head.encode() + b'5\r\n{"a":\r\n')
    return sock


def test_bodies_in_flight_share_a_byte_budget_and_the_rest_wait_then_429(settings, service):
    """16 concurrent 4 MiB bodies of the most object-heavy JSON took the API process to 3.4 GiB: bodies are
    admitted while their bytes fit ``max_inflight_body_bytes`` together (a chunked one counts as the cap);
    the others wait their turn, and after ``BUDGET_WAIT_S`` get a 429 with Retry-After (as a full queue);
    bodiless requests pass."""
    import httpx

    from app.api import limits
    from app.api.serving import serve_in_thread

    budget = settings.model_copy(update={"max_body_bytes": 65_536, "max_inflight_body_bytes": 65_536})
    old_wait, limits.BUDGET_WAIT_S = limits.BUDGET_WAIT_S, 1.0
    try:
        with serve_in_thread(create_app(budget, service=service)) as url:
            held = _open_chunked(url)  # holds the whole budget
            try:
                assert httpx.get(f"{url}/api/health", timeout=5).status_code == 200
                r = httpx.post(f"{url}/api/plans", json=tiny(), timeout=10)
                assert r.status_code == 429 and r.headers["retry-after"] == "3", r.text
                assert "bodies" in r.json()["detail"]
                import threading

                got: list[int] = []
                waiter = threading.Thread(
                    target=lambda: got.append(httpx.post(f"{url}/api/plans", json=tiny(), timeout=10).status_code)
                )
                waiter.start()
                import time

                time.sleep(0.3)
                held.sendall(b"0\r\n\r\n")  # the held body ends (malformed: a 422), its bytes go back
                held.recv(65536)
                waiter.join(timeout=10)
                assert got == [202]  # the waiting request went in as soon as the budget had room
            finally:
                held.close()
    finally:
        limits.BUDGET_WAIT_S = old_wait


@pytest.mark.parametrize(
    "doc",
    [
        tiny(map={"rows": [1] * 1_300_000}),
        tiny(map={"rows": ["......"], "heightmap": [["x"]] * 700_000}),
        tiny(robots=[{"id": 1, "start": "s", "goal": "g"}] * 200_000),
        tiny(hidden_obstacles=[["x", "y"]] * 300_000),
        {**tiny(), **{f"k{i}": 0 for i in range(300_000)}},
        tiny(map={"rows": ["......"], **{f"k{i}": 0 for i in range(300_000)}}),
        tiny(map={"rows": [""] * 1_300_000}),
        tiny(map={"rows": ["......"], "heightmap": [[]] * 1_300_000}),
    ],
    ids=["rows", "heightmap", "robots", "hidden", "extra keys", "extra map keys", "empty rows", "empty heights"],
)
def test_a_body_of_a_million_bad_items_is_a_few_errors(doc):
    """pydantic reports every bad item: a 4 MiB body of 1.3 million wrongly typed rows made 1.3 million errors
    (520 MB in the API process, for one request). Lists now stop at their first bad item, and an object with
    more keys than fields is one error."""
    import tracemalloc

    from pydantic import ValidationError

    tracemalloc.start()
    try:
        with pytest.raises(ValidationError) as err:
            ScenarioIn.model_validate(doc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert err.value.error_count() <= 4, err.value.errors()[:5]
    assert peak < 20 * 1024 * 1024, peak
