"""/api/scenarios: saved scenarios in SQLite, checked on save, surviving a restart of the app."""

from __future__ import annotations

from fastapi.testclient import TestClient

from app.api import create_app
from planner import scenario_from_dict, scenario_to_dict

from .conftest import tiny


def test_save_read_list_replace_delete(client):
    r = client.post("/api/scenarios", json=tiny())
    assert r.status_code == 201
    saved = r.json()
    sid = saved["id"]
    assert r.headers["Location"] == f"/api/scenarios/{sid}"
    assert saved["name"] == "tiny" and saved["robots"] == 1 and saved["created"] == saved["updated"]
    assert saved["scenario"] == scenario_to_dict(scenario_from_dict(tiny()))  # canonical: defaults filled in
    assert client.get(f"/api/scenarios/{sid}").json() == saved
    assert client.get("/api/scenarios").json() == [{k: v for k, v in saved.items() if k != "scenario"}]

    two = tiny(name="two", robots=[*tiny()["robots"], {"id": "b", "start": [0.5, 2.5], "goal": [5.5, 2.5]}])
    r = client.put(f"/api/scenarios/{sid}", json=two)
    assert r.status_code == 200
    assert r.json()["name"] == "two" and r.json()["robots"] == 2 and r.json()["updated"] >= saved["created"]
    assert client.get(f"/api/scenarios/{sid}").json()["scenario"]["name"] == "two"

    assert client.delete(f"/api/scenarios/{sid}").status_code == 204
    assert client.get(f"/api/scenarios/{sid}").status_code == 404
    assert client.get("/api/scenarios").json() == []


def test_ids_are_the_servers_and_names_need_not_be_unique(client):
    a, b = (client.post("/api/scenarios", json=tiny()).json() for _ in range(2))
    assert a["id"] != b["id"] and a["name"] == b["name"]
    assert [s["id"] for s in client.get("/api/scenarios").json()] == [a["id"], b["id"]]


def test_a_saved_scenario_plans_as_is(client):
    saved = client.post("/api/scenarios", json=tiny()).json()
    r = client.post("/api/plan", json=saved["scenario"])
    assert r.status_code == 200 and r.json()["status"] == "solved"


def test_scenarios_are_checked_on_save_and_replace(client):
    r = client.post("/api/scenarios", json=tiny(robots=[{"id": "a", "start": [0.5, 0.5], "goal": [60.5, 0.5]}]))
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "robots", 0, "goal"]
    sid = client.post("/api/scenarios", json=tiny()).json()["id"]
    r = client.put(f"/api/scenarios/{sid}", json=tiny("nope"))
    assert r.status_code == 422 and r.json()["detail"][0]["loc"] == ["body", "method"]
    assert client.get(f"/api/scenarios/{sid}").json()["scenario"]["method"] == "independent"  # unchanged


def test_unknown_ids_are_404(client):
    assert client.get("/api/scenarios/nope").status_code == 404
    assert client.put("/api/scenarios/nope", json=tiny()).status_code == 404
    r = client.delete("/api/scenarios/nope")
    assert r.status_code == 404 and "nope" in r.json()["detail"]


def test_a_restarted_app_still_lists_saved_scenarios(settings, service):
    with TestClient(create_app(settings, service=service), base_url="http://127.0.0.1") as client:
        saved = client.post("/api/scenarios", json=tiny(name="keep")).json()
    with TestClient(create_app(settings, service=service), base_url="http://127.0.0.1") as client:
        assert [s["id"] for s in client.get("/api/scenarios").json()] == [saved["id"]]
        assert client.get(f"/api/scenarios/{saved['id']}").json() == saved
