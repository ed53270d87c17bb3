"""Method auto, a portfolio: every method that takes the robots runs, the lowest-Γ validated plan wins, and the
note and diagnostics list every candidate. And the corridor swap with one side bay across all methods (issue 4)."""

from __future__ import annotations

import os

import pytest

from planner import SerialExecutor, SolveContext, Status, default_registry, load_scenario, solve, validate_plan
from planner.coordination import MAX_ROBOTS
from planner.instances import random_instance

from .helpers import scenario

#: auto's members on the shipped registry: its portfolio's registered methods, in order
MEMBERS = ["coordination", "hill-climbing", "lacam", "lns"]


@pytest.fixture(scope="module")
def corridor_bay():
    return load_scenario("static_maps/corridor-bay.json")


def test_the_corridor_swap_with_a_side_bay(corridor_bay):
    assert solve(corridor_bay, method="independent").status is Status.UNSOLVED
    coord = solve(corridor_bay, method="coordination")
    assert coord.status is Status.UNSOLVED and "deadlock" in coord.reason
    for method in ("prioritized", "hill-climbing", "auto", "lacam"):
        r = solve(corridor_bay, method=method, time_limit_s=10)
        assert r.solved, (method, r.reason)
        validate_plan(corridor_bay, r)
        # one robot ducks into the bay (row 2, col 2: centre (2.5, 2.5)) to let the other pass
        ducked = [
            t.robot_id for t in r.trajectories if any(abs(x - 2.5) < 1e-9 and abs(y - 2.5) < 1e-9 for x, y in t.xy)
        ]
        assert len(ducked) == 1, method
    r = solve(corridor_bay, method="auto", time_limit_s=10)
    assert r.method == "hill-climbing"
    auto = r.diagnostics["auto"]
    assert auto.ran == "hill-climbing" and [c.method for c in auto.candidates] == MEMBERS[:3]  # 8-connected
    coord_c, hc_c = auto.candidates[:2]
    assert coord_c.status is Status.UNSOLVED and "deadlock" in coord_c.reason and coord_c.performance_index is None
    assert hc_c.status is Status.SOLVED and hc_c.performance_index == pytest.approx(r.metrics.performance_index)
    assert r.note.startswith("auto chose hill-climbing: lowest Γ of the candidates: coordination unsolved (deadlock")
    assert r.to_dict()["note"] == r.note
    assert r.to_dict(diagnostics=True)["diagnostics"]["auto"]["candidates"][0]["status"] == "unsolved"


def test_auto_returns_the_lowest_gamma_of_its_candidates():
    """Where coordination solves but hill climbing finds a better plan (the crossing: 22.84 vs 17.76), auto
    returns hill climbing's, and every candidate's Γ is in the note."""
    crossing = load_scenario("static_maps/crossing.json")
    r = solve(crossing, method="auto", time_limit_s=10)
    coord = solve(crossing, method="coordination", time_limit_s=10)
    hc = solve(crossing, method="hill-climbing", time_limit_s=10)
    assert coord.solved and hc.solved
    best = min(coord.metrics.performance_index, hc.metrics.performance_index)
    assert r.solved and r.metrics.performance_index == pytest.approx(best)
    assert r.method == "hill-climbing"
    cands = {c.method: c.performance_index for c in r.diagnostics["auto"].candidates}
    assert cands["coordination"] == pytest.approx(coord.metrics.performance_index)
    assert f"coordination Γ {coord.metrics.performance_index:.2f}" in r.note


def test_auto_keeps_coordination_when_its_plan_is_best():
    s = scenario(["......", "......", "......"], [("a", (0, 1), (5, 1)), ("b", (2, 0), (2, 2))])
    r = solve(s, method="auto")
    coord = solve(s, method="coordination")
    hc = solve(s, method="hill-climbing")
    assert coord.metrics.performance_index <= hc.metrics.performance_index
    assert r.solved and r.method == "coordination"  # ties go to the first member
    assert r.metrics.performance_index == pytest.approx(coord.metrics.performance_index)
    assert r.diagnostics["auto"].ran == "coordination"


def test_auto_goes_without_coordination_beyond_its_limit():
    s = random_instance(load_scenario("static_maps/warehouse.json").grid, MAX_ROBOTS + 2, seed=1, method="auto")
    r = solve(s, time_limit_s=10)
    assert r.solved and r.method == "hill-climbing"
    assert f"coordination takes at most {MAX_ROBOTS} robots, not {MAX_ROBOTS + 2}" in r.note
    assert [c.method for c in r.diagnostics["auto"].candidates] == ["hill-climbing", "lacam"]  # 8-connected
    validate_plan(s, r)


