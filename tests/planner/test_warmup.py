"""The warm-up exercises every kernel a real plan uses, so that no plan's clock is spent compiling."""

from __future__ import annotations

from planner import Status, solve
from planner.prioritized import PrioritizedPlanner
from planner.warmup import tiny_cases, warm_up


def test_the_warm_up_cases_make_every_method_search():
    cases = tiny_cases()
    for s in cases:
        # the robots' own paths collide: coordination cannot take the independent shortcut, so its search runs
        assert solve(s, method="independent").status is Status.UNSOLVED, s.name
        r = solve(s, method="coordination")
        assert r.solved and not r.diagnostics["coordination"].independent, s.name
    assert {s.connectivity for s in cases} == {4, 8}
    assert any(PrioritizedPlanner(s).terrain_weighted for s in cases)  # the weighted space-time search too


def test_warm_up_reports_its_time_and_takes_a_method_list():
    assert warm_up(methods=["independent"]) >= 0.0
