"""Hill climbing over priority orders: never worse than its start, seeded, executor-independent, anytime."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import given, settings

from planner import ProcessExecutor, SerialExecutor, SolveContext, Status, load_movingai_scenario, solve
from planner import priority_search as ps
from planner.prioritized import PrioritizedPlanner, warm_up

from .helpers import scenario
from .test_prioritized import BAY, BAY_ROBOTS, MAPF, random_scenarios

SHARED = Path(__file__).resolve().parents[2] / "static_maps" / "movingai"


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()  # compile once, so that no time-limited plan below spends its limit compiling


def _movingai(agents: int):
    return load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", agents)


def _samples(plan):
    return [t.samples.tolist() for t in plan.trajectories]


def test_hill_climbing_solves_the_corridor_bay():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    plan = solve(s, method="hill-climbing")
    assert plan.solved and plan.method == "hill-climbing"
    assert {t.robot_id: t.arrival_time for t in plan.trajectories} == {"a": 12.0, "b": 7.0}
    assert plan.diagnostics["initial_objective"] == plan.diagnostics["best_objective"] == 16.0  # Γ = 12 + 4 idle


def test_promoting_the_robot_that_failed_makes_the_order_feasible():
    s = scenario(BAY, [("a", (1, 1), (8, 1)), ("b", (7, 1), (1, 1))], **MAPF)
    assert solve(s, method="prioritized").status is Status.UNSOLVED
    plan = solve(s, method="hill-climbing")
    assert plan.solved and plan.diagnostics["order"] == ["b", "a"]
    assert plan.diagnostics["initial_objective"] is None  # the longest-first order was infeasible


def test_hill_climbing_improves_a_benchmark_instance_with_the_soc_objective():
    s = _movingai(32)
    fixed = solve(s, method="prioritized")
    plan = ps.solve(s, time_limit_s=60.0, seed=0, objective="soc", max_cycles=1, max_jumps=60)
    assert fixed.solved and plan.solved
    assert plan.diagnostics["initial_objective"] == fixed.metrics.sum_of_costs
    assert plan.metrics.sum_of_costs == plan.diagnostics["best_objective"] < fixed.metrics.sum_of_costs
    assert plan.metrics.sum_of_costs >= fixed.diagnostics["lower_bound_sum_of_costs"]


@settings(max_examples=25)
@given(random_scenarios(mapf=True))
def test_property_never_worse_than_the_starting_order_and_valid(s):
    fixed = solve(s, method="prioritized")
    plan = solve(s, method="hill-climbing", time_limit_s=30.0)
    assert "internal error" not in (plan.reason or "")
    if fixed.solved:
        assert plan.solved
        assert plan.metrics.performance_index <= fixed.metrics.performance_index + 1e-9


@settings(max_examples=15)
@given(random_scenarios(mapf=False))
def test_property_disc_model_never_worse_and_valid(s):
    fixed = solve(s, method="prioritized")
    plan = solve(s, method="hill-climbing", time_limit_s=30.0)
    assert "internal error" not in (plan.reason or "")
    if fixed.solved:
        assert plan.solved and plan.metrics.performance_index <= fixed.metrics.performance_index + 1e-9


@settings(max_examples=10)
@given(random_scenarios(mapf=True))
def test_property_the_same_seed_gives_the_same_plan(s):
    a = solve(s, method="hill-climbing", seed=3, time_limit_s=30.0)
    b = solve(s, method="hill-climbing", seed=3, time_limit_s=30.0)
    assert a.status is b.status and _samples(a) == _samples(b)


def test_serial_and_process_executors_give_the_same_plan():
    s = _movingai(24)
    kw = {"time_limit_s": 120.0, "seed": 5, "objective": "soc", "max_cycles": 2, "max_jumps": 16}
    serial = ps.solve(s, context=SolveContext(executor=SerialExecutor()).start(120.0), **kw)
    with ProcessExecutor(2) as ex:
        parallel = ps.solve(s, context=SolveContext(executor=ex).start(120.0), **kw)
    assert serial.solved and not serial.diagnostics["stopped_by_time_limit"]
    assert _samples(serial) == _samples(parallel)
    assert serial.diagnostics["evaluations"] == parallel.diagnostics["evaluations"]


def test_anytime_returns_the_best_plan_at_the_deadline_and_reports_progress():
    s = _movingai(32)
    seen: list[tuple[float, float | None]] = []
    ctx = SolveContext()

    def progress(fraction, best):
        seen.append((fraction, best))
        if len(seen) == 3:
            ctx.deadline = 0.0  # the time limit strikes now

    ctx.progress = progress
    plan = ps.solve(s, time_limit_s=600.0, seed=0, context=ctx.start(600.0), objective="soc")
    assert plan.solved and plan.diagnostics["stopped_by_time_limit"]
    best = [b for _, b in seen]
    assert all(0.0 <= f <= 1.0 for f, _ in seen) and best == sorted(best, reverse=True)
    assert plan.metrics.sum_of_costs == best[-1] <= plan.diagnostics["initial_objective"]


def test_options_are_checked():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    planner = PrioritizedPlanner(s)
    ctx = SolveContext().start(1.0)
    with pytest.raises(ValueError, match="objective"):
        ps.PrioritySearch(planner, objective="makespan", seed=0, context=ctx)
    with pytest.raises(ValueError, match="max_jumps"):
        ps.PrioritySearch(planner, objective="soc", seed=0, context=ctx, max_jumps=0)


def test_a_scenario_without_any_feasible_order_is_unsolved():
    s = scenario(["..", ".."], [("a", (0, 0), (1, 0)), ("b", (1, 0), (0, 0))])  # disc margin: no way past
    plan = solve(s, method="hill-climbing")
    assert plan.status is Status.UNSOLVED  # every order failed; that proves nothing about other plans
    assert plan.reason.startswith("no priority order found in which every robot can plan")


def test_two_robots_mean_two_evaluations_not_thousands():
    """Every order is memoised: on 2 robots there are 2 orders, so 2 plans, and the search stops there."""
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    plan = solve(s, method="hill-climbing", time_limit_s=5.0)
    assert plan.solved
    assert plan.diagnostics["evaluations"] == 2 and plan.diagnostics["orders_evaluated"] == 2
    assert not plan.diagnostics["stopped_by_time_limit"]


def test_no_order_is_evaluated_twice_on_a_larger_instance():
    s = _movingai(64)
    planner = PrioritizedPlanner(s)
    seen = []
    real = planner.plan_order

    def counting(order, **kw):
        seen.append(tuple(order))
        return real(order, **kw)

    planner.plan_order = counting
    search = ps.PrioritySearch(
        planner, objective="gamma", seed=3, context=SolveContext().start(30.0), max_cycles=3, max_jumps=20
    )
    search.run()
    assert len(seen) == len(set(seen)) == search.evaluations == search.orders_evaluated > 20


def test_objective_cycles_and_jumps_come_from_the_scenario_options():
    from planner import MethodOptions, Objective

    s = _movingai(64).replace(options=MethodOptions(objective=Objective.SOC, max_cycles=1, max_jumps=5))
    plan = solve(s, method="hill-climbing", time_limit_s=30.0)
    assert plan.diagnostics["objective"] is Objective.SOC
    assert plan.diagnostics["cycles"] == 1 and plan.diagnostics["evaluations"] == 1 + 5
    # an explicit argument still wins over the scenario's options
    fewer = ps.solve(s, time_limit_s=30.0, seed=0, max_jumps=2)
    assert fewer.diagnostics["evaluations"] == 1 + 2
