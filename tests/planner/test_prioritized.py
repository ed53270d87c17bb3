"""Prioritized planning in space-time: exact answers on tiny corridors, each collision case of the two
models, reservations (waiting at the start, resting at the goal), and validator agreement on random maps."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from planner import CostGrid, NoPathError, Robot, SolveContext, Status, solve, validate_plan
from planner import _spacetime_core as core
from planner.prioritized import OrderResult, PrioritizedPlanner, choose_time_step, pair_margin, warm_up
from planner.prioritized import solve as prioritized_solve

from .helpers import scenario

# A corridor (row 1, cols 1..8) with one side bay below col 2. b's path is longer, so b goes first and a
# must duck into the bay to let it pass.
BAY = ["@@@@@@@@@@", "@........@", "@@.@@@@@@@", "@@@@@@@@@@"]
BAY_ROBOTS = [("a", (1, 1), (7, 1)), ("b", (8, 1), (1, 1))]
MAPF = {"connectivity": 4, "safety_margin": 0.0}


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()  # compile once, so that no time-limited plan below spends its limit compiling


def _traj(plan, rid):
    return next(t for t in plan.trajectories if t.robot_id == rid)


def _arrivals(plan):
    return {t.robot_id: t.arrival_time for t in plan.trajectories}


# ---------------------------------------------------------------------------------------------- the bay
def test_corridor_bay_mapf_one_robot_ducks_into_the_bay():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    assert solve(s, method="independent").status is Status.UNSOLVED
    plan = solve(s, method="prioritized")
    assert plan.solved and plan.method == "prioritized"
    assert plan.diagnostics["order"] == ["b", "a"] and plan.diagnostics["collision_model"] == "mapf"
    # b drives straight (7 s); a must be in the bay when b passes above it at t = 6, then drives 6 cells.
    assert _arrivals(plan) == {"a": 12.0, "b": 7.0}
    assert plan.metrics.sum_of_costs == 19.0 and plan.metrics.makespan == 12.0
    assert _traj(plan, "a").position_at(6.0).tolist() == [2.5, 2.5]


def test_corridor_bay_disc_model_keeps_the_margin_when_leaving_the_bay():
    s = scenario(BAY, BAY_ROBOTS)  # 8-connected disc model, margin 0.05: 0.75 m between centres
    plan = solve(s, method="prioritized")
    assert plan.solved and plan.diagnostics["collision_model"] == "disc"
    assert plan.diagnostics["steps_per_cell"] == 7
    # b passes the bay's mouth during [6, 7] s going left; a climbing out during [t0, t0 + 1] comes closest
    # at (t0 - 5)/√2, so t0 >= 5 + 0.75·√2 = 6.06 s, on the 1/7 s lattice 43/7 s; then 6 cells to go.
    arrivals = _arrivals(plan)
    assert arrivals["b"] == pytest.approx(7.0, abs=1e-12)
    assert arrivals["a"] == pytest.approx(85 / 7, abs=1e-12)
    assert _traj(plan, "a").position_at(6.0).tolist() == [2.5, 2.5]


def test_hill_climbing_solves_the_bay_and_is_as_good_as_the_fixed_order():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    plan = solve(s, method="hill-climbing")
    assert plan.solved and plan.method == "hill-climbing"
    assert _arrivals(plan) == {"a": 12.0, "b": 7.0}


def test_longest_first_fails_and_hill_climbing_promotes_the_failed_robot():
    # a (7 cells) goes first and drives past the bay; b starts on a's way with the bay behind a: b is stuck.
    s = scenario(BAY, [("a", (1, 1), (8, 1)), ("b", (7, 1), (1, 1))], **MAPF)
    fixed = solve(s, method="prioritized")
    assert fixed.status is Status.UNSOLVED
    assert "robot 'b' (priority 2 of 2) cannot plan" in fixed.reason
    plan = solve(s, method="hill-climbing")
    assert plan.solved and plan.diagnostics["order"] == ["b", "a"]
    assert _arrivals(plan) == {"b": 6.0, "a": 12.0}  # a ducks at t = 2 and leaves the bay as b passes


# ---------------------------------------------------------------------------------------------- collisions
def test_mapf_swap_is_avoided_and_perpendicular_following_is_allowed():
    s = scenario(["..", ".."], [("a", (0, 0), (1, 0)), ("b", (1, 0), (0, 0))], **MAPF)
    plan = solve(s, method="prioritized")
    assert plan.solved and plan.diagnostics["collision_model"] == "mapf"
    # b leaves upwards as a enters its cell (0.707 m apart at worst: allowed), goes round: 3 steps.
    assert _arrivals(plan) == {"a": 1.0, "b": 3.0}
    assert _traj(plan, "b").position_at(1.0).tolist() == [1.5, 1.5]


def test_disc_margin_forbids_perpendicular_following_so_the_swap_is_unsolved():
    s = scenario(["..", ".."], [("a", (0, 0), (1, 0)), ("b", (1, 0), (0, 0))])
    plan = solve(s, method="prioritized")
    assert plan.status is Status.UNSOLVED and "robot 'b'" in plan.reason


def test_mapf_vertex_conflict_at_a_crossing_delays_the_lower_robot_one_step():
    plus = ["@@.@@", "@@.@@", ".....", "@@.@@", "@@.@@"]
    s = scenario(plus, [("a", (0, 2), (4, 2)), ("b", (2, 0), (2, 4))], **MAPF)
    plan = solve(s, method="prioritized")
    assert _arrivals(plan) == {"a": 4.0, "b": 5.0}


def test_disc_crossing_waits_until_the_discs_clear_in_continuous_time():
    plus = ["@@.@@", "@@.@@", ".....", "@@.@@", "@@.@@"]
    s = scenario(plus, [("a", (0, 2), (4, 2)), ("b", (2, 0), (2, 4))])
    plan = solve(s, method="prioritized")
    # Perpendicular lines through the crossing with b delayed by d: closest approach d/√2 >= 0.75 m, so
    # d >= 1.0607 s, i.e. 8 steps of 1/7 s.
    arrivals = _arrivals(plan)
    assert arrivals["a"] == pytest.approx(4.0, abs=1e-12)
    assert arrivals["b"] == pytest.approx(4 + 8 / 7, abs=1e-12)


def test_disc_following_too_closely_a_fast_robot_behind_a_slow_one():
    s = scenario(["........"], [("slow", (2, 0), (6, 0), 0.35, 0.5), ("fast", (0, 0), (5, 0))])
    plan = solve(s, method="prioritized")
    arrivals = _arrivals(plan)
    assert arrivals["slow"] == pytest.approx(8.0, abs=1e-12)
    # fast's last move 4.5 → 5.5 starting at t0 ends 0.5·t0 − 2.5 behind slow: >= 0.75 m needs t0 >= 6.5 s,
    # on the lattice 46/7 s; it arrives one second later.
    assert arrivals["fast"] == pytest.approx(53 / 7, abs=1e-12)


def test_disc_diagonal_crossing_is_detected():
    open3 = ["...", "...", "..."]
    s = scenario(open3, [("a", (0, 0), (2, 2)), ("b", (2, 0), (0, 2))])
    assert solve(s, method="independent").status is Status.UNSOLVED  # they meet in the middle
    plan = solve(s, method="prioritized")
    assert plan.solved
    lb = PrioritizedPlanner(s).lower_bounds * plan.diagnostics["time_step_s"]
    assert _arrivals(plan)["a"] == pytest.approx(lb[0]) and _arrivals(plan)["b"] > lb[1] + 1e-9


def test_off_centre_start_and_goal_are_driven_exactly():
    s = scenario(["......"], [("r", (0, 0), (4, 0))]).replace(robots=(Robot("r", (0.7, 0.5), (4.2, 0.5), 0.35),))
    plan = solve(s, method="prioritized")
    t = _traj(plan, "r")
    assert t.samples[0].tolist() == [0.0, 0.7, 0.5] and t.samples[-1, 1:].tolist() == [4.2, 0.5]
    # 0.2 m to the start cell's centre (2 steps), 4 cells (28), 0.3 m back to the goal point (3 steps).
    assert t.arrival_time == pytest.approx(33 / 7, abs=1e-12)


# ---------------------------------------------------------------------------------------------- reservations
def _corridor(**kw):
    return scenario(["......"], [("first", (2, 0), (5, 0)), ("second", (0, 0), (4, 0))], **{**MAPF, **kw})


def _with_first(planner, timed_cells):
    path = planner.path(0, timed_cells)
    return OrderResult((0, 1), (path, None), (), 0)


def test_a_higher_robot_waiting_at_its_start_is_an_obstacle():
    p = PrioritizedPlanner(_corridor())
    base = _with_first(p, [(0, (0, 2)), (5, (0, 2)), (6, (0, 3)), (7, (0, 4)), (8, (0, 5))])
    r = p.plan_order((0, 1), base=base, keep=1)
    # second follows first through its start only once it has left (t = 6) and reaches col 4 at t = 8.
    assert r.feasible and r.paths[1].arrival == 8


def test_a_higher_robot_resting_at_its_goal_blocks_the_corridor_for_good():
    p = PrioritizedPlanner(scenario(["......"], [("first", (3, 0), (3, 0)), ("second", (0, 0), (5, 0))], **MAPF))
    base = _with_first(p, [(0, (0, 3))])
    r = p.plan_order((0, 1), base=base, keep=1)
    assert not r.feasible and r.failures == ((1, core.NO_PATH),)
    assert "robot 'second' (priority 2 of 2) cannot plan: no collision-free path" in p.describe_failure(r)


def test_a_goal_on_a_higher_robots_path_is_reached_only_after_it_passed():
    s = scenario([".......", "@@@.@@@"], [("a", (0, 0), (6, 0)), ("b", (3, 1), (3, 0))], **MAPF)
    plan = solve(s, method="prioritized")
    assert _arrivals(plan) == {"a": 6.0, "b": 4.0}  # a is above the bay at t = 3


def test_the_mapf_table_and_the_disc_geometry_agree_exactly_on_mapf_instances():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    mapf = PrioritizedPlanner(s)
    disc = PrioritizedPlanner(s, collision_model="disc")
    assert (mapf.collision_model, disc.collision_model) == ("mapf", "disc")
    a, b = mapf.plan_order(mapf.longest_first()), disc.plan_order(disc.longest_first())
    for pa, pb in zip(a.paths, b.paths, strict=True):
        assert pa.nodes.tolist() == pb.nodes.tolist() and pa.steps.tolist() == pb.steps.tolist()
    with pytest.raises(ValueError, match="not exact"):
        PrioritizedPlanner(scenario(BAY, BAY_ROBOTS), collision_model="mapf")


# ---------------------------------------------------------------------------------------------- lattice, API
def test_time_step_choice():
    assert choose_time_step(scenario(BAY, BAY_ROBOTS, **MAPF)) == (1.0, 1)
    tau, q = choose_time_step(scenario(BAY, BAY_ROBOTS))
    assert q == 7 and tau == pytest.approx(1 / 7)  # diagonal: ceil(7·√2) = 10 steps, 1 % slower
    assert choose_time_step(scenario(BAY, BAY_ROBOTS), steps_per_cell=3)[1] == 3
    with pytest.raises(ValueError, match="positive integer"):
        choose_time_step(scenario(BAY, BAY_ROBOTS), steps_per_cell=0)


def test_pair_margin_shrinks_only_where_starts_or_goals_are_too_close():
    far = scenario(["....", "...."], [("a", (0, 0), (3, 0)), ("b", (0, 1), (3, 1))])
    assert pair_margin(far) == 0.05
    close = far.replace(robots=(Robot("a", (0.5, 0.5), (0.5, 1.5), 0.35), Robot("b", (1.22, 0.5), (3.5, 1.5), 0.35)))
    assert pair_margin(close) == pytest.approx(0.72 - 0.7)  # the starts are 0.72 m apart
    plan = solve(close, method="prioritized")
    assert plan.solved and plan.diagnostics["pair_margin"] == pytest.approx(0.02)


def test_a_robot_walled_in_is_infeasible_with_its_name():
    s = scenario([".@.."], [("a", (0, 0), (3, 0))], **MAPF)
    r = solve(s, method="prioritized")
    assert r.status is Status.INFEASIBLE and "robot 'a' has no collision-free path" in r.reason


def test_timeout_when_the_deadline_has_passed():
    s = scenario(BAY, BAY_ROBOTS, **MAPF)
    ctx = SolveContext()
    ctx.started, ctx.deadline = time.monotonic(), time.monotonic() - 1.0
    r = prioritized_solve(s, time_limit_s=1.0, seed=0, context=ctx)
    assert r.status is Status.TIMEOUT and r.reason.startswith("time limit reached before the first robot was planned")


# ---------------------------------------------------------------------------------------------- properties
@st.composite
def random_scenarios(draw, mapf: bool):
    h, w = draw(st.integers(3, 6)), draw(st.integers(3, 7))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < draw(st.sampled_from([0.0, 0.1, 0.2]))
    free = [(c, r) for r in range(h) for c in range(w) if not occ[r, c]]
    n = draw(st.integers(1, min(4, len(free) // 2)))
    if n < 1:
        occ[:] = False
        free = [(c, r) for r in range(h) for c in range(w)]
        n = 1
    cells = [free[i] for i in rng.permutation(len(free))[: 2 * n]]
    rows = ["".join("@" if occ[r, c] else "." for c in range(w)) for r in range(h)]
    robots = [(f"r{i}", cells[2 * i], cells[2 * i + 1]) for i in range(n)]
    return scenario(rows, robots, **(MAPF if mapf else {}))


def _check_plan(s, method):
    plan = solve(s, method=method, time_limit_s=20.0)
    assert "internal error" not in (plan.reason or "")  # solve() validated every solved plan
    if plan.solved:
        validate_plan(s, plan)
    return plan


@given(random_scenarios(mapf=True))
def test_property_mapf_plans_pass_the_continuous_validator(s):
    _check_plan(s, "prioritized")


@given(random_scenarios(mapf=False))
def test_property_disc_plans_pass_the_continuous_validator(s):
    _check_plan(s, "prioritized")


@given(random_scenarios(mapf=True))
def test_property_mapf_table_equals_disc_geometry(s):
    try:
        a, b = PrioritizedPlanner(s), PrioritizedPlanner(s, collision_model="disc")
    except NoPathError:
        a = b = None
    # not a walled-in robot: solve() reports it (see test_a_robot_walled_in_is_infeasible_with_its_name)
    assume(a is not None and b is not None)
    assert a.collision_model == "mapf"
    ra, rb = a.plan_order(a.longest_first()), b.plan_order(b.longest_first())
    assert ra.failures == rb.failures
    for pa, pb in zip(ra.paths, rb.paths, strict=True):
        assert (pa is None) == (pb is None)
        if pa is not None:
            assert pa.nodes.tolist() == pb.nodes.tolist() and pa.steps.tolist() == pb.steps.tolist()


def test_lower_bounds_are_the_shortest_times():
    s = scenario(BAY, BAY_ROBOTS)
    p = PrioritizedPlanner(s)
    assert p.lower_bounds.tolist() == [42, 49]  # 6 and 7 straight cells of 7 steps
    assert p.longest_first() == (1, 0)
    assert math.isinf(p.objective(OrderResult((0, 1), (None, None), ((0, 1),), 0)))


@given(random_scenarios(mapf=True), st.sampled_from(["soc", "gamma"]), st.integers(0, 2**16))
def test_property_a_bound_only_prunes_orders_that_cannot_beat_it(s, objective, seed):
    try:
        p = PrioritizedPlanner(s)
    except NoPathError:
        p = None
    assume(p is not None)  # no walled-in robot
    order = tuple(np.random.default_rng(seed).permutation(p.n_robots).tolist())
    free = p.plan_order(order)
    if not free.feasible:
        assert p.plan_order(order, bound=(objective, math.inf)).pruned  # a failure prunes
        return
    value = p.objective(free, objective)
    loose = p.plan_order(order, bound=(objective, value + 1e-6))
    assert not loose.pruned and [q.steps.tolist() for q in loose.paths] == [q.steps.tolist() for q in free.paths]
    tight = p.plan_order(order, bound=(objective, value))
    assert tight.pruned or p.objective(tight, objective) >= value  # it cannot be strictly better


def test_reserving_trajectories_in_bulk_files_what_one_by_one_does():
    """_Reservations.add_trajectories (plan repair's kept robots, in one pass) gives the table that sampling
    each trajectory at the lattice steps with numpy and adding it robot by robot gives, in both models."""
    from planner.prioritized.lattice import _STEP_EPS
    from planner.prioritized.reservations import _Reservations
    from planner.result import Trajectory

    rng = np.random.default_rng(5)
    rows = ["." * 12] * 8
    for model, conn in (("disc", 8), ("mapf", 4)):
        robots = [(f"r{k}", (k, 0), (k, 7)) for k in range(10)]
        s = scenario(rows, robots, connectivity=conn, safety_margin=0.0)
        p = PrioritizedPlanner(s, collision_model=model)
        tau = p.time_step
        trajs = {}
        for j in range(0, 10, 2):
            m = int(rng.integers(1, 8))
            t = np.concatenate([[0.0], np.cumsum(rng.integers(1, 5, m - 1) * tau + rng.uniform(0, 0.3, m - 1))])
            xy = rng.integers(0, 8, (m, 2)) + 0.5 + (rng.random((m, 2)) < 0.3) * 0.2
            trajs[j] = Trajectory(f"r{j}", 0.35, 1.0, np.column_stack([t, xy]))
        bulk, single = _Reservations(p, 10), _Reservations(p, 10)  # small: both grow
        bulk.add_trajectories(trajs)
        for j, tr in trajs.items():
            k = math.ceil(float(tr.times[-1]) / tau - _STEP_EPS)
            pos = np.ascontiguousarray(tr.position_at(np.arange(k + 1) * tau))
            rc = s.grid.world_to_cell(pos)
            single.add(j, pos, ((rc[:, 0] + 1) * p._wp + rc[:, 1] + 1).astype(np.int64))
        assert bulk.tpos[: bulk.n_pos].tobytes() == single.tpos[: single.n_pos].tobytes()
        for name in ("toff", "tK", "rest_head", "n_pos", "n_ent", "n_rest", "hcount", "t_static"):
            assert np.array_equal(getattr(bulk, name), getattr(single, name)), (model, name)

        def table(r):
            keys = r.hkeys[r.hkeys != core.EMPTY]
            return {int(key): int(core.hget(r.hkeys, r.hvals, key)) for key in keys}

        assert table(bulk) == table(single)
        assert np.array_equal(bulk.ent_robot[: bulk.n_ent], single.ent_robot[: single.n_ent])
        assert np.array_equal(bulk.ent_next[: bulk.n_ent], single.ent_next[: single.n_ent])


@pytest.mark.parametrize("connectivity", [4, 8])
@pytest.mark.parametrize("unit", [True, False])
def test_backward_steps_equal_scipy_dijkstra_on_the_move_graph(connectivity, unit):
    """The heuristic's two searches (breadth-first when every move is one step, else a heap), one robot at a
    time and batched over the cores, against scipy's Dijkstra on the same moves."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    from planner.grid import BLOCKED, FREE, OUTSIDE, directions

    rng = np.random.default_rng(connectivity + 10 * unit)
    h, w = 14, 17
    wp = w + 2
    kind = np.full((h + 2) * wp, OUTSIDE, dtype=np.uint8)
    inner = (rng.random((h, w)) < 0.25).astype(np.uint8)
    kind.reshape(h + 2, wp)[1:-1, 1:-1] = np.where(inner == 1, BLOCKED, FREE)
    dirs = directions(connectivity)
    msteps = np.ones(8, dtype=np.int64) if unit else np.array([2, 3, 2, 3, 2, 3, 2, 3], dtype=np.int64)
    rows, cols, vals = [], [], []
    for u in np.flatnonzero(kind == FREE):
        for d in dirs:
            v = core._move_allowed(kind, wp, u, d)
            if v >= 0:
                rows.append(u), cols.append(v), vals.append(msteps[d])
    graph = coo_matrix((vals, (rows, cols)), shape=(kind.size, kind.size)).tocsr()
    goals = rng.choice(np.flatnonzero(kind == FREE), size=5, replace=False).astype(np.int64)
    extra = np.array([0, 1, 0, 2, 0], dtype=np.int64)
    batch = np.empty((goals.size, kind.size), dtype=np.int64)
    core.backward_steps_many(kind, wp, dirs, msteps, goals, extra, batch)
    for k, (g, e) in enumerate(zip(goals, extra, strict=True)):
        ref = dijkstra(graph, indices=int(g)) + e
        one = core.backward_steps(kind, wp, dirs, msteps, int(g), int(e))
        reach = np.isfinite(ref)
        assert (one[reach] == ref[reach]).all() and (one[~reach] == core.INF_STEPS).all()
        assert (batch[k] == one).all()


def test_clearances_that_block_the_same_cells_share_one_grid_and_match_costgrid():
    """The planner inflates the map from one distance transform (not a CostGrid per clearance): the cells
    are CostGrid's, and robots whose clearances block the same cells share the array (one heuristic call)."""
    rows = ["..........", "..@@......", "..@@...@..", "......@@..", ".........."]
    robots = [("a", (0, 0), (9, 4), 0.2), ("b", (0, 2), (9, 2), 0.21), ("c", (0, 4), (9, 0), 0.3)]
    s = scenario(rows, robots, safety_margin=0.05)
    p = PrioritizedPlanner(s)
    kinds = [p._kind(c) for c in (0.25, 0.26, 0.35, 0.5, 0.67, 1.2)]
    for c, kind in zip((0.25, 0.26, 0.35, 0.5, 0.67, 1.2), kinds, strict=True):
        np.testing.assert_array_equal(kind, CostGrid.of_scenario(s, c).kind)
    assert all(k is kinds[0] for k in kinds[:4])  # up to half a cell: only the obstacles are blocked
    assert not np.array_equal(kinds[0], kinds[4]) and not np.array_equal(kinds[4], kinds[5])
    np.testing.assert_array_equal(p._slope, CostGrid.of_scenario(s, 0.3).slope)


def test_a_search_cut_short_for_the_deadline_is_an_incomplete_order_not_a_failure(monkeypatch):
    """The compiled search cannot read a clock: plan_order caps its expansions by the rate measured so far
    and the time left. A search that hits such a cap is not a robot without a path: the order is incomplete
    (cut by the deadline); with more time allowed the search runs again, from scratch, with the larger cap."""
    s = scenario(["." * 12, "." * 12, "." * 12], [("a", (0, 0), (11, 2)), ("b", (11, 0), (0, 2))], **MAPF)
    p = PrioritizedPlanner(s)
    p._searched, p._search_s = 1_000_000, 1.0  # a measured rate of 1e6 expansions a second
    assert p._expansions_until(None, 0.0) == p.max_expansions
    assert p._expansions_until(10.0, 9.5) == 500_000 and p._expansions_until(10.0, 10.0) == 1000
    caps = iter([5, 8, 8])  # the time left allows 5 expansions, then 8, then no more
    monkeypatch.setattr(p, "_expansions_until", lambda deadline, now: next(caps))
    cut = p.plan_order(p.longest_first(), deadline=time.monotonic() + 60.0)
    assert not cut.complete and cut.failures == () and cut.expansions == 5 + 8
    whole = PrioritizedPlanner(s).plan_order(p.longest_first(), deadline=time.monotonic() + 60.0)
    assert whole.complete and whole.feasible
