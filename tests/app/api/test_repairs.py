"""Plan versions on a job: POST /api/plans/{id}/events, GET ?version=k, and the Server-Sent Events stream."""

from __future__ import annotations

import json
import threading
import time

import httpx
import numpy as np

from app.api import create_app
from planner import PlanResult, scenario_from_dict, validate_plan

from .conftest import live_server, tiny


def _done(client, plan_id, version=None, timeout=30.0):
    q = "" if version is None else f"?version={version}"
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        job = client.get(f"/api/plans/{plan_id}{q}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.02)
    raise AssertionError(f"plan {plan_id} stuck: {job}")


def test_events_make_a_new_version_that_keeps_the_plan_up_to_t(client):
    body = tiny()
    plan_id = client.post("/api/plans", json=body).json()["id"]
    v0 = _done(client, plan_id)
    assert v0["version"] == 0 and v0["plan"]["status"] == "solved"
    r = client.post(
        f"/api/plans/{plan_id}/events", json={"t": 1.0, "events": [{"kind": "block_cells", "cells": [[0, 3]]}]}
    )
    assert r.status_code == 202 and r.json() == {"id": plan_id, "version": 1}
    v1 = _done(client, plan_id)
    assert v1["version"] == 1 and v1["id"] == plan_id and v1["status"] == "done"
    plan = PlanResult.from_dict(v1["plan"])
    assert plan.solved
    old = PlanResult.from_dict(v0["plan"]).trajectories[0]
    ts = np.linspace(0, 1.0, 11)
    np.testing.assert_allclose(plan.trajectories[0].position_at(ts), old.position_at(ts), atol=1e-9)
    blocked = scenario_from_dict({**body, "map": {"rows": ["...@..", "......", "......"]}})
    validate_plan(blocked, plan)  # the robot was left of the new cell up to t = 1
    assert client.get(f"/api/plans/{plan_id}?version=0").json()["plan"] == v0["plan"]

    # a second version repairs the first: the goal moves
    r = client.post(
        f"/api/plans/{plan_id}/events",
        json={"t": 2.0, "events": [{"kind": "set_goal", "robot": "a", "goal": [0.5, 2.5]}]},
    )
    assert r.json()["version"] == 2
    v2 = _done(client, plan_id)
    end = PlanResult.from_dict(v2["plan"]).trajectories[0].samples[-1, 1:]
    np.testing.assert_allclose(end, (0.5, 2.5))


def test_bad_events_and_unknown_plans(client):
    plan_id = client.post("/api/plans", json=tiny()).json()["id"]
    _done(client, plan_id)
    r = client.post(
        f"/api/plans/{plan_id}/events", json={"t": 0.5, "events": [{"kind": "set_goal", "robot": "zz", "goal": [1, 1]}]}
    )
    assert r.status_code == 422 and "zz" in json.dumps(r.json())
    r = client.post(f"/api/plans/{plan_id}/events", json={"t": 0.5, "events": [{"kind": "teleport"}]})
    assert r.status_code == 422 and "kind" in json.dumps(r.json())
    r = client.post(f"/api/plans/{plan_id}/events", json={"t": -1, "events": []})
    assert r.status_code == 422
    assert client.post("/api/plans/nope/events", json={"t": 0, "events": []}).status_code == 404
    assert client.get(f"/api/plans/{plan_id}?version=7").status_code == 422


def test_a_plan_that_is_not_solved_cannot_be_repaired(client):
    plan_id = client.post("/api/plans", json=tiny("patient", time_limit_s=3.0)).json()["id"]
    r = client.post(f"/api/plans/{plan_id}/events", json={"t": 0.0, "events": []})
    assert r.status_code == 409
    client.delete(f"/api/plans/{plan_id}")


def test_the_stream_reports_new_versions_and_their_end(settings, service):
    with live_server(create_app(settings, service=service)) as url:
        plan_id = httpx.post(f"{url}/api/plans", json=tiny(), timeout=10).json()["id"]
        t0 = time.monotonic()
        while httpx.get(f"{url}/api/plans/{plan_id}", timeout=10).json()["status"] != "done":
            assert time.monotonic() - t0 < 30
            time.sleep(0.02)
        seen: list[tuple[str, dict]] = []
        opened = threading.Event()

        def read():
            with httpx.stream("GET", f"{url}/api/plans/{plan_id}/stream", timeout=30) as r:
                assert r.headers["content-type"].startswith("text/event-stream")
                kind = None
                for line in r.iter_lines():
                    opened.set()
                    if line.startswith("event: "):
                        kind = line[7:]
                    elif line.startswith("data: "):
                        seen.append((kind, json.loads(line[6:])))
                        if kind == "done" and seen[-1][1]["version"] == 1:
                            return

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        assert opened.wait(10)
        events = {"t": 1.0, "events": [{"kind": "block_cells", "cells": [[0, 3]]}]}
        assert httpx.post(f"{url}/api/plans/{plan_id}/events", json=events, timeout=10).status_code == 202
        reader.join(30)
        assert not reader.is_alive()
        kinds = [k for k, _ in seen]
        assert kinds[0] == "done" and seen[0][1]["version"] == 0  # the newest version as it was
        assert ("version", {"version": 1, "job": seen[kinds.index("version")][1]["job"]}) in seen
        assert seen[-1] == ("done", {"version": 1, "status": "done", "plan_status": "solved"})


def test_versions_keep_one_scenario_a_plan_and_forget_plans_the_service_forgot(client):
    """Every version kept the scenario it was repaired from, for good (chains outlived their jobs): repairs on a
    large map grew the API process by a map a repair. Only the newest version's repair needs one."""
    from app.api.routers.repairs import versions_of

    plan_id = client.post("/api/plans", json=tiny()).json()["id"]
    _done(client, plan_id)
    for k in range(4):
        t = 0.5 + 0.1 * k
        r = client.post(
            f"/api/plans/{plan_id}/events", json={"t": t, "events": [{"kind": "delay", "robot": "a", "duration": 0.1}]}
        )
        assert r.status_code == 202, r.text
        assert _done(client, plan_id)["plan"]["status"] == "solved"
    versions = versions_of(client)._versions[plan_id]
    assert len(versions) == 5 and [v.parent_scenario is not None for v in versions] == [False] * 4 + [True]
    assert client.get(f"/api/plans/{plan_id}?version=2").json()["version"] == 2  # older versions still answer
    service = client.app.state.service
    for v in versions:  # the service lets the jobs go (their TTL)
        del service._jobs[v.job_id]
    other = client.post("/api/plans", json=tiny()).json()["id"]
    _done(client, other)
    client.post(
        f"/api/plans/{other}/events", json={"t": 0.5, "events": [{"kind": "delay", "robot": "a", "duration": 0.1}]}
    )
    assert plan_id not in versions_of(client)._versions
