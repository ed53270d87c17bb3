"""The app factory: lifespan (own service, scene), GET /, the OpenAPI schema, and the layers."""

from __future__ import annotations

import subprocess
import sys

from fastapi.testclient import TestClient

from app.api import create_app
from app.api.models import TINY_SCENARIO

OPERATIONS = {
    "health", "list_methods", "get_method", "list_maps", "get_map", "plan", "submit_plan_job", "list_plan_jobs",
    "get_plan_job", "cancel_plan_job", "create_scenario", "list_scenarios", "get_scenario", "replace_scenario",
    "delete_scenario", "post_plan_events", "stream_plan",
}  # fmt: skip


class FakeScene:
    def __init__(self, service, settings):
        self.url = "http://127.0.0.1:8080/"
        self.service = service
        self.closed = False

    def close(self):
        self.closed = True


def test_root_leads_to_the_docs_without_a_scene(client):
    r = client.get("/", follow_redirects=False)
    assert r.status_code == 307 and r.headers["location"] == "/docs"
    assert client.get("/docs").status_code == 200


def test_the_scene_factory_runs_in_the_lifespan_and_root_redirects_to_it(settings, service):
    scenes = []

    def factory(svc, s):
        scenes.append(FakeScene(svc, s))
        return scenes[-1]

    with TestClient(
        create_app(settings, service=service, scene_factory=factory), base_url="http://127.0.0.1"
    ) as client:
        r = client.get("/", follow_redirects=False)
        assert r.status_code == 307 and r.headers["location"] == "http://127.0.0.1:8080/"
        assert scenes[0].service is service and not scenes[0].closed
    assert scenes[0].closed


def test_an_app_without_a_service_starts_and_stops_its_own(settings):
    app = create_app(settings.model_copy(update={"workers": 1}))
    with TestClient(app, base_url="http://127.0.0.1") as client:
        assert client.get("/api/health").json()["workers"] == 1
        service = app.state.service
        assert service.wait_ready(timeout=300)  # the worker loads every compiled planner first (503 until then)
        assert client.post("/api/plan", json=TINY_SCENARIO).json()["status"] == "solved"
    assert service.load["workers"] == 0  # stopped: its pool is closed


def test_openapi_has_stable_operation_ids_and_examples(client):
    schema = client.get("/openapi.json").json()
    ops = {op["operationId"] for path in schema["paths"].values() for op in path.values()}
    assert ops == OPERATIONS
    scenario = schema["components"]["schemas"]["ScenarioIn"]
    assert TINY_SCENARIO in scenario["examples"] and scenario["additionalProperties"] is False
    plan = schema["paths"]["/api/plan"]["post"]
    assert {"200", "422", "429", "503"} <= set(plan["responses"])
    assert "Retry-After" in plan["responses"]["429"]["headers"]


def test_the_examples_are_valid_requests(client):
    for example in client.get("/openapi.json").json()["components"]["schemas"]["ScenarioIn"]["examples"]:
        r = client.post("/api/plan", json=example)
        assert r.status_code == 200, r.text


def test_the_api_does_not_load_viser():
    code = (
        "import sys, app.api, app.cli; print(sorted({m.split('.')[0] for m in sys.modules} & {'viser', 'distributed'}))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
