"""Answers with a large plan are written a chunk of samples at a time, one at a time, and finished jobs' once:
the same bytes as the ordinary answer path."""

from __future__ import annotations

import time

import pytest

from app.api import documents

from .conftest import tiny

CORRIDOR = 1999  # cells (the test service plans on at most 2000): a plan of 1999 samples


def _corridor(**changes) -> dict:
    return tiny(
        map={"rows": ["." * CORRIDOR]},
        robots=[{"id": "a\u0000b", "start": [0.5, 0.5], "goal": [CORRIDOR - 0.5, 0.5]}],
        **changes,
    )


def _done(client, job: str) -> None:
    t0 = time.monotonic()
    while client.get(f"/api/plans/{job}").json()["status"] != "done":
        assert time.monotonic() - t0 < 30
        time.sleep(0.05)


@pytest.mark.parametrize(
    ("query", "sync"), [("", ""), ("?diagnostics=true", "?diagnostics=true"), ("?version=0&diagnostics=false", "")]
)
def test_a_large_plans_answer_is_the_ordinary_answer_byte_for_byte(client, monkeypatch, query, sync):
    job = client.post("/api/plans", json=_corridor()).json()["id"]
    _done(client, job)
    monkeypatch.setattr(documents, "LARGE_PLAN", 10**9)
    ordinary = client.get(f"/api/plans/{job}{query}")
    ordinary_sync = client.post(f"/api/plan{sync}", json=_corridor())
    monkeypatch.setattr(documents, "LARGE_PLAN", 1000)
    monkeypatch.setattr(documents, "CHUNK", 7)  # chunks that do not divide the samples
    large = client.get(f"/api/plans/{job}{query}")
    large_sync = client.post(f"/api/plan{sync}", json=_corridor())
    assert large.status_code == ordinary.status_code == 200
    assert large.headers["content-type"] == ordinary.headers["content-type"]
    assert large.content == ordinary.content
    assert len(large.json()["plan"]["robots"][0]["trajectory"]) == CORRIDOR
    ordinary_plan, large_plan = ordinary_sync.json(), large_sync.json()
    for plan in (ordinary_plan, large_plan):
        plan["metrics"].pop("planning_time_s")  # two plannings
        (plan.get("diagnostics") or {}).pop("timing", None)
    assert list(large_plan) == list(ordinary_plan) and large_plan == ordinary_plan


def test_a_finished_large_plan_is_written_once(client, monkeypatch):
    monkeypatch.setattr(documents, "LARGE_PLAN", 1000)
    made = []
    real = documents.plan_document
    monkeypatch.setattr("app.api.routers.repairs.plan_document", lambda *a, **k: made.append(1) or real(*a, **k))
    job = client.post("/api/plans", json=_corridor()).json()["id"]
    _done(client, job)
    first = [client.get(f"/api/plans/{job}").content for _ in range(5)]
    assert len(set(first)) == 1 and len(made) == 1
    client.get(f"/api/plans/{job}?diagnostics=true")
    assert len(made) == 2
