"""Large neighbourhood search: strict refinement, collision-tolerant repair, never worse, seeded, always valid."""

from __future__ import annotations

import dataclasses
import functools
import itertools
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings

from planner import (
    PlanResult,
    SolveContext,
    Status,
    Trajectory,
    lacam,
    lns,
    load_movingai_scenario,
    prioritized,
    solve,
    validate_plan,
)
from planner import _lns_core as lcore
from planner.errors import NoPathError
from planner.grid import padded_cell
from planner.methods import default_registry
from planner.prioritized import OrderResult, PrioritizedPlanner, warm_up
from planner.registry import MethodInfo, Registry
from planner.warmup import repair_case

from .helpers import scenario
from .test_prioritized import MAPF, random_scenarios

SHARED = Path(__file__).resolve().parents[2] / "static_maps" / "movingai"

# A corridor with one bay above its middle cell: a (left end) and b (right end) each go to the cell next to
# the other's start. The first robot planned takes its shortest path and then rests at its goal, which the
# other needs to pass: prioritized planning fails in both orders. A plan exists: a pulls into the bay.
CROSS = ["@@@@@@@", "@@@.@@@", "@.....@", "@@@@@@@"]
CROSS_ROBOTS = [("a", (1, 2), (4, 2)), ("b", (5, 2), (2, 2))]


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()
    # and LNS2's soft search, which the timed repair tests below reach (compiling it took their limit once)
    lns.solve(repair_case(), time_limit_s=10.0, seed=0, initial="prioritized", max_iterations=1)


def _bad_plan(s, waits: int):
    """Robot 0 waits ``waits`` steps at its start before its earliest path; the others plan after it."""
    p = PrioritizedPlanner(s)
    res = p.plan_order(range(s.n_robots))
    path = res.paths[0]
    delayed = p.path(0, [(0, tuple(_cell(s, s.robots[0].start)))] + [
        (int(k) + waits, _node_cell(p, n)) for k, n in zip(path.steps, path.nodes, strict=True)
    ])  # fmt: skip
    bad = OrderResult(res.order, (delayed, *res.paths[1:]), (), 0)
    return p, p.to_plan(bad, "prioritized")


def _cell(s, xy):
    return s.grid.world_to_cell(np.asarray(xy))


def _node_cell(p, node):
    return tuple(int(v) for v in padded_cell(int(node), p._wp))


def test_refine_strictly_improves_a_deliberately_bad_plan():
    s = scenario(["......", "......", "......"], [("a", (0, 0), (5, 0)), ("b", (0, 2), (5, 2))], **MAPF)
    _, bad = _bad_plan(s, waits=4)
    validate_plan(s, bad)
    assert {t.robot_id: t.arrival_time for t in bad.trajectories} == {"a": 9.0, "b": 5.0}
    out = lns.refine(s, bad, time_limit_s=10.0, seed=0, objective="soc", max_iterations=20)
    validate_plan(s, out)
    assert {t.robot_id: t.arrival_time for t in out.trajectories} == {"a": 5.0, "b": 5.0}  # both optimal
    assert out.diagnostics["lns"]["accepted_moves"] >= 1
    assert out.diagnostics["lns"]["best_objective"] == 10.0 < out.diagnostics["lns"]["initial_objective"] == 14.0


def test_refine_gamma_counts_idle_time():
    s = scenario([".....", "....."], [("a", (0, 0), (4, 0)), ("b", (0, 1), (2, 1))], **MAPF)
    _, bad = _bad_plan(s, waits=2)  # a: Γ = makespan 6 + idle 2
    out = lns.refine(s, bad, time_limit_s=10.0, seed=1, max_iterations=10)
    d = out.diagnostics["lns"]
    assert (d["initial_objective"], d["best_objective"]) == (8.0, 4.0)


def test_prioritized_fails_in_every_order_on_the_crossing_bay():
    s = scenario(CROSS, CROSS_ROBOTS, **MAPF)
    p = PrioritizedPlanner(s)
    for order in itertools.permutations(range(s.n_robots)):
        assert not p.plan_order(order).feasible
    assert not solve(s, method="hill-climbing", time_limit_s=5.0).solved


def test_repair_solves_where_every_priority_order_fails():
    s = scenario(CROSS, CROSS_ROBOTS, **MAPF)
    plan = lns.solve(s, time_limit_s=3.0, seed=0, initial="prioritized")  # lacam would solve it at once
    assert plan.solved, plan.reason
    validate_plan(s, plan)
    d = plan.diagnostics
    assert d["start"] == "repair" and d["initial_status"] == "infeasible"
    assert d["initial_colliding_pairs"] == 1  # the second robot planned runs into the first


