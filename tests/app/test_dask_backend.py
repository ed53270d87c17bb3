"""The Dask backend on a ``distributed.LocalCluster`` (2 worker processes): the same plans as local processes,
candidate evaluations on the cluster, progress, cancel, crashes and overruns."""

from __future__ import annotations

import os
import time

import pytest

from app.service import JobState, PlanningService, ProcessPool
from app.settings import Settings
from planner import load_scenario, validate_plan

from .slow_methods import make_registry, whoami

distributed = pytest.importorskip("distributed")

from app.dask_backend import DaskExecutor, DaskPool  # noqa: E402  (needs distributed)

SETTINGS = Settings(workers=2, queue_size=4)


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
    ) as c:
        yield c


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster, set_as_default=False) as c:
        yield c


@pytest.fixture(scope="module")
def dask_service(client):
    pool = DaskPool(client, SETTINGS.workers, make_registry=make_registry)
    with PlanningService(SETTINGS, make_registry=make_registry, pool=pool) as svc:
        yield svc


@pytest.fixture(scope="module")
def scenarios():
    return [load_scenario(f"static_maps/{name}.json") for name in ("arena", "crossing", "warehouse")]


def _plan(result):
    d = result.to_dict(diagnostics=True)
    if "metrics" in d:
        d["metrics"].pop("planning_time_s")
    return d


def test_plans_on_the_cluster_equal_the_local_process_results(dask_service, scenarios):
    pool = ProcessPool(1, make_registry=make_registry)
    with PlanningService(SETTINGS, make_registry=make_registry, pool=pool) as local:
        for s in scenarios:
            on_dask, on_local = dask_service.solve(s, "independent"), local.solve(s, "independent")
            assert on_dask.state is on_local.state is JobState.DONE
            assert _plan(on_dask.result) == _plan(on_local.result), s.name
            if on_dask.result.solved:
                validate_plan(s, on_dask.result)


def test_candidate_evaluations_run_on_the_cluster(dask_service, client, scenarios):
    view = dask_service.solve(scenarios[0], "fanout")
    diag = view.result.diagnostics
    assert view.result.solved and diag["executor"] == "DaskExecutor"
    workers = set(client.run(os.getpid).values())
    assert set(diag["candidate_pids"]) <= workers and os.getpid() not in diag["candidate_pids"]


def test_progress_rises_and_the_time_limit_stops_the_job(dask_service, scenarios):
    seen = []
    job = dask_service.submit(scenarios[0], "patient", time_limit_s=0.6, listener=lambda v: seen.append(v.progress))
    assert job.wait(timeout=20)
    v = job.view()
    assert v.state is JobState.DONE and v.result.status.value == "timeout"
    assert len(seen) >= 3 and seen == sorted(seen) and v.best == 42.0


def test_cancel_reaches_the_task(dask_service, scenarios):
    job = dask_service.submit(scenarios[0], "patient", time_limit_s=30)
    while job.view().progress == 0.0:  # running on a worker and reporting
        time.sleep(0.02)
    dask_service.cancel(job.id)
    assert job.wait(timeout=5)
    v = job.view()
    assert v.state is JobState.CANCELLED and v.result is not None and "cancelled" in v.result.reason


def test_a_crash_fails_the_job_and_an_overrun_restarts_the_worker(dask_service, client, scenarios):
    crashed = dask_service.solve(scenarios[0], "crashing")
    assert crashed.state is JobState.FAILED and "ZeroDivisionError" in crashed.error
    before = set(client.run(os.getpid).values())
    stubborn = dask_service.submit(scenarios[0], "stubborn", time_limit_s=0.5)
    assert stubborn.wait(timeout=10)
    assert stubborn.view().result.status.value == "timeout" and "time limit" in stubborn.view().result.reason
    assert dask_service.solve(scenarios[0], "independent").result.solved  # the other worker goes on
    t0 = time.monotonic()
    while True:  # the nanny replaces the stuck worker's process
        after = set(client.run(os.getpid).values())
        if len(after) == 2 and len(after & before) == 1:
            break
        assert time.monotonic() - t0 < 60, (before, after)
        time.sleep(0.2)


def test_the_app_runs_on_a_dask_scheduler_given_by_address(cluster, tmp_path, scenarios):
    from fastapi.testclient import TestClient

    from app.api import create_app
    from planner import scenario_to_dict

    settings = Settings(workers=1, dask_scheduler=cluster.scheduler_address, db_path=tmp_path / "s.sqlite3")
    with TestClient(create_app(settings, make_registry=make_registry), base_url="http://127.0.0.1") as api:
        body = {**scenario_to_dict(scenarios[0]), "method": "independent"}
        plan = api.post("/api/plan", json=body).json()
    local = PlanningService(settings.model_copy(update={"dask_scheduler": None}), make_registry=make_registry)
    with local:
        expected = local.solve(scenarios[0], "independent").result.to_dict()
    plan["metrics"].pop("planning_time_s")
    expected["metrics"].pop("planning_time_s")
    assert {k: v for k, v in plan.items() if k != "reason"} == {k: v for k, v in expected.items() if k != "reason"}


def test_the_executor_maps_in_order_on_a_client(client):
    ex = DaskExecutor(client)
    assert ex.workers == 2
    assert ex.map(abs, [-3, 1, -2]) == [3, 1, 2]
    assert ex.map(whoami, [0]) == [os.getpid()]  # a single item runs in place