def test_lns_leaves_its_core_to_the_others_where_it_would_only_rerun_lacam():
    """On an 8-connected map lacam's disc-mode plan is off lns's lattice (lns would rerun lacam's own search):
    auto skips lns and says why. On a 4-connected MAPF map lns refines lacam's plan, and runs."""
    eight = scenario(["......", "......", "......"], [("a", (0, 1), (5, 1)), ("b", (2, 0), (2, 2))])
    r = solve(eight, method="auto", time_limit_s=3.0)
    assert [c.method for c in r.diagnostics["auto"].candidates] == MEMBERS[:3]
    assert "lns skipped: lacam's 8-connected disc-mode plan is off lns's lattice" in r.note
    four = eight.replace(connectivity=4, safety_margin=0.0)
    r = solve(four, method="auto", time_limit_s=3.0)
    assert [c.method for c in r.diagnostics["auto"].candidates] == MEMBERS and "lns skipped" not in (r.note or "")


def test_auto_portfolio_is_built_over_the_registry():
    """A method registered later joins auto when it is in the portfolio; one that is not registered is skipped."""
    from planner import MethodInfo, PlanResult, Registry
    from planner.auto import PORTFOLIO, Member, Portfolio

    assert [m.name for m in PORTFOLIO][:2] == ["coordination", "hill-climbing"]
    reg = Registry()
    calls = []

    def fake(scenario, *, time_limit_s, seed, context=None):
        calls.append(time_limit_s)
        return PlanResult.failure(Status.TIMEOUT, "fake", "gave up")

    reg.add(MethodInfo("fake", fake, "a fake"))
    reg.add(MethodInfo("independent", default_registry().get("independent").planner, "baseline"))
    auto = Portfolio(reg, (Member("not-registered"), Member("fake"), Member("independent")))
    reg.add(MethodInfo("auto", auto, "portfolio"))
    s = scenario(["......", "......", "......"], [("a", (0, 1), (5, 1)), ("b", (0, 2), (5, 2))])
    r = solve(s, method="auto", registry=reg, time_limit_s=4.0, context=SolveContext(executor=SerialExecutor()))
    assert r.solved and r.method == "independent" and len(calls) == 1
    assert calls[0] == pytest.approx(2.0, abs=0.1)  # serial: half the time, two members share it
    assert [c.method for c in r.diagnostics["auto"].candidates] == ["fake", "independent"]
    assert "fake timeout (gave up)" in r.note and r.diagnostics["auto"].mode == "serial"
    calls.clear()
    r = solve(s, method="auto", registry=reg, time_limit_s=4.0)  # no executor given: threads, the whole limit each
    assert r.solved and r.diagnostics["auto"].mode == ("threads" if (os.cpu_count() or 1) >= 2 else "serial")
    if r.diagnostics["auto"].mode == "threads":
        assert calls[0] == pytest.approx(4.0, abs=0.1)


def test_auto_when_coordination_only_ran_out_of_time_says_timeout_not_deadlock():
    arena9 = load_scenario("static_maps/arena-9.json")
    r = solve(arena9, method="auto", time_limit_s=1.0)
    coord = next(c for c in r.diagnostics["auto"].candidates if c.method == "coordination")
    if coord.status is Status.TIMEOUT:  # on a fast machine coordination may finish within its half
        assert "deadlock" not in r.note and "coordination timeout" in r.note


def test_auto_compares_by_the_sum_of_costs_when_the_options_say_so():
    from planner import MethodOptions, Objective

    crossing = load_scenario("static_maps/crossing.json").replace(options=MethodOptions(objective=Objective.SOC))
    r = solve(crossing, method="auto", time_limit_s=10)
    assert r.diagnostics["auto"].objective is Objective.SOC
    socs = [c.sum_of_costs for c in r.diagnostics["auto"].candidates if c.sum_of_costs is not None]
    assert r.metrics.sum_of_costs == pytest.approx(min(socs))
    assert "lowest sum of costs" in r.note


def test_auto_reports_progress_over_the_whole_run(corridor_bay):
    seen = []
    r = solve(corridor_bay, method="auto", time_limit_s=5, context=SolveContext(progress=lambda f, b: seen.append(f)))
    assert r.solved and seen and seen == sorted(seen) and 0.0 <= seen[0] and seen[-1] <= 1.0


def test_a_member_that_never_got_time_says_it_did_not_start():
    import time as _time

    from planner import MethodInfo, PlanResult, Registry
    from planner.auto import Member, Portfolio

    def hog(scenario, *, time_limit_s, seed, context=None):
        _time.sleep(context.time_left() + 0.05)  # overruns its whole budget
        return PlanResult.failure(Status.TIMEOUT, "hog", "ran out of time")

    reg = Registry()
    reg.add(MethodInfo("hog", hog, "uses all the time"))
    reg.add(MethodInfo("independent", default_registry().get("independent").planner, "baseline"))
    reg.add(MethodInfo("auto", Portfolio(reg, (Member("hog", share=1e9), Member("independent"))), "portfolio"))
    s = scenario(["......", "......", "......"], [("a", (0, 1), (5, 1)), ("b", (0, 2), (5, 2))])
    r = solve(s, method="auto", registry=reg, time_limit_s=0.3, context=SolveContext(executor=SerialExecutor()))
    assert r.status is Status.TIMEOUT
    second = r.diagnostics["auto"].candidates[1]
    assert second.method == "independent" and second.status is Status.TIMEOUT
    assert second.reason == "not started: no time was left for this method"
    assert "deadlock" not in r.reason and "independent timeout (not started" in r.reason