def test_repair_timeout_is_never_an_unsafe_plan():
    s = load_movingai_scenario(SHARED / "room-32-32-4.map", SHARED / "room-32-32-4-random-1.scen", 256)
    plan = lns.solve(s, time_limit_s=0.5, seed=0, initial="prioritized")  # prioritized fails: repair
    assert plan.status is Status.TIMEOUT and not plan.trajectories
    assert "time limit" in plan.reason


def test_collision_counts_follow_the_planner_rules():
    """MAPF mode: a vertex conflict and a swap are collisions, following one cell behind is not."""
    s = scenario(["....."], [("a", (0, 0), (2, 0)), ("b", (2, 0), (0, 0)), ("c", (4, 0), (3, 0))], **MAPF)
    p = PrioritizedPlanner(s)
    search = lns.LNSSearch(p, seed=0)
    search.load(
        [
            p.path(0, [(0, (0, 0)), (2, (0, 2))]),
            p.path(1, [(0, (0, 2)), (2, (0, 0))]),
            p.path(2, [(0, (0, 4)), (1, (0, 3))]),
        ]
    )
    assert search._graph() == {0: {1}, 1: {0}}  # both in cell 1 at step 1
    s = scenario(["....."], [("a", (0, 0), (1, 0)), ("b", (1, 0), (0, 0))], **MAPF)
    p = PrioritizedPlanner(s)
    search = lns.LNSSearch(p, seed=0)
    search.load([p.path(0, [(0, (0, 0)), (1, (0, 1))]), p.path(1, [(0, (0, 1)), (1, (0, 0))])])
    assert search._graph() == {0: {1}, 1: {0}}  # a swap
    s = scenario(["....."], [("a", (0, 0), (3, 0)), ("b", (1, 0), (4, 0))], **MAPF)
    p = PrioritizedPlanner(s)
    search = lns.LNSSearch(p, seed=0)
    search.load([p.path(0, [(0, (0, 0)), (3, (0, 3))]), p.path(1, [(0, (0, 1)), (3, (0, 4))])])
    assert search._graph() == {}  # following


def test_disc_mode_counts_by_disc_geometry():
    s = scenario(["....", "...."], [("a", (0, 0), (3, 1)), ("b", (3, 0), (0, 1))], safety_margin=0.05)
    p = PrioritizedPlanner(s)
    assert p.collision_model == "disc"
    search = lns.LNSSearch(p, seed=0)
    search.load([p.path(0, [(0, (0, 0)), (3 * p.steps_per_cell, (0, 3)), (4 * p.steps_per_cell, (1, 3))]),
                 p.path(1, [(0, (0, 3)), (3 * p.steps_per_cell, (0, 0)), (4 * p.steps_per_cell, (1, 0))])])  # fmt: skip
    assert search._graph() == {0: {1}, 1: {0}}


def test_lns_never_worse_than_its_initial_plan_and_seeded():
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 48)
    init = solve(s, method="prioritized", time_limit_s=10.0)
    runs = [
        solve(
            s,
            method="lns",
            time_limit_s=30.0,
            seed=3,
            registry=_registry(objective="soc", max_iterations=60, initial="prioritized"),
        )
        for _ in range(2)
    ]
    assert all(r.solved for r in runs)
    assert runs[0].metrics.sum_of_costs <= init.metrics.sum_of_costs
    assert runs[0].diagnostics["initial_objective"] == init.metrics.sum_of_costs
    assert [t.samples.tolist() for t in runs[0].trajectories] == [t.samples.tolist() for t in runs[1].trajectories]


def test_lattice_paths_round_trip_and_reject_off_lattice_plans():
    s = scenario(["......", "......"], [("a", (0, 0), (5, 1)), ("b", (5, 0), (0, 1))], safety_margin=0.05)
    p = PrioritizedPlanner(s)
    plan = solve(s, method="prioritized")
    paths = lns.lattice_paths(p, plan)
    res = p.plan_order(p.longest_first())
    assert paths is not None
    for a, b in zip(paths, res.paths, strict=True):
        assert a.arrival == b.arrival and abs(a.length - b.length) < 1e-9
    coord = solve(s, method="independent")
    if coord.solved:
        out = lns.refine(s, coord, time_limit_s=1.0, seed=0)
        assert out is coord or "lns" in out.diagnostics


def test_visits_index_lists_each_robot_once_per_cell():
    cells = np.array([3, 3, 4, 4, 3, 5], dtype=np.int64)
    ptr, rob = lcore.visits(cells, np.array([0, 3]), np.array([2, 2]), 2, 6)
    assert [sorted(rob[ptr[c] : ptr[c + 1]].tolist()) for c in range(6)] == [[], [], [], [0, 1], [0, 1], [1]]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_scenarios(mapf=True))
