"""POST /api/plan: synchronous planning through the service's pool; plans pass the validator."""

from __future__ import annotations

import time

from fastapi.testclient import TestClient

from app.api import create_app
from planner import PlanResult, scenario_from_dict, solve, validate_plan
from planner.coordination import CoordinationDiagnostics

from .conftest import idle, tiny


def test_a_plan_is_the_plan_json_and_passes_the_validator(client):
    body = tiny()
    r = client.post("/api/plan", json=body)
    assert r.status_code == 200
    plan = r.json()
    assert plan["status"] == "solved" and plan["method"] == "independent" and plan["reason"] is None
    assert plan["robots"][0]["trajectory"][0] == [0.0, 0.5, 0.5] and plan["robots"][0]["trajectory"][-1][1:] == [
        5.5,
        0.5,
    ]
    assert plan["metrics"]["makespan"] == 5.0 and "diagnostics" not in plan
    validate_plan(scenario_from_dict(body), PlanResult.from_dict(plan))


def test_the_plan_json_is_the_cli_s(client):
    """The same object `fleetplan plan` writes (PlanResult.to_dict), feasible or not."""
    swap = tiny(
        map={"rows": ["......"]},
        robots=[
            {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]},
            {"id": "b", "start": [5.5, 0.5], "goal": [0.5, 0.5]},
        ],
    )
    for body in (tiny(), swap):
        api = client.post("/api/plan", json=body).json()
        lib = solve(scenario_from_dict(body)).to_dict()
        for d in (api, lib):
            d.get("metrics", {}).pop("planning_time_s", None)
        assert api == lib


def test_diagnostics_on_request(client):
    plan = client.post("/api/plan", params={"diagnostics": True}, json=tiny()).json()
    assert plan["diagnostics"] == {"path_lengths": [5.0]}


def test_coordination_diagnostics_are_the_planner_s_typed_record_in_json(client):
    """The API sends CoordinationDiagnostics.to_json(); a client reads it back with from_json."""
    body = tiny(
        map={"rows": [".....", ".....", "....."]},
        robots=[
            {"id": "a", "start": [0.5, 1.5], "goal": [4.5, 1.5]},
            {"id": "b", "start": [2.5, 0.5], "goal": [2.5, 2.5]},
        ],
        method="coordination",
    )
    plan = client.post("/api/plan", params={"diagnostics": True}, json=body).json()
    assert plan["status"] == "solved"
    lib = solve(scenario_from_dict(body)).diagnostics["coordination"]
    sent = plan["diagnostics"]["coordination"]
    assert sent == lib.to_json()
    assert CoordinationDiagnostics.from_json(sent).robots == ("a", "b")


def test_cannot_plan_is_an_answer_not_an_error(client):
    swap = tiny(
        map={"rows": ["......"]},
        robots=[
            {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5]},
            {"id": "b", "start": [5.5, 0.5], "goal": [0.5, 0.5]},
        ],
    )
    r = client.post("/api/plan", json=swap)
    assert r.status_code == 200
    assert r.json()["status"] == "unsolved" and "collide" in r.json()["reason"] and "robots" not in r.json()


def test_the_server_caps_the_time_limit(client, service):
    """patient works until its deadline: the job runs under the server's cap (5 s), not the asked day (the most a
    scenario may ask: 1e9 s is a 422)."""
    assert client.post("/api/plans", json=tiny("patient", time_limit_s=1e9)).status_code == 422
    r = client.post("/api/plans", json=tiny("patient", time_limit_s=86_400.0))
    job = client.get(f"/api/plans/{r.json()['id']}").json()
    assert job["time_limit_s"] == service.settings.max_time_limit_s == 5.0
    client.delete(f"/api/plans/{job['id']}")


def test_a_planner_crash_is_a_500_with_the_reason(client):
    r = client.post("/api/plan", json=tiny("crashing"))
    assert r.status_code == 500 and "ZeroDivisionError" in r.json()["detail"]
    assert client.post("/api/plan", json=tiny()).status_code == 200  # the pool survived


def test_a_full_queue_is_429_with_retry_after(client):
    jobs = [client.post("/api/plans", json=tiny("patient")).json()["id"] for _ in range(4)]  # 2 run, 2 wait
    r = client.post("/api/plan", json=tiny())
    assert r.status_code == 429 and r.headers["Retry-After"] == "3" and "waiting" in r.json()["detail"]
    for job_id in jobs:
        client.delete(f"/api/plans/{job_id}")


def test_a_request_that_waits_in_the_queue_too_long_is_503_and_its_job_is_cancelled(settings, service):
    app = create_app(settings.model_copy(update={"sync_wait_slack_s": 0.0}), service=service)
    with TestClient(app, base_url="http://127.0.0.1") as client:
        busy = [client.post("/api/plans", json=tiny("patient")).json()["id"] for _ in range(2)]
        r = client.post("/api/plan", json=tiny(time_limit_s=0.2))
        assert r.status_code == 503 and r.headers["Retry-After"] == "3" and "in time" in r.json()["detail"]
        waited = [v for v in service.jobs() if v.id not in busy][-1]
        time.sleep(0.05)
        assert service.get(waited.id).view().state.value == "cancelled"
        for job_id in busy:
            client.delete(f"/api/plans/{job_id}")
    idle(service)


def test_method_options_in_the_request_reach_hill_climbing(client):
    body = tiny(method="hill-climbing", options={"objective": "soc", "max_cycles": 1, "max_jumps": 2})
    plan = client.post("/api/plan", params={"diagnostics": True}, json=body).json()
    assert plan["status"] == "solved"
    d = plan["diagnostics"]
    assert d["objective"] == "soc" and d["cycles"] == 1 and d["evaluations"] == 1  # one robot: one order
    bad = client.post("/api/plan", json=tiny(options={"max_jumps": 0}))
    assert bad.status_code == 422 and "max_jumps" in str(bad.json()["detail"])
    bad = client.post("/api/plan", json=tiny(options={"objective": "makespan"}))
    assert bad.status_code == 422 and "objective" in str(bad.json()["detail"])


def test_a_method_over_its_robot_limit_is_a_422_with_the_limit(client):
    robots = [{"id": f"r{i}", "start": [0.5 + i, 0.5], "goal": [0.5 + i, 2.5]} for i in range(3)]
    r = client.post("/api/plan", json=tiny(map={"rows": ["......"] * 3}, robots=robots, method="capped"))
    assert r.status_code == 422 and "takes at most 2 robots, the scenario has 3" in str(r.json()["detail"])
