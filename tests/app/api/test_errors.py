"""Bad input is a 422 whose detail names the field (``loc``) and, for a robot's field, the robot; on every
route that takes a scenario. The handler module maps the planner's errors and pydantic's into one shape."""

from __future__ import annotations

import pytest

from app.api.errors import field_loc

from .conftest import tiny

A = {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]}
B = {"id": "b", "start": [0.5, 2.5], "goal": [5.5, 2.5]}
ROUTES = ("/api/plan", "/api/plans", "/api/scenarios")

CASES = {
    "unknown method": (tiny("nope"), ["body", "method"], None, "unknown method 'nope'"),
    "no robots": (tiny(robots=[]), ["body", "robots"], None, "at least 1"),
    "duplicate ids": (tiny(robots=[A, {**B, "id": "a"}]), ["body", "robots", 1, "id"], "a", "duplicate robot id"),
    "start outside": (
        tiny(robots=[{**A, "start": [9.5, 0.5]}]),
        ["body", "robots", 0, "start"],
        "a",
        "outside the map",
    ),
    "goal outside": (tiny(robots=[{**A, "goal": [0.5, -1.0]}]), ["body", "robots", 0, "goal"], "a", "outside the map"),
    "start in an obstacle": (
        tiny(map={"rows": ["@.....", "......", "......"]}),
        ["body", "robots", 0, "start"],
        "a",
        "inside an obstacle",
    ),
    "goal in an inflated obstacle": (
        tiny(
            map={"rows": ["......", "......", "....@@"]},
            robots=[{**A, "start": [2.5, 1.5], "goal": [4.5, 1.5], "radius": 0.46}],
        ),
        ["body", "robots", 0, "goal"],
        "a",
        "inflated obstacle",
    ),
    "two robots on one cell": (
        tiny(robots=[A, {**B, "start": [0.6, 0.6]}]),
        ["body", "robots", 1, "start"],
        "b",
        "share a start",
    ),
    "NaN": (
        '{"map": {"rows": ["......"]}, "robots": [{"id": "a", "start": [NaN, 0.5], "goal": [5.5, 0.5]}]}',
        ["body", "robots", 0, "start", 0],
        "a",
        "finite number",
    ),
    "Infinity speed": (
        '{"map": {"rows": ["......"]}, "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5], '
        '"speed": Infinity}]}',
        ["body", "robots", 0, "speed"],
        "a",
        "finite number",
    ),
    "map over the cell limit": (tiny(map={"rows": ["." * 50] * 41}), ["body", "map"], None, "at most 2000"),
    "robots over the limit": (
        tiny(
            robots=[{"id": f"r{i}", "start": [0.5 + i, 0.5], "goal": [0.5 + i, 2.5]} for i in range(11)],
            map={"rows": ["." * 11] * 3},
        ),
        ["body", "robots"],
        None,
        "at most 10",
    ),
    "more robots than the method's limit": (
        tiny("capped", robots=[A, B, {**B, "id": "c", "start": [2.5, 1.5], "goal": [3.5, 1.5]}]),
        ["body", "robots"],
        None,
        "'capped' takes at most 2 robots",
    ),
    "malformed JSON": ('{"map": ', ["body", 8], None, "JSON decode error"),
    "not an object": ("[1, 2]", ["body"], None, "valid dictionary"),
    "unknown key": (tiny(colour="red"), ["body", "colour"], None, "Extra inputs"),
    "a string for a number": (
        tiny(robots=[{**A, "radius": "0.3"}]),
        ["body", "robots", 0, "radius"],
        "a",
        "valid number",
    ),
    "a boolean for a number": (
        tiny(robots=[{**A, "speed": True}]),
        ["body", "robots", 0, "speed"],
        "a",
        "valid number",
    ),
    "negative time limit": (tiny(time_limit_s=-1), ["body", "time_limit_s"], None, "greater than 0"),
    "missing goal": (
        tiny(robots=[{"id": "a", "start": [0.5, 0.5]}]),
        ["body", "robots", 0, "goal"],
        "a",
        "Field required",
    ),
    "both path and rows": (tiny(map={"rows": ["...."], "path": "arena.map"}), ["body", "map"], None, "exactly one"),
    "a path outside the map folders": (
        tiny(map={"path": "../pyproject.toml"}),
        ["body", "map", "path"],
        None,
        "relative",
    ),
    "an absolute path": (tiny(map={"path": "/etc/hostname"}), ["body", "map", "path"], None, "relative"),
    "an unknown map file": (tiny(map={"path": "nowhere.map"}), ["body", "map", "path"], None, "unknown map file"),
    "ragged rows": (tiny(map={"rows": ["......", "..."]}), ["body", "map"], None, "row 1 has 3 cells"),
    "bad map character": (tiny(map={"rows": ["..x..."]}), ["body", "map"], None, "unknown cell character"),
    "hidden obstacle outside": (tiny(hidden_obstacles=[[99.0, 0.5]]), ["body", "hidden_obstacles", 0], None, "outside"),
}


def _post(client, route, body):
    if isinstance(body, str):
        return client.post(route, content=body.encode(), headers={"content-type": "application/json"})
    return client.post(route, json=body)


@pytest.mark.parametrize("case", list(CASES))
def test_bad_scenarios_are_422_naming_the_field_and_robot(client, case):
    body, loc, robot, words = CASES[case]
    for route in ROUTES:
        r = _post(client, route, body)
        assert r.status_code == 422, (route, r.text)
        detail = r.json()["detail"]
        assert isinstance(detail, list) and detail, r.text
        first = detail[0]
        assert first["loc"] == loc, (route, detail)
        assert words in first["msg"], (route, first)
        assert first.get("robot") == robot, (route, first)


def test_an_empty_body_is_422(client):
    r = client.post("/api/plan", content=b"", headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body"]


def test_field_paths_become_locations():
    assert field_loc("robots[12].start") == ["body", "robots", 12, "start"]
    assert field_loc("map.rows") == ["body", "map", "rows"]
    assert field_loc("hidden_obstacles[0]") == ["body", "hidden_obstacles", 0]
    assert field_loc(None) == ["body"]


def test_a_500_neither_logs_nor_answers_a_whole_input(client, caplog):
    """A planner bug whose message held a megabyte (1 MB in, 2 MB of log): the job's error, the 500's detail and
    the log records are cut short."""
    import logging
    import time

    caplog.set_level(logging.INFO)
    r = client.post("/api/plan", json=tiny("verbose-crash"))
    assert r.status_code == 500 and len(r.content) < 2000 and r.json()["detail"].startswith("internal error")
    job = client.post("/api/plans", json=tiny("verbose-crash")).json()["id"]
    t0 = time.monotonic()
    while (view := client.get(f"/api/plans/{job}").json())["status"] != "failed":
        assert time.monotonic() - t0 < 30
        time.sleep(0.05)
    assert len(view["error"]) < 2000
    assert max(len(rec.getMessage()) for rec in caplog.records) < 5000


def test_the_handler_of_an_unexpected_error_logs_a_bounded_traceback(caplog):
    import logging

    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from app.api.errors import install_handlers

    app = FastAPI()
    install_handlers(app)

    @app.get("/boom")
    def boom():
        raise RuntimeError("input: " + "y" * 1_000_000)

    caplog.set_level(logging.ERROR)
    r = TestClient(app, raise_server_exceptions=False, base_url="http://127.0.0.1").get("/boom")
    assert r.status_code == 500 and r.json() == {"detail": "internal error: RuntimeError"}
    assert caplog.records and max(len(rec.getMessage()) for rec in caplog.records) < 5000