def test_lns_plans_pass_the_validator_mapf(s):
    _check_valid(s)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_scenarios(mapf=False))
def test_lns_plans_pass_the_validator_disc(s):
    _check_valid(s)


def _check_valid(s):
    try:
        PrioritizedPlanner(s)
    except NoPathError:  # a robot without any path: not what this property is about
        assume(False)
    plan = solve(s, method="lns", time_limit_s=2.0, seed=0, registry=_registry(max_iterations=15))
    assert "validation_error" not in plan.diagnostics
    assert plan.status in (Status.SOLVED, Status.TIMEOUT), plan.reason
    assume(plan.solved)  # some drawn instances have no plan at all
    validate_plan(s, plan)


def _registry(**kw):
    reg = Registry()
    for info in default_registry():
        reg.add(
            MethodInfo("lns", functools.partial(lns.solve, **kw), "lns, fixed parameters")
            if info.name == "lns"
            else info
        )
    return reg


def test_an_off_lattice_initial_plan_is_returned_unrefined():
    s = scenario(["......", "......"], [("a", (0, 0), (5, 0)), ("b", (0, 1), (5, 1))], safety_margin=0.05)

    def slow(scenario, *, time_limit_s, seed, context=None):  # independent's plan at 1/1.1 of the speed
        plan = solve(scenario, method="independent")
        trajs = [Trajectory(t.robot_id, t.radius, t.speed, t.samples * [1.1, 1.0, 1.0]) for t in plan.trajectories]
        return PlanResult.success(scenario, "slow", trajs)

    plan = solve(s, method="lns", time_limit_s=5.0, seed=0, registry=_registry(initial=slow))
    assert plan.solved and plan.method == "lns"
    assert "off the space-time lattice" in plan.diagnostics["lns"]
    assert plan.metrics.makespan == pytest.approx(5.5)


# ------------------------------------------------------------------------------- lacam's first solution
def _same_paths(p, a, b):
    pa, pb = lns.lattice_paths(p, a), lns.lattice_paths(p, b)
    assert pa is not None and pb is not None
    return all(
        x.nodes.tolist() == y.nodes.tolist() and x.steps.tolist() == y.steps.tolist()
        for x, y in zip(pa, pb, strict=True)
    )


def test_lacam_is_asked_for_its_first_solution_only():
    assert lns.has_first_solution_mode(lacam.solve)
    assert lns.has_first_solution_mode(functools.partial(lacam.solve, seed=1))
    assert not lns.has_first_solution_mode(prioritized.solve)


def test_lns_starts_from_lacams_first_solution_then_never_worse():
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 64)
    p = PrioritizedPlanner(s)
    first = solve(s, method="lacam", time_limit_s=30.0, seed=2, registry=_lacam_registry(anytime=False))
    assert first.solved
    assert first.diagnostics["first_sum_of_costs"] == first.metrics.sum_of_costs  # it stopped at the first
    start = solve(s, method="lns", time_limit_s=30.0, seed=2, registry=_registry(objective="soc", max_iterations=0))
    assert start.solved and start.diagnostics["initial_mode"] == "first"
    assert _same_paths(p, start, first)  # exactly lacam's first solution
    assert start.diagnostics["initial_objective"] == first.metrics.sum_of_costs
    socs = []
    for n in (20, 120):
        r = solve(s, method="lns", time_limit_s=60.0, seed=2, registry=_registry(objective="soc", max_iterations=n))
        assert r.solved and r.diagnostics["iterations"] == n
        socs.append(r.metrics.sum_of_costs)
    assert socs[1] <= socs[0] <= first.metrics.sum_of_costs
    assert socs[1] < first.metrics.sum_of_costs  # 120 iterations improve a first LaCAM plan of 64 agents


def test_lacams_four_connected_disc_plans_are_refined():
    s = scenario(
        ["........", "........", "...@@...", "........"],
        [("a", (0, 0), (7, 3)), ("b", (7, 0), (0, 3)), ("c", (0, 3), (7, 0))],
        safety_margin=0.05,
        connectivity=4,
    )
    first = solve(s, method="lacam", time_limit_s=10.0, seed=0, registry=_lacam_registry(anytime=False))
    p = PrioritizedPlanner(s)
    assert p.collision_model == "disc" and lns.lattice_paths(p, first) is not None
    r = solve(s, method="lns", time_limit_s=10.0, seed=0, registry=_registry(max_iterations=0))
    assert r.solved and r.diagnostics["start"] == "initial method" and _same_paths(p, r, first)


