"""Issue 22: concurrent plan-event posts on one plan lose no update. Three parallel ``remove_robot`` posts on a
solved plan gave two 202s and a version 2 that still held the robot version 1 removed (both repaired version 0),
or two 500s ("only the newest version keeps its scenario"). Now the check of the newest version and the
creation of the next are one step: every 202 is a version in the newest version's history, the others are 409s
naming the version they lost to, and no 5xx."""

from __future__ import annotations

import threading
import time

import httpx
import pytest

from app.api import create_app
from app.service import PlanningService

from ..slow_methods import make_registry
from .conftest import idle, live_server, service_settings

THREADS = 20
ROBOTS = 24


def _fleet() -> dict:
    """24 robots, each on its own row of a 24 x 8 map: independent paths, one version plans in milliseconds."""
    return {
        "name": "fleet",
        "map": {"rows": ["........"] * ROBOTS},
        "robots": [{"id": f"r{i}", "start": [0.5, i + 0.5], "goal": [7.5, i + 0.5]} for i in range(ROBOTS)],
        "method": "independent",
        "time_limit_s": 5.0,
    }


@pytest.fixture(scope="module")
def fleet_service():
    """A service that takes the 24 robots (the session's takes 10)."""
    with PlanningService(service_settings(max_robots=ROBOTS), make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300), "the workers did not warm up"
        yield svc


@pytest.fixture
def fleet_settings(tmp_path, fleet_service):
    return fleet_service.settings.model_copy(update={"db_path": tmp_path / "scenarios.sqlite3"})


def _final(http: httpx.Client, url: str, plan: str, timeout: float = 60.0) -> dict:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        job = http.get(f"{url}/api/plans/{plan}").json()
        if job["status"] in ("done", "failed", "cancelled"):
            return job
        time.sleep(0.01)
    raise AssertionError(f"plan {plan} is stuck: {job}")


def test_20_threads_removing_robots_from_one_plan_lose_no_update(fleet_settings, fleet_service):
    service = fleet_service
    app = create_app(fleet_settings, service=service)
    codes: list[int] = []
    accepted: dict[str, int] = {}  # robot -> the version its removal made
    lock = threading.Lock()
    with live_server(app) as url, httpx.Client(timeout=60) as http:
        plan = http.post(f"{url}/api/plans", json=_fleet()).json()["id"]
        assert _final(http, url, plan)["plan"]["status"] == "solved"
        start = threading.Barrier(THREADS)

        def remove(i: int) -> None:
            robot = f"r{i}"
            with httpx.Client(timeout=60) as own:
                start.wait()
                for _ in range(2000):
                    r = own.post(f"{url}/api/plans/{plan}/events", json={"t": 0.5, "events": [
                        {"kind": "remove_robot", "robot": robot}]})  # fmt: skip
                    with lock:
                        codes.append(r.status_code)
                    if r.status_code == 202:
                        with lock:
                            accepted[robot] = r.json()["version"]
                        return
                    assert r.status_code in (409, 429), (r.status_code, r.text)
                    if r.status_code == 409:
                        assert "version" in r.json()["detail"], r.text
                    time.sleep(0.005)
                raise AssertionError(f"{robot} was never removed")

        threads = [threading.Thread(target=remove, args=(i,)) for i in range(THREADS)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        newest = _final(http, url, plan)
        history = {k: http.get(f"{url}/api/plans/{plan}?version={k}").json() for k in range(newest["version"] + 1)}
    idle(service)
    assert sum(c >= 500 for c in codes) == 0, codes
    assert len(accepted) == THREADS  # every thread got its 202 in the end
    # every 202 made a version of its own, and they are the newest version's history 1..20
    assert sorted(accepted.values()) == list(range(1, THREADS + 1)) == list(range(1, newest["version"] + 1))
    assert all(history[k]["status"] == "done" and history[k]["plan"]["status"] == "solved" for k in history)
    # 0 lost updates: the newest plan has exactly the robots nobody removed, and each version k lacks the robots
    # removed by versions 1..k
    left = {r["id"] for r in newest["plan"]["robots"]}
    assert left == {f"r{i}" for i in range(THREADS, ROBOTS)}
    for robot, k in accepted.items():
        assert all(
            robot not in {r["id"] for r in history[j]["plan"]["robots"]} for j in range(k, newest["version"] + 1)
        )
        assert robot in {r["id"] for r in history[k - 1]["plan"]["robots"]}


def test_a_post_based_on_a_superseded_version_is_a_409_naming_the_newest(fleet_settings, fleet_service):
    from fastapi.testclient import TestClient

    with TestClient(create_app(fleet_settings, service=fleet_service), base_url="http://127.0.0.1") as client:
        _superseded(client)
    idle(fleet_service)


def _superseded(client) -> None:
    plan = client.post("/api/plans", json=_fleet()).json()["id"]
    t0 = time.monotonic()
    while client.get(f"/api/plans/{plan}").json()["status"] != "done":
        assert time.monotonic() - t0 < 30
        time.sleep(0.01)
    one = {"t": 0.5, "events": [{"kind": "remove_robot", "robot": "r0"}], "version": 0}
    assert client.post(f"/api/plans/{plan}/events", json=one).status_code == 202
    again = client.post(f"/api/plans/{plan}/events", json={**one, "events": [{"kind": "stop", "robot": "r1"}]})
    assert again.status_code == 409
    assert "based on version 0" in again.json()["detail"] and "newest version is 1" in again.json()["detail"]
