"""GET /api/health, /api/methods, /api/maps: the read-only resources."""

from __future__ import annotations

import json
from pathlib import Path

from ..slow_methods import make_registry

STATIC = Path(__file__).resolve().parents[3] / "static_maps"


def test_health_reports_ok_and_the_pool(client):
    r = client.get("/api/health")
    assert r.status_code == 200
    assert r.json() == {"status": "ok", "workers": 2, "ready": 2, "running": 0, "queued": 0}


def test_methods_are_the_registry_names(client):
    r = client.get("/api/methods")
    assert r.status_code == 200 and r.json() == make_registry().names()


def test_one_method_gives_its_description_and_robot_limit(client):
    r = client.get("/api/methods/capped")
    assert r.status_code == 200
    assert r.json() == {"name": "capped", "description": "independent, for at most 2 robots", "max_robots": 2}
    assert client.get("/api/methods/independent").json()["max_robots"] is None
    r = client.get("/api/methods/nope")
    assert r.status_code == 404 and "nope" in r.json()["detail"]


def test_maps_lists_every_shipped_scenario_and_map(client):
    r = client.get("/api/maps")
    assert r.status_code == 200
    entries = {e["name"]: e for e in r.json()}
    for path in STATIC.glob("*.json"):
        doc = json.loads(path.read_text())
        e = entries[path.stem]
        assert e["kind"] == "scenario" and e["file"] == path.name and e["robots"] == len(doc["robots"])
    for path in STATIC.glob("*.map"):
        assert entries[path.name]["kind"] == "map" and entries[path.name]["robots"] is None
    assert entries["hills.npy"]["kind"] == "terrain"
    assert entries["crossing"]["size"] == [20, 30] and entries["crossing"]["resolution"] == 0.5


def test_a_shipped_scenario_is_its_json_and_plans_as_is(client):
    r = client.get("/api/maps/crossing")
    assert r.status_code == 200
    body = r.json()
    assert body["kind"] == "scenario" and body["scenario"] == json.loads((STATIC / "crossing.json").read_text())
    plan = client.post("/api/plan", json={**body["scenario"], "method": "independent"})
    assert plan.status_code == 200 and plan.json()["status"] in ("solved", "infeasible", "unsolved", "timeout")


def test_a_shipped_map_is_described_with_its_rows(client):
    body = client.get("/api/maps/indoor.map").json()
    assert body["kind"] == "map" and body["map"] == {"path": "indoor.map"}
    assert len(body["rows"]) == body["size"][0] == 20 and {len(r) for r in body["rows"]} == {30}
    assert body["obstacle_cells"] == sum(r.count("@") for r in body["rows"]) > 0
    terrain = client.get("/api/maps/hills.npy").json()
    lo, hi = terrain["height_range"]
    assert terrain["kind"] == "terrain" and lo < hi


def test_an_unknown_map_is_404(client):
    r = client.get("/api/maps/atlantis")
    assert r.status_code == 404 and "atlantis" in r.json()["detail"]
