"""The coordination planner: exact small cases, optimality against scipy's Dijkstra on the explicit lattice,
continuous-time safety of every candidate, distributed selection, limits and diagnostics."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, event, given
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from planner import (
    NoPathError,
    ProcessExecutor,
    Robot,
    Scenario,
    ScenarioError,
    SerialExecutor,
    SolveContext,
    Status,
    Weights,
    grid_from_rows,
    solve,
    validate_plan,
)
from planner import coordination as co
from planner.coordination.baseline import explicit_lattice_graph
from planner.coordination.selection import _processes_pay
from planner.result import to_jsonable

from .helpers import scenario

OPEN = ["........", "........", "........", "........", "........"]
STEP = co.CoordinationOptions(step=0.2)


def _crossing():
    # a: row 2, x 0.5 → 7.5 (7 m); b: column 2, y 0.5 → 4.5 (4 m); both reach the crossing (2.5, 2.5) after 2 m.
    # R = 0.2 + 0.2 + max(0.25, 0.2) = 0.65 m = 3.25 steps of 0.2 m: (k_a, k_b) collide when
    # (k_a − 10)² + (k_b − 10)² ≤ 10, and clearing that disc takes a 5-step offset (4 leaves a point with
    # |k_a + k_b − 20| ≤ 1 and |k_a − k_b| ≤ 4 inside it; 5 keeps every point at ≥ 13).
    return scenario(OPEN, [("a", (0, 2), (7, 2), 0.2), ("b", (2, 0), (2, 4), 0.2)], safety_margin=0.25)


def _plan(s, **kw):
    return co.solve(s, time_limit_s=kw.pop("time_limit_s", 20.0), seed=0, options=kw.pop("options", STEP), **kw)


# ---------------------------------------------------------------------------------------------- exact cases
def test_two_robots_crossing_one_waits_exactly_as_long_as_needed():
    s = _crossing()
    r = _plan(s)
    assert r.solved
    validate_plan(s, r)
    a, b = r.trajectories
    # b (the shorter trip) yields: 5 halted steps of 0.2 s; a never halts
    assert b.idle_time == pytest.approx(1.0) and a.idle_time == pytest.approx(0.0, abs=1e-12)
    assert a.arrival_time == pytest.approx(7.0) and b.arrival_time == pytest.approx(5.0)
    m = r.metrics
    assert m.makespan == pytest.approx(7.0) and m.total_idle_time == pytest.approx(1.0)
    assert m.performance_index == pytest.approx(8.0) and m.sum_of_costs == pytest.approx(12.0)
    d = r.diagnostics["coordination"].to_json()
    # a's candidate makes b yield (Γ 7 + 1); b's own yield penalty makes a yield instead (Γ 8 + 1)
    assert [c["owner"] for c in d["candidates"]] == ["a", "b"]
    assert [c["performance_index"] for c in d["candidates"]] == pytest.approx([8.0, 9.0])
    assert all(c["optimal_on_lattice"] and c["status"] == "solved" for c in d["candidates"])
    # f_vp: 20 joint moves of √2·0.2 m, 15 solo moves of 0.2 m, 5 halts of b at β2·0.2 (+ β3·0.2 for b's own)
    assert d["candidates"][0]["cost"] == pytest.approx(20 * math.sqrt(2) * 0.2 + 15 * 0.2 + 1.0)
    assert d["candidates"][1]["cost"] == pytest.approx(15 * math.sqrt(2) * 0.2 + 25 * 0.2 + 1.0)
    assert d["selected"] == "a"


def test_a_robot_passes_another_that_will_rest_at_its_goal():
    # b's goal (3.5, 2.5) lies on a's path: a can never pass b once it rests there, so b must arrive after a
    # has passed. In steps, x = k_a − 15, y = k_b − 10 collide when x² + y² ≤ 10; b resting (y = 0) needs
    # x ≥ 4, and the approach needs the offset x − y ≥ 5: b halts 10 steps (2 s) and arrives at 4 s.
    s = scenario(OPEN, [("a", (0, 2), (6, 2), 0.2), ("b", (3, 0), (3, 2), 0.2)], safety_margin=0.25)
    r = _plan(s)
    assert r.solved
    validate_plan(s, r)
    a, b = r.trajectories
    assert a.idle_time == pytest.approx(0.0, abs=1e-12) and a.arrival_time == pytest.approx(6.0)
    assert b.idle_time == pytest.approx(2.0) and b.arrival_time == pytest.approx(4.0)
    # b reaches its goal only once a is 1 m past it (x = 4.5 at t = 4 s)
    assert a.position_at(4.0)[0] == pytest.approx(4.5)
    d = r.diagnostics["coordination"].to_json()
    assert [c["performance_index"] for c in d["candidates"]] == pytest.approx([8.0, 8.0])
    assert d["selected"] == "a"  # a tie goes to the lower robot index


def test_corridor_swap_is_unsolved_with_a_reason_naming_the_pair_and_the_place():
    rows = ["@@@@@@@", ".......", "@@@@@@@"]
    s = scenario(rows, [("a", (0, 1), (6, 1)), ("b", (6, 1), (0, 1))])
    r = solve(s, method="coordination")
    assert r.status is Status.UNSOLVED and "on the fixed paths" in r.reason  # a proof for its paths only
    assert "deadlock" in r.reason and "'a' and 'b'" in r.reason
    assert "near (3.50, 1.50)" in r.reason  # the middle of the corridor, where they would meet
    d = r.diagnostics["coordination"].to_json()
    assert d["candidates"] == [] and d["schedule"] == [] and d["selected"] is None  # no search was run
    assert d["regions"] and d["regions"][0]["robots"] == ["a", "b"]


def test_a_goal_on_the_other_robots_only_way_is_a_deadlock_naming_the_resting_robot():
    # b rests in the corridor that a must drive through
    rows = ["@@@@@@@", ".......", "@@@@@@@"]
    s = scenario(rows, [("a", (0, 1), (6, 1)), ("b", (2, 1), (4, 1))])
    r = solve(s, method="coordination")
    assert r.status is Status.UNSOLVED and "'b' rests at its goal there" in r.reason


def test_a_three_way_deadlock_that_no_pair_shows_is_found_by_the_search():
    # A junction with three dead-end arms; each robot wants the arm of the next one (N → E → S → N). Any two
    # can pass (the third is not there), all three cannot: whoever enters the junction blocks the others.
    rows = ["@@.@@", "@@.@@", "@@...", "@@.@@", "@@.@@"]
    s = scenario(rows, [("n", (2, 3), (4, 2)), ("e", (3, 2), (2, 0)), ("s", (2, 1), (2, 4))])
    problem = co.CoordinationProblem.from_scenario(s)
    assert problem.deadlock() is None and len(problem.regions.nonempty()) == 3
    graph, src, dst = explicit_lattice_graph(problem, 0)
    assert math.isinf(dijkstra(graph, directed=True, indices=src)[dst])
    r = solve(s, method="coordination")
    assert r.status is Status.UNSOLVED and "no schedule exists on the fixed paths" in r.reason
    assert [c["status"] for c in r.diagnostics["coordination"].to_json()["candidates"]] == ["infeasible"] * 3


def test_starts_closer_than_the_diagram_threshold_are_reported():
    grid = grid_from_rows(["......", "......", "......"])
    robots = (Robot("a", (0.5, 1.5), (5.5, 0.5), 0.35), Robot("b", (1.3, 1.5), (0.5, 0.5), 0.35))
    s = Scenario("close", grid, robots)
    r = co.solve(s, time_limit_s=5, seed=0)
    assert r.status is Status.UNSOLVED
    assert "start 0.8 m apart" in r.reason and "0.875 m" in r.reason


def test_an_independent_plan_that_is_already_safe_is_returned_as_it_is():
    """Starts too close for the diagram's threshold, but driving away from each other at full speed is safe
    (the validator says so): that plan is returned, marked independent and optimal on the lattice."""
    grid = grid_from_rows(["......", "......", "......"])
    robots = (Robot("a", (0.5, 1.5), (5.5, 0.5), 0.35), Robot("b", (1.3, 1.5), (5.5, 2.5), 0.35))
    s = Scenario("close", grid, robots)
    r = solve(s, method="coordination", time_limit_s=5)
    own = solve(s, method="independent", time_limit_s=5)
    assert r.solved and own.solved
    assert r.metrics.performance_index == pytest.approx(own.metrics.performance_index)
    assert r.metrics.total_idle_time == 0.0
    d = r.diagnostics["coordination"]
    assert d.independent and d.optimal_on_lattice and d.candidates == ()
    assert d.schedule[-1].tolist() == [d.steps["a"], d.steps["b"]]
    back = co.CoordinationDiagnostics.from_json(d.to_json())
    assert back.independent and back.optimal_on_lattice


def test_the_selected_schedule_says_it_is_optimal_on_the_lattice():
    grid = grid_from_rows(["......", "......", "......"])
    robots = (Robot("a", (0.5, 1.5), (5.5, 1.5), 0.35), Robot("b", (1.5, 0.5), (1.5, 2.5), 0.35))
    r = solve(Scenario("cross", grid, robots), method="coordination", time_limit_s=5)
    d = r.diagnostics["coordination"]
    assert r.solved and not d.independent and d.optimal_on_lattice
    assert d.to_json()["optimal_on_lattice"] is True
    assert all("optimal_on_lattice" in c and "optimal" not in c for c in d.to_json()["candidates"])


def test_the_default_scenario_is_solved_and_safe():
    from planner import load_scenario

    s = load_scenario("static_maps/crossing.json")
    r = solve(s, method="coordination")
    assert r.solved and r.method == "coordination"
    validate_plan(s, r)
    assert r.metrics.performance_index == pytest.approx(
        s.weights.gamma[0] * r.metrics.makespan + s.weights.gamma[1] * r.metrics.total_idle_time
    )


# ---------------------------------------------------------------------------------------------- optimality
@st.composite
def small_instances(draw):
    """A small map (~10 % obstacles), 2 or 3 robots of radius 0.25 m, a coarse step and some β."""
    n = draw(st.integers(2, 3))
    h, w = draw(st.integers(4, 6)), draw(st.integers(5, 8))
    occ = np.array(draw(st.lists(st.integers(0, 9), min_size=h * w, max_size=h * w))).reshape(h, w) == 0
    free = np.flatnonzero(~occ.ravel())
    assume(free.size >= 2 * n)
    picks = draw(st.permutations(free.tolist()))[: 2 * n]
    rows = ["".join("@" if o else "." for o in row) for row in occ]
    robots = [(f"r{i}", divmod(picks[2 * i], w)[::-1], divmod(picks[2 * i + 1], w)[::-1], 0.25) for i in range(n)]
    step = draw(st.sampled_from([0.3, 0.4, 0.5]))
    beta = draw(st.sampled_from([(1.0, 1.0, 1.0), (1.0, 0.5, 2.0), (0.5, 2.0, 0.0)]))
    return rows, robots, step, beta


def _problem(rows, robots, step, beta):
    try:
        s = scenario(rows, robots, weights=Weights(beta=beta))
        problem = co.CoordinationProblem.from_scenario(s, step=step)
    except (ScenarioError, NoPathError):
        return None, None
    return s, problem


@given(small_instances())
def test_search_optimum_equals_dijkstra_on_the_explicit_lattice(inst):
    _, problem = _problem(*inst)
    assume(problem is not None)
    assume(np.prod(problem.lattice.steps + 1) <= 60_000)
    deadlock = problem.deadlock()
    event(f"N={problem.n_robots}, regions={len(problem.regions.nonempty())}, pairwise deadlock={deadlock is not None}")
    for owner in range(problem.n_robots):
        graph, src, dst = explicit_lattice_graph(problem, owner)
        best = dijkstra(graph, directed=True, indices=src)[dst]
        plain = co.CoordinationSearch(problem, owner).run()
        anytime = co.search_schedule(problem, owner)
        if deadlock is not None:
            assert math.isinf(best)  # the pairwise proof is sound
        event(f"optimum {'infinite' if math.isinf(best) else 'finite'}{'' if deadlock else ', no pairwise deadlock'}")
        if math.isinf(best):
            assert plain.status is Status.INFEASIBLE and anytime.status is Status.INFEASIBLE
            continue
        assert plain.status is Status.SOLVED and anytime.status is Status.SOLVED
        assert plain.cost == pytest.approx(best, rel=1e-9) and anytime.cost == pytest.approx(best, rel=1e-9)
        assert plain.optimal and anytime.optimal and anytime.lower_bound == pytest.approx(best, rel=1e-9)
        _check_schedule(problem, anytime, owner)


def _check_schedule(problem, res, owner):
    """A monotone lattice path through free points from the origin to K whose f_vp adds up to its cost."""
    k = res.schedule
    assert k[0].tolist() == [0] * problem.n_robots and k[-1].tolist() == problem.lattice.steps.tolist()
    steps = np.diff(k, axis=0)
    assert np.all((steps == 0) | (steps == 1)) and np.all(steps.sum(axis=1) >= 1)
    assert all(problem.regions.is_free(row) for row in k)
    total = sum(problem.step_cost(k[t], steps[t] == 1, owner) for t in range(len(steps)))
    assert total == pytest.approx(res.cost, rel=1e-9)


@given(small_instances())
def test_every_candidate_passes_the_validator_and_follows_its_path(inst):
    s, problem = _problem(*inst)
    assume(problem is not None)
    assume(problem.deadlock() is None)
    for owner in range(problem.n_robots):
        cand = co.run_candidate(co.CandidateTask(problem, owner, math.inf))
        if cand.result.status is not Status.SOLVED:
            continue
        validate_plan(s, cand.trajectories)
        for i, traj in enumerate(cand.trajectories):
            path = problem.lattice.paths[i]
            # every path vertex is a sample (no chord cuts a corner) ...
            for v in path:
                assert np.min(np.hypot(*(traj.xy - v).T)) < 1e-9
            # ... and the robot moves at its speed or halts
            seg = np.hypot(*np.diff(traj.xy, axis=0).T) / np.diff(traj.times)
            assert np.all(np.isclose(seg, traj.speed) | (seg == 0))


# ---------------------------------------------------------------------------------------------- selection
def _cand(owner, gamma):
    res = co.ScheduleResult(owner, Status.SOLVED, np.zeros((1, 2), np.int64), 1.0, 1.0, True, 0, 0, 0, 0.0)
    return co.Candidate(res, gamma)


def test_selection_takes_the_lowest_gamma_and_breaks_ties_by_robot_index():
    assert co.select([_cand(0, 5.0), _cand(1, 4.0), _cand(2, 4.0)]).result.owner == 1
    assert co.select([_cand(0, 4.0 + 1e-12), _cand(1, 4.0)]).result.owner == 0  # within 1e-9: a tie
    failed = co.Candidate(
        co.ScheduleResult(0, Status.TIMEOUT, np.zeros((0, 2), np.int64), math.inf, 0.0, False, 0, 0, 0, 0.0)
    )
    assert co.select([failed]) is None


def test_without_a_yield_penalty_one_search_serves_every_robot():
    s = _crossing().replace(weights=Weights(beta=(1.0, 1.0, 0.0)))
    r = _plan(s)
    d = r.diagnostics["coordination"].to_json()
    assert "one search" in d["executor"]
    assert [c["owner"] for c in d["candidates"]] == ["a", "b"]
    assert d["candidates"][0]["performance_index"] == d["candidates"][1]["performance_index"]


def test_candidates_run_through_the_callers_executor():
    s = _crossing()
    serial = _plan(s, context=SolveContext(executor=SerialExecutor()).start(20))
    serial_diag = serial.diagnostics["coordination"]
    assert serial_diag.executor == "SerialExecutor"
    with ProcessExecutor(2) as ex:
        parallel = _plan(s, context=SolveContext(executor=ex).start(60))
    parallel_diag = parallel.diagnostics["coordination"]
    assert parallel_diag.executor == "ProcessExecutor"
    no_time = [replace(c, time_s=0.0) for c in parallel_diag.candidates]
    assert no_time == [replace(c, time_s=0.0) for c in serial_diag.candidates]
    assert parallel_diag.schedule.tolist() == serial_diag.schedule.tolist()
    assert parallel_diag.selected == serial_diag.selected


def test_tiny_problems_stay_in_process_by_default():
    r = _plan(_crossing())
    assert r.diagnostics["coordination"].to_json()["executor"] == "in-process"


# ---------------------------------------------------------------------------------------------- limits
def test_time_limit_and_cancel_give_a_timeout_with_a_reason():
    s = _crossing()
    r = _plan(s, time_limit_s=1e-6)
    assert r.status is Status.TIMEOUT and "time limit" in r.reason
    cancelled = solve(s, method="coordination", context=SolveContext(should_stop=lambda: True))
    assert cancelled.status is Status.TIMEOUT and "cancelled" in cancelled.reason


def test_node_limit_gives_a_timeout_with_a_reason():
    r = _plan(_crossing(), options=co.CoordinationOptions(step=0.2, max_nodes=10))
    assert r.status is Status.TIMEOUT and "node limit of 10 nodes" in r.reason


def test_a_weighted_run_alone_gives_a_bounded_schedule():
    problem = co.CoordinationProblem.from_scenario(_crossing(), step=0.2)
    quick = co.search_schedule(problem, 0, runs=((5.0, 1.0),))
    best = co.search_schedule(problem, 0)
    assert quick.status is Status.SOLVED and best.optimal
    assert best.cost <= quick.cost <= 5.0 * best.cost and quick.lower_bound <= best.cost


def test_coordination_is_registered_with_its_robot_limit():
    from planner import default_registry

    info = default_registry().get("coordination")
    assert info.max_robots == co.MAX_ROBOTS == 10


# ---------------------------------------------------------------------------------------------- diagnostics
def test_diagnostics_carry_what_the_visualiser_draws():
    s = _crossing()
    r = _plan(s)
    d = r.diagnostics["coordination"].to_json()
    assert d["robots"] == ["a", "b"] and d["dt"] == pytest.approx(0.2)
    assert d["step_length"] == pytest.approx({"a": 0.2, "b": 0.2}) and d["steps"] == {"a": 35, "b": 20}
    assert d["paths"]["a"] == [[0.5 + x, 2.5] for x in range(8)]  # the cell centres of the D* Lite path
    assert d["regions"][0]["robots"] == ["a", "b"] and d["regions"][0]["lo"] == [7, 7]
    assert d["conflict_intervals"]["a"] == [pytest.approx([1.4, 2.6])]
    sched = np.array(d["schedule"])
    assert sched.shape == (36, 2) and sched[0].tolist() == [0, 0] and sched[-1].tolist() == [35, 20]
    # the schedule is the trajectories' clock: row t at t·Δt
    t = 12
    assert r.trajectories[1].position_at(t * 0.2)[1] == pytest.approx(0.5 + sched[t, 1] * 0.2)
    json.dumps(to_jsonable(r.to_dict(diagnostics=True)))
    expected_keys = {"owner", "status", "performance_index", "expanded"}
    assert all(expected_keys <= set(c) for c in d["candidates"])


def test_regions_object_is_reachable_from_the_problem():
    problem = co.CoordinationProblem.from_scenario(_crossing(), step=0.2)
    lo, mask = problem.regions.region(0, 1)
    assert lo.tolist() == [7, 7] and mask.shape == (7, 7)
    # exact 2-D idle cost from the origin: b halts 5 steps (β2·0.2 each), or a (with a's penalty) 5 at 0.4
    (_, table), *_ = problem.pair_costs(0)
    assert table[0, 0] == pytest.approx(1.0)


def test_worker_processes_are_used_only_when_they_pay_for_their_start_up():
    opts = co.CoordinationOptions(process_startup_s=3.0, process_reserve_s=0.3)
    assert not _processes_pay(0.01, 5, 2, 10.0, opts)  # quick: in-process ends long before workers start
    assert _processes_pay(2.0, 6, 2, 20.0, opts)  # 3.3 + 3·2 s < 6·2 s
    assert not _processes_pay(2.0, 3, 2, 20.0, opts)  # 3.3 + 2·2 s > 3·2 s
    assert _processes_pay(5.0, 9, 2, 20.0, opts)  # time-bound: (20 − 3.3) / 5 s each beats 20 / 9 s
    assert not _processes_pay(5.0, 3, 2, 6.7, opts)  # time-bound: (6.7 − 3.3) / 2 s each loses to 6.7 / 3 s
