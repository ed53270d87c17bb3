"""/api/plans: planning jobs (queue, poll, progress, cancel)."""

from __future__ import annotations

import time

from planner import PlanResult, scenario_from_dict, validate_plan

from .conftest import tiny


def _poll(client, job_id, until=("done", "failed", "cancelled"), timeout=15.0):
    seen = []
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        job = client.get(f"/api/plans/{job_id}").json()
        seen.append(job)
        if job["status"] in until:
            return seen
        time.sleep(0.02)
    raise AssertionError(f"job {job_id} stuck: {seen[-1]}")


def test_a_job_is_queued_polled_and_its_plan_passes_the_validator(client):
    body = tiny()
    r = client.post("/api/plans", json=body)
    assert r.status_code == 202
    job_id = r.json()["id"]
    assert r.json()["status"] in ("queued", "running") and r.headers["Location"] == f"/api/plans/{job_id}"
    job = _poll(client, job_id)[-1]
    assert job["status"] == "done" and job["progress"] == 1.0 and job["method"] == "independent"
    assert job["scenario"] == "tiny" and job["started"] <= job["finished"] and job["error"] is None
    validate_plan(scenario_from_dict(body), PlanResult.from_dict(job["plan"]))
    assert job_id in [j["id"] for j in client.get("/api/plans").json()]


def test_progress_rises_to_the_end(client):
    job_id = client.post("/api/plans", json=tiny("patient", time_limit_s=1.0)).json()["id"]
    seen = _poll(client, job_id)
    progress = [j["progress"] for j in seen]
    assert progress == sorted(progress) and len(set(progress)) >= 4 and progress[-1] == 1.0
    assert seen[-1]["status"] == "done" and seen[-1]["plan"]["status"] == "timeout"
    assert [j["best"] for j in seen if j["status"] == "running" and j["progress"] > 0][-1] == 42.0


def test_cancel_a_running_job(client):
    job_id = client.post("/api/plans", json=tiny("patient", time_limit_s=5.0)).json()["id"]
    _poll(client, job_id, until=("running",))
    r = client.delete(f"/api/plans/{job_id}")
    assert r.status_code == 200 and r.json()["status"] == "cancelled" and r.json()["error"] == "cancelled"
    assert client.get(f"/api/plans/{job_id}").json()["status"] == "cancelled"
    assert client.delete(f"/api/plans/{job_id}").json()["status"] == "cancelled"  # idempotent


def test_cancel_a_queued_job_and_a_finished_one_stays(client):
    running = [client.post("/api/plans", json=tiny("patient")).json()["id"] for _ in range(2)]
    queued = client.post("/api/plans", json=tiny("patient")).json()
    assert queued["status"] == "queued"
    r = client.delete(f"/api/plans/{queued['id']}")
    assert r.json()["status"] == "cancelled" and "before it started" in r.json()["error"]
    for job_id in running:
        client.delete(f"/api/plans/{job_id}")
    done = client.post("/api/plans", json=tiny()).json()["id"]
    _poll(client, done)
    assert client.delete(f"/api/plans/{done}").json()["status"] == "done"


def test_a_full_queue_is_429_with_retry_after(client):
    jobs = [client.post("/api/plans", json=tiny("patient")) for _ in range(4)]
    assert [j.status_code for j in jobs] == [202] * 4
    r = client.post("/api/plans", json=tiny())
    assert r.status_code == 429 and int(r.headers["Retry-After"]) == 3
    for j in jobs:
        client.delete(f"/api/plans/{j.json()['id']}")


def test_a_crashing_job_fails_with_the_reason(client):
    job = _poll(client, client.post("/api/plans", json=tiny("crashing")).json()["id"])[-1]
    assert job["status"] == "failed" and "ZeroDivisionError" in job["error"] and job["plan"] is None


def test_unknown_jobs_are_404(client):
    for r in (client.get("/api/plans/nope"), client.delete("/api/plans/nope")):
        assert r.status_code == 404 and "nope" in r.json()["detail"]
