"""The planning service: jobs on worker processes, progress, cancel, time limits, queue limits."""

from __future__ import annotations

import time

import numpy as np
import pytest

from app.service import JobState, PlanningService, QueueFull, ServiceUnavailable, UnknownJob
from app.settings import Settings
from planner import GridMap, InputError, Robot, Scenario, Status, load_scenario, validate_plan

from .slow_methods import make_registry


@pytest.fixture(scope="module")
def service():
    svc = PlanningService(Settings(workers=2, queue_size=2, max_robots=20), make_registry=make_registry)
    with svc:
        assert svc.wait_ready(timeout=300), "the workers did not warm up"
        yield svc


@pytest.fixture(autouse=True)
def warm(request):
    """Tests that kill a worker leave a fresh one warming up: wait until the pool is ready again."""
    if "service" in request.fixturenames:
        assert request.getfixturevalue("service").wait_ready(timeout=120)


@pytest.fixture(scope="module")
def arena():
    return load_scenario("static_maps/arena.json")


def _wait_state(svc, job_id, states, timeout=10.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        v = svc.get(job_id).view()
        if v.state in states:
            return v
        time.sleep(0.01)
    raise AssertionError(f"job stuck in {svc.get(job_id).state}")


def test_a_job_plans_in_a_worker_and_its_plan_passes_the_validator(service, arena):
    view = service.solve(arena, "independent")
    assert view.state is JobState.DONE and view.progress == 1.0
    assert view.result.status is Status.SOLVED
    validate_plan(arena, view.result)
    assert view.started is not None and view.finished >= view.started


def test_progress_rises_and_the_time_limit_stops_the_job(service, arena):
    seen = []
    job = service.submit(arena, "patient", time_limit_s=0.6, listener=lambda v: seen.append(v.progress))
    assert job.wait(timeout=10)
    v = job.view()
    assert v.state is JobState.DONE and v.result.status is Status.TIMEOUT
    assert len(seen) >= 3 and seen == sorted(seen) and v.best == 42.0
    assert v.finished - v.started <= 0.6 * 1.1 + 0.5  # the 10 % rule, plus the supervisor's polling on a busy CI box


def test_cancel_a_running_job(service, arena):
    job = service.submit(arena, "patient", time_limit_s=30)
    _wait_state(service, job.id, {JobState.RUNNING})
    time.sleep(0.2)
    service.cancel(job.id)
    assert job.wait(timeout=5)
    assert job.view().state is JobState.CANCELLED


def test_a_planner_that_ignores_its_limit_is_killed_and_the_worker_replaced(service, arena):
    job = service.submit(arena, "stubborn", time_limit_s=0.5)
    assert job.wait(timeout=10)
    v = job.view()
    assert v.state is JobState.DONE and v.result.status is Status.TIMEOUT
    assert "time limit" in v.result.reason
    assert service.solve(arena, "independent").state is JobState.DONE  # the pool still works


def test_a_crashing_planner_fails_the_job_not_the_service(service, arena):
    v = service.solve(arena, "crashing")
    assert v.state is JobState.FAILED and "ZeroDivisionError" in v.error
    assert service.solve(arena, "independent").result.solved


def test_queue_limit(service, arena):
    jobs = [service.submit(arena, "patient", time_limit_s=5) for _ in range(4)]  # 2 running + 2 queued
    with pytest.raises(QueueFull) as err:
        service.submit(arena, "patient", time_limit_s=5)
    assert err.value.retry_after > 0
    queued = [j for j in jobs if j.view().state is JobState.QUEUED]
    assert queued
    assert service.cancel(queued[0].id).state is JobState.CANCELLED
    for j in jobs:
        service.cancel(j.id)
    for j in jobs:
        assert j.wait(timeout=5)


def test_requests_over_the_limits_are_input_errors(service, arena):
    with pytest.raises(InputError, match="unknown method"):
        service.submit(arena, "nope")
    with pytest.raises(InputError, match="at most 20") as err:
        service.check(_many_robots(21), "independent")
    assert err.value.field == "robots"
    service.check(_many_robots(20), "independent")
    name, limit = service.check(arena, "independent", time_limit_s=1e9)
    assert name == "independent" and limit == service.settings.max_time_limit_s
    with pytest.raises(UnknownJob):
        service.get("nope")


def _many_robots(n: int) -> Scenario:
    robots = tuple(Robot(f"r{i}", (0.5 + i, 0.5), (0.5 + i, 9.5), 0.3) for i in range(n))
    return Scenario("many", GridMap(np.zeros((10, n), dtype=bool)), robots)


def test_listeners_added_later_hear_the_end_and_views_carry_the_capped_limit(service, arena):
    job = service.submit(arena, "patient", time_limit_s=1e9)
    assert job.view().time_limit_s == service.settings.max_time_limit_s
    ends = []
    job.add_listener(lambda v: ends.append(v.state) if v.final else None)
    _wait_state(service, job.id, {JobState.RUNNING})
    service.cancel(job.id)
    assert job.wait(timeout=5)
    time.sleep(0.1)  # listeners run after the state changes, in the supervisor thread
    assert ends == [JobState.CANCELLED]
    removed = []
    job2 = service.submit(arena, "independent")
    job2.add_listener(removed.append)
    job2.remove_listener(removed.append)
    job2.remove_listener(removed.append)  # removing twice is harmless
    assert job2.wait(timeout=10) and removed == []


def test_stop_tells_waiters_and_a_stopped_service_refuses_work_until_started_again(arena):
    svc = PlanningService(Settings(workers=1, queue_size=1), make_registry=make_registry).start()
    assert svc.wait_ready(timeout=300)
    heard = []
    running = svc.submit(arena, "patient", time_limit_s=30, listener=lambda v: heard.append(v.state))
    queued = svc.submit(arena, "patient", time_limit_s=30, listener=lambda v: heard.append(v.state))
    svc.stop()
    assert running.view().state is queued.view().state is JobState.CANCELLED
    assert heard.count(JobState.CANCELLED) == 2 and svc.load["workers"] == 0
    with pytest.raises(ServiceUnavailable) as err:
        svc.submit(arena, "independent")
    assert err.value.retry_after > 0
    with svc.start():
        assert svc.solve(arena, "independent").result.solved


def test_coordination_asked_for_more_robots_than_its_limit_is_an_input_error():
    limit = PlanningService(Settings()).registry.get("coordination").max_robots
    svc = PlanningService(Settings(max_robots=limit + 5))  # not started: checks need no workers
    with pytest.raises(InputError, match=f"'coordination' takes at most {limit} robots") as err:
        svc.check(_many_robots(limit + 1), "coordination")
    assert err.value.field == "robots"
    assert svc.check(_many_robots(limit), "coordination")[0] == "coordination"


def test_jobs_wait_for_warm_workers():
    svc = PlanningService(Settings(workers=1, queue_size=2), make_registry=make_registry).start()
    try:
        assert svc.load["ready"] == 0  # still loading the planners
        job = svc.submit(load_scenario("static_maps/arena.json"), "independent")
        assert svc.wait_ready(timeout=300) and svc.load["ready"] == 1
        assert job.wait(timeout=30) and job.view().result.solved
        assert job.view().started >= job.view().created
    finally:
        svc.stop()


# ---------------------------------------------------------------------------------------------- hardening
def test_a_planner_killed_past_its_limit_keeps_the_best_plan_it_reported(service, arena):
    job = service.submit(arena, "overrunning", time_limit_s=0.5)
    assert job.wait(timeout=20)
    v = job.view()
    assert v.state is JobState.DONE and v.result.status is Status.SOLVED
    assert "overran its time limit" in v.result.note and v.result.diagnostics["stopped_after_limit"]
    validate_plan(arena, v.result)
    assert v.finished - v.started >= 0.5 + service.settings.stop_grace_s - 0.05  # killed only after the grace
    assert service.solve(arena, "independent").result.solved  # the replacement worker plans


def test_the_kill_comes_after_max_of_10_percent_and_the_grace():
    from app.service import kill_after_s

    assert kill_after_s(2.0, 1.0) == 3.0
    assert kill_after_s(60.0, 1.0) == pytest.approx(66.0)


def test_an_idle_worker_found_dead_is_replaced_before_a_job_goes_to_it(service, arena):
    pool = service._pool
    victim = pool._slots[0]["proc"]
    victim.kill()
    victim.join(timeout=10)
    for _ in range(3):  # every job lands on a live worker
        v = service.solve(arena, "independent")
        assert v.state is JobState.DONE and v.result.solved, v.error


def test_a_worker_that_dies_while_it_warms_up_is_replaced_too(service, arena):
    """Only ready workers were checked: one killed while loading the planners (or out of memory then) stayed a
    zombie, and the pool served with one worker less for good (with every worker so, it never planned again)."""
    pool = service._pool
    pool._slots[0]["proc"].kill()  # idle and ready: replaced by a fresh one, which warms up
    t0 = time.monotonic()
    while pool._slots[0]["ready"] or not pool._slots[0]["proc"].is_alive():
        assert time.monotonic() - t0 < 30, "the idle worker was not replaced"
        time.sleep(0.01)
    warming = pool._slots[0]["proc"]
    warming.kill()
    warming.join(timeout=10)
    assert service.wait_ready(timeout=120), "the worker killed while warming up was never replaced"
    assert pool._slots[0]["proc"] is not warming
    v = service.solve(arena, "independent")
    assert v.state is JobState.DONE and v.result.solved, v.error


def test_a_job_whose_worker_died_before_starting_it_goes_to_another(service, arena):
    import os
    import signal

    pool = service._pool
    assert service.wait_ready(timeout=120)
    first = pool._slots[0]["proc"]
    os.kill(first.pid, signal.SIGSTOP)  # alive, but it will never read its task
    try:
        job = service.submit(arena, "independent")
        assert service._slot_of(job) == 0
    finally:
        os.kill(first.pid, signal.SIGKILL)
    assert job.wait(timeout=60)
    v = job.view()
    assert v.state is JobState.DONE and v.result.solved, v.error


def test_finished_jobs_keep_a_summary_and_leave_after_their_ttl(arena):
    settings = Settings(workers=1, queue_size=4, job_ttl_s=1.0, job_history=100)
    with PlanningService(settings, make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300)
        job = svc.submit(arena, "independent")
        assert job.wait(timeout=30)
        assert job.paths is None and job.incumbent is None  # what a finished job no longer needs is let go
        assert svc.get(job.id).view().scenario_name == arena.name
        t0 = time.monotonic()
        while job.id in {v.id for v in svc.jobs()} and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        with pytest.raises(UnknownJob):
            svc.get(job.id)
        assert time.monotonic() - t0 >= 0.5


def test_the_job_count_bounds_the_history_too(arena):
    with PlanningService(Settings(workers=1, queue_size=8, job_history=3), make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300)
        jobs = [svc.submit(arena, "independent") for _ in range(5)]
        for j in jobs:
            assert j.wait(timeout=30)
        svc.submit(arena, "independent").wait(timeout=30)
        assert len(svc.jobs()) <= 3


def test_the_map_cells_of_kept_jobs_are_bounded(arena):
    h, w = arena.grid.shape
    settings = Settings(workers=1, queue_size=8, job_history_cells=2 * h * w)
    with PlanningService(settings, make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300)
        jobs = [svc.submit(arena, "independent") for _ in range(4)]
        for j in jobs:
            assert j.wait(timeout=30)
        t0 = time.monotonic()
        while len(svc.jobs()) > 2 and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        assert [v.id for v in svc.jobs()] == [j.id for j in jobs[-2:]]  # the oldest went first


def test_the_bytes_of_kept_plans_are_bounded_and_the_newest_stays():
    """A 1 x 900 000 corridor is under a MiB of map but its plan is 21 MB of trajectory (a sample a cell): kept
    jobs were bounded by count and map cells only, so such plans piled up by the gigabyte."""
    corridor = Scenario(
        "corridor", GridMap(np.zeros((1, 3000), dtype=bool), 1.0), (Robot("a", (0.5, 0.5), (2999.5, 0.5), 0.35),)
    )
    plan_bytes = 3000 * 3 * 8
    settings = Settings(workers=1, queue_size=8, job_history_bytes=int(2.5 * plan_bytes))
    with PlanningService(settings, make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300)
        jobs = []
        for _ in range(4):
            jobs.append(svc.submit(corridor, "independent"))
            assert jobs[-1].wait(timeout=60) and jobs[-1].view().result.solved
        t0 = time.monotonic()
        while len(svc.jobs()) > 2 and time.monotonic() - t0 < 10:
            time.sleep(0.1)
        assert [v.id for v in svc.jobs()] == [j.id for j in jobs[-2:]]  # the oldest went first
    with PlanningService(Settings(workers=1, job_history_bytes=1), make_registry=make_registry) as svc:
        assert svc.wait_ready(timeout=300)
        job = svc.submit(corridor, "independent")
        assert job.wait(timeout=60)
        time.sleep(1.5)  # an eviction round or more
        assert svc.get(job.id).view().result.solved  # alone over the budget, and still there to be read


def test_a_job_whose_worker_dies_while_running_it_runs_again_on_another_and_says_so(service, arena, tmp_path):
    """Issue 22: a worker killed mid-job (from outside, or out of memory) failed its job at once."""
    job = service.submit(arena.replace(name=str(tmp_path / "died-once")), "dying")
    assert job.wait(timeout=120)
    v = job.view()
    assert v.state is JobState.DONE and v.result.solved and v.retries == 1, (v.state, v.error)
    validate_plan(arena, v.result)
    assert service.wait_ready(timeout=120)
    job = service.submit(arena.replace(name="always"), "always-dying")
    assert job.wait(timeout=120)
    v = job.view()
    assert v.state is JobState.FAILED and v.retries == 1
    assert v.error == "internal error: the worker process died (also when retried on another worker: 1x)"