def test_lacams_eight_connected_disc_plans_are_off_the_lattice():
    s = scenario(
        ["........", "........", "...@@...", "........"],
        [("a", (0, 0), (7, 3)), ("b", (7, 0), (0, 3))],
        safety_margin=0.05,
        connectivity=8,
    )
    first = solve(s, method="lacam", time_limit_s=10.0, seed=0)
    assert first.solved and lns.lattice_paths(PrioritizedPlanner(s), first) is None  # steps of res·√2 / v
    r = solve(s, method="lns", time_limit_s=2.0, seed=0)
    assert r.solved and r.method == "lns" and "off the space-time lattice" in r.diagnostics["lns"]
    assert r.diagnostics["initial_mode"] == "first, then anytime (off the lattice)"
    assert r.metrics.sum_of_costs <= r.diagnostics["first_sum_of_costs"] + 1e-9


def _lacam_registry(**kw):
    reg = Registry()
    reg.add(MethodInfo("lacam", functools.partial(lacam.solve, **kw), "lacam, fixed parameters"))
    return reg


# a waits above a one-cell opening into the corridor while b, planned first, drives along the corridor over a's
# goal (the opening's lower end) at step 3; b could go round by the lower corridor, two steps longer.
CHOKE = ["@@@@@@@@@", "@@@@.@@@@", "@.......@", "@.......@", "@@@@@@@@@"]
CHOKE_ROBOTS = [("a", (4, 1), (4, 2)), ("b", (1, 2), (7, 2)), ("c", (1, 3), (1, 3))]  # c: a neighbourhood
# holds all robots but one, so a third robot, parked out of the way


def test_goal_based_neighbourhood_takes_the_late_passers_of_a_delayed_robots_goal():
    s = scenario(CHOKE, CHOKE_ROBOTS, **MAPF)
    p = PrioritizedPlanner(s)
    order = p.plan_order((2, 1, 0))  # b before a: straight along the corridor
    search = lns.LNSSearch(p, objective="soc", seed=0, context=SolveContext().start(10.0))
    search.load(list(order.paths))
    st = search.store
    assert p.lower_bounds.tolist() == [1, 6, 0] and st.tK.tolist() == [4, 6, 0]  # a waits for b to pass
    last = lcore.late_passes(st.cells, st.toff, st.tK, search._goal_owner(), p.lower_bounds)
    assert last.tolist() == [3, -1, -1]  # b is on a's goal at step 3; nobody is on b's after step 6
    assert search._late_passers(0).tolist() == [1]
    nbhd, first = search._goal_based()
    assert first == 0 and sorted(nbhd) == [0, 1]
    # replanned with a first, a takes its goal at once and b goes round by the lower corridor
    before = search.value()
    assert search._replan(np.array(sorted(nbhd), dtype=np.int64), before, first)
    assert st.tK.tolist() == [1, 8, 0] and search.value() == before - 1.0


def test_lns_with_two_workers_through_solve_is_validated_and_says_so():
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 64)
    reg = _registry(objective="soc", workers=2, max_iterations=40)
    plan = solve(s, method="lns", time_limit_s=60.0, seed=1, registry=reg)  # solve() runs the validator
    d = plan.diagnostics
    assert plan.solved and d["workers"] == 2 and d["iterations"] == 40
    assert d["best_objective"] < d["initial_objective"] and d["accepted_moves"] > 0


def test_disc_mode_keeps_a_free_path_as_short_as_alone_without_a_search_and_the_astar_agrees():
    """Disc mode: a robot of a neighbourhood whose old path arrives as early as it could alone and is still
    free keeps it; for every such robot of LaCAM's first plan the space-time A* finds the same arrival."""
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 48)
    radii = np.random.default_rng(0).uniform(0.2, 0.45, s.n_robots)
    robots = tuple(dataclasses.replace(r, radius=float(x)) for r, x in zip(s.robots, radii, strict=True))
    s = dataclasses.replace(s, robots=robots, connectivity=4, safety_margin=0.05)
    first = lacam.solve(s, time_limit_s=30.0, seed=0, anytime=False)
    p = PrioritizedPlanner(s)
    assert p.collision_model == "disc"
    search = lns.LNSSearch(p, objective="soc", seed=0)
    search.load(lns.lattice_paths(p, first))
    checked = 0
    for i in range(s.n_robots):
        search.hard.build(search.store, search._others(np.array([i])))
        if search.paths[i].arrival == p.lower_bounds[i] and search._free(i):
            checked += 1
            assert search._hard(i, int(p.lower_bounds[i])).arrival == search.paths[i].arrival
    assert checked > 10
    out = lns.refine(s, first, time_limit_s=300.0, seed=0, objective="soc", max_iterations=12)
    validate_plan(s, out)
    d = out.diagnostics["lns"]
    assert d["reused_paths"] > 0 and d["best_objective"] <= d["initial_objective"] and d["workers"] == 1
