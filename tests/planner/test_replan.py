"""Plan repair from time t (planner.replan) on tiny ASCII maps, with exact expected states."""

from __future__ import annotations

import numpy as np
import pytest

from planner import InputError, PlanResult, Robot, Scenario, Status, Weights, solve, validate_plan
from planner.events import (
    AddRobot,
    BlockCells,
    Delay,
    EventError,
    FreeCells,
    RemoveRobot,
    Sensed,
    SetGoal,
    Stop,
    event_from_dict,
    events_from_list,
)
from planner.replan import (
    FleetState,
    NotRepairable,
    Recoordinate,
    Replan,
    Reprioritize,
    ReprioritizeLNS,
    default_strategies,
    plan_suffix,
    repair,
    sense,
    splice,
    suffix,
)
from planner.result import Trajectory

from .helpers import scenario

CORRIDOR = ["........", "........", "........"]


def _whole_plan_valid(before: Scenario, after: Scenario, plan: PlanResult, t: float) -> None:
    """The spliced plan is valid on the map known before t up to t and on the new map from t: validate it whole
    against the cells occupied in both (pairs, speeds, starts, goals), and from t on against the new map."""
    both = before.grid.occupancy & after.grid.occupancy
    validate_plan(after.replace(grid=after.grid.with_occupancy(both)), plan)
    for tr in plan.trajectories:
        s = tr.samples
        assert np.all(np.diff(s[:, 0]) > 0)


def _prefix_unchanged(old: PlanResult, new: PlanResult, t: float) -> None:
    by_id = {tr.robot_id: tr for tr in old.trajectories}
    for tr in new.trajectories:
        if tr.robot_id not in by_id:
            continue
        ts = np.linspace(0.0, t, 41)
        np.testing.assert_allclose(tr.position_at(ts), by_id[tr.robot_id].position_at(ts), atol=1e-9)


@pytest.fixture(scope="module")
def two_robots():
    s = scenario(CORRIDOR, [("a", (0, 1), (7, 1)), ("b", (7, 0), (0, 0))], method="prioritized")
    return s, solve(s, method="prioritized")


def test_blocked_cell_ahead_robot_mid_move_goes_on(two_robots):
    s, plan = two_robots
    state = FleetState(s, plan)
    t = 1.5  # robot a is halfway between the centres of columns 1 and 2 of row 1
    np.testing.assert_allclose(plan.trajectories[0].position_at(t), (2.0, 1.5))
    out = state.repair(t, [BlockCells(((1, 4),))])
    assert out.solved
    info = out.diagnostics["repair"]
    assert info["strategy"] == "reprioritize" and info["replanned"] == ["a"] and info["t"] == t
    a = next(tr for tr in out.trajectories if tr.robot_id == "a")
    after = a.samples[a.samples[:, 0] > t]
    np.testing.assert_allclose(after[0, 1:], (2.5, 1.5))  # the centre ahead: no turning back
    assert np.all(np.diff(a.xy[:, 0]) >= -1e-12)  # never drives back in x
    _prefix_unchanged(plan, out, t)
    _whole_plan_valid(s, state.scenario, out, t)
    assert state.scenario.grid.occupancy[1, 4] and state.version == 1
    # b's remaining trajectory is clear of the new cell: kept exactly
    b_old = next(tr for tr in plan.trajectories if tr.robot_id == "b")
    b_new = next(tr for tr in out.trajectories if tr.robot_id == "b")
    ts = np.linspace(0, 10, 101)
    np.testing.assert_allclose(b_new.position_at(ts), b_old.position_at(ts), atol=1e-9)


def test_the_repair_plans_on_its_searches_cost_grids_which_equal_fresh_ones(two_robots):
    """The affected robots' D* Lite searches, updated to the new map, hand their cost grids to the repair's
    planner (no second inflation): they are the grids a fresh build gives."""
    from planner.costgrid import CostGrid

    s, plan = two_robots
    state = FleetState(s, plan)
    state.prepare()
    problem = state._prepare(1.5, [BlockCells(((1, 4),))], False, None).problem
    clearance = s.clearance(s.robots[0])
    assert list(problem.cost_grids) == [clearance]
    fresh = CostGrid.of_scenario(problem.scenario, clearance)
    assert np.array_equal(problem.cost_grids[clearance].kind, fresh.kind)
    assert np.array_equal(problem.cost_grids[clearance].slope, fresh.slope)
    assert state.problem(1.5, [BlockCells(((1, 4),))]).cost_grids == {}  # not handed out: they change


def test_cut_off_robot_is_infeasible_or_parked():
    rows = ["......", "......"]
    s = scenario(rows, [("a", (0, 0), (5, 0))], method="prioritized")
    plan = solve(s, method="prioritized")
    wall = BlockCells(((0, 3), (1, 3)))
    out = repair(s, plan, 1.0, [wall])
    assert out.status is Status.INFEASIBLE and "'a'" in out.reason
    state = FleetState(s, plan, park_unreachable=True)
    parked = state.repair(1.0, [wall])
    assert parked.solved and parked.diagnostics["repair"]["parked"] == ["a"]
    a = parked.trajectories[0]
    np.testing.assert_allclose(a.samples[-1, 1:], a.position_at(1.0))
    assert "cannot reach" in parked.note


def test_set_goal_delay_stop_add_remove(two_robots):
    s, plan = two_robots
    state = FleetState(s, plan)
    out = state.repair(2.0, [SetGoal("b", (3.2, 2.9)), Delay("a", 1.0)])
    assert out.solved and sorted(out.diagnostics["repair"]["replanned"]) == ["a", "b"]
    a, b = out.trajectories
    np.testing.assert_allclose(b.samples[-1, 1:], (3.5, 2.5))  # the centre of the cell holding the goal
    np.testing.assert_allclose(a.position_at([2.0, 2.5, 3.0]), [a.position_at(2.0)] * 3, atol=1e-12)
    assert np.hypot(*(a.position_at(3.2) - a.position_at(3.0))) > 0  # it goes on after the delay
    _prefix_unchanged(plan, out, 2.0)
    validate_plan(state.scenario, out)

    out2 = state.repair(3.5, [Stop("a")])
    a2 = next(tr for tr in out2.trajectories if tr.robot_id == "a")
    np.testing.assert_allclose(a2.samples[-1, 1:], out.trajectories[0].position_at(3.5))
    assert a2.arrival_time == pytest.approx(3.5)

    out3 = state.repair(4.0, [AddRobot(Robot("c", (0.5, 2.5), (6.5, 2.5), 0.0)), RemoveRobot("b")])
    assert [tr.robot_id for tr in out3.trajectories] == ["a", "c"]
    c = out3.trajectories[1]
    assert c.radius == pytest.approx(0.35)
    np.testing.assert_allclose(c.position_at([0.0, 4.0]), [(0.5, 2.5), (0.5, 2.5)])
    np.testing.assert_allclose(c.samples[-1, 1:], (6.5, 2.5))
    assert out3.diagnostics["repair"]["replanned"] == ["c"]


def test_delay_of_a_resting_robot_keeps_it_still(two_robots):
    s, plan = two_robots
    out = repair(s, plan, 0.0, [Delay("b", 2.0)])
    b = out.trajectories[1]
    np.testing.assert_allclose(b.position_at([0.0, 1.0, 2.0]), [(7.5, 0.5)] * 3)
    assert b.arrival_time >= 2.0 + 7.0 - 1e-9


def test_freed_cells_shorten_a_detour():
    rows = ["......", "..@...", "......"]
    s = scenario(rows, [("a", (0, 1), (5, 1))], method="prioritized")
    plan = solve(s, method="prioritized")
    out = repair(s, plan, 0.0, [FreeCells(((1, 2),))])
    assert out.diagnostics["repair"]["replanned"] == ["a"]
    assert out.trajectories[0].length == pytest.approx(5.0)
    assert plan.trajectories[0].length > 5.0


def test_nothing_to_repair_keeps_the_plan(two_robots):
    s, plan = two_robots
    out = repair(s, plan, 1.0, [BlockCells(((2, 7),))])  # far from both paths
    assert out.diagnostics["repair"]["replanned"] == []
    for old, new in zip(plan.trajectories, out.trajectories, strict=True):
        ts = np.linspace(0, 10, 51)
        np.testing.assert_allclose(new.position_at(ts), old.position_at(ts), atol=1e-9)


def test_recoordinate_keeps_paths_of_a_coordination_plan():
    rows = ["........"] * 5
    s = scenario(rows, [("a", (0, 2), (7, 2)), ("b", (3, 0), (3, 4))], method="coordination")
    plan = solve(s, method="coordination")
    assert plan.solved
    state = FleetState(s, plan, strategies=[Recoordinate()])
    out = state.repair(1.25, [BlockCells(((2, 5),))])
    assert out.solved and out.diagnostics["repair"]["strategy"] == "recoordinate"
    assert out.method == "coordination"
    _prefix_unchanged(plan, out, 1.25)
    _whole_plan_valid(s, state.scenario, out, 1.25)


def test_strategies_are_pluggable(two_robots):
    s, plan = two_robots
    out = repair(s, plan, 1.0, [BlockCells(((1, 4),))], strategies=[Replan()])
    assert out.diagnostics["repair"]["strategy"] == "replan"

    class Declines:
        name = "declines"
        needs_all_paths = False

        def __call__(self, problem, context):
            assert problem.affected == ("a",) and set(problem.kept) == {"b"}
            return PlanResult.failure(Status.UNSOLVED, "x", "no")

    out = repair(s, plan, 1.0, [BlockCells(((1, 4),))], strategies=[Declines(), Reprioritize(), Recoordinate()])
    tried = [d["strategy"] for d in out.diagnostics["repair"]["tried"]]
    assert tried == ["declines", "reprioritize"]


def test_a_strategy_that_replans_everybody_is_spliced_as_validated(two_robots):
    """Replan gives every moving robot a new trajectory, b too (not affected by the cell): the repaired plan
    is that plan after t, robot for robot, and says so (a mix with b's old trajectory was never validated)."""
    s, plan = two_robots
    seen = []

    class Recorded(Replan):
        def __call__(self, problem, context):
            seen.append(super().__call__(problem, context))
            return seen[-1]

    t = 1.0
    out = repair(s, plan, t, [BlockCells(((1, 4),))], strategies=[Recorded()])
    assert out.solved and out.diagnostics["repair"]["replanned"] == ["a", "b"]
    for tr, planned in zip(out.trajectories, seen[0].trajectories, strict=True):
        ts = planned.times
        np.testing.assert_allclose(tr.position_at(ts + t), planned.position_at(ts), atol=1e-12)
    _prefix_unchanged(plan, out, t)


# r0 waits 6 s at its start for r2 (longer, planned first) to pass along row 0. A cell blocked on row 0 sends r2
# along row 1 instead: re-prioritising r2 alone keeps r0's wait (Γ 18); LNS around r2 lets r0 go first (Γ 13).
LONG_S = 600.0  # a time limit no test run reaches: the tests below bound their work by iterations
DETOUR = ["..........", "..........", "....@@....", ".........."]
DETOUR_ROBOTS = [("r0", (5, 3), (8, 0)), ("r1", (1, 2), (6, 2)), ("r2", (0, 3), (9, 0))]


@pytest.fixture(scope="module")
def detour():
    s = scenario(DETOUR, DETOUR_ROBOTS, method="prioritized", connectivity=4, safety_margin=0.0)
    plan = solve(s, method="prioritized")
    assert plan.metrics.performance_index == pytest.approx(18.0)
    assert plan.trajectories[0].samples[1].tolist() == [6.0, 5.5, 3.5]  # r0 waits at its start until t = 6
    return s, plan


def test_lns_around_the_affected_robots_lets_a_waiting_robot_go_first(detour):
    s, plan = detour
    wall = [BlockCells(((0, 3),))]
    alone = repair(s, plan, 1.0, wall, strategies=[Reprioritize()])
    assert alone.diagnostics["repair"]["replanned"] == ["r2"]
    assert alone.metrics.performance_index == pytest.approx(18.0)

    # the work is bounded by max_iterations; the time limit only has to outlast a cold numba cache under load
    # (at 10 s, a CI run at load 6 once ended LNS before its first iteration)
    state = FleetState(s, plan, strategies=[ReprioritizeLNS(max_iterations=10, budget_s=LONG_S)])
    out = state.repair(1.0, wall, time_limit_s=LONG_S)
    info = out.diagnostics["repair"]
    assert out.solved and info["strategy"] == "reprioritize+lns"
    assert info["tried"] == [{"strategy": "reprioritize+lns", "status": "solved"}]
    assert info["replanned"] == ["r0", "r2"], out.diagnostics["lns"]
    lns = out.diagnostics["lns"]
    assert lns["movable"] == ["r0", "r1", "r2"] and lns["accepted_moves"] == 1
    assert lns["initial_objective"] == pytest.approx(16.0) and lns["best_objective"] == pytest.approx(11.0)
    assert out.metrics.performance_index == pytest.approx(13.0)  # r0 arrives at 7 (1 s idle), r2 at 12
    r0, r1, r2 = out.trajectories
    assert (r0.arrival_time, r1.arrival_time, r2.arrival_time) == pytest.approx((7.0, 7.0, 12.0))
    assert r1.samples.tolist() == plan.trajectories[1].samples.tolist()  # not moved by LNS: kept exactly
    _prefix_unchanged(plan, out, 1.0)
    _whole_plan_valid(s, state.scenario, out, 1.0)


def test_lns_keeps_delayed_robots_and_needs_the_lattice(detour):
    s, plan = detour
    wall = BlockCells(((0, 3),))
    strategy = ReprioritizeLNS(max_iterations=10, budget_s=LONG_S)
    delayed = repair(s, plan, 1.0, [wall, Delay("r0", 1.0)], strategies=[strategy], time_limit_s=LONG_S)
    assert delayed.solved and "r0" not in delayed.diagnostics["lns"]["movable"]
    r0 = delayed.trajectories[0]
    np.testing.assert_allclose(r0.position_at([1.0, 2.0]), [(5.5, 3.5)] * 2)
    # at t = 1.5 the kept trajectories' times are off the lattice (steps of 1 s): LNS cannot edit them
    off = repair(s, plan, 1.5, [wall], strategies=[strategy])
    alone = repair(s, plan, 1.5, [wall], strategies=[Reprioritize()])
    assert off.diagnostics["lns"] == "not run: the kept trajectories are off the space-time lattice"
    assert off.diagnostics["repair"]["strategy"] == "reprioritize+lns"
    for a, b in zip(off.trajectories, alone.trajectories, strict=True):
        assert a.samples.tolist() == b.samples.tolist()
    assert "reprioritize+lns" not in [x.name for x in default_strategies(3, "prioritized")]


def test_errors_are_typed(two_robots):
    s, plan = two_robots
    with pytest.raises(EventError) as e:
        repair(s, plan, 1.0, [SetGoal("zz", (1.0, 1.0))])
    assert e.value.field == "events[0].robot" and e.value.robot == "zz"
    with pytest.raises(EventError) as e:
        repair(s, plan, 1.0, [BlockCells(((9, 9),))])
    assert e.value.field == "events[0].cells"
    with pytest.raises(EventError):
        repair(s, plan, 1.0, [AddRobot(Robot("a", (0.5, 2.5), (1.5, 2.5), 0.3))])
    with pytest.raises(InputError) as e:
        repair(s, plan, -1.0, [])
    assert e.value.field == "t"
    with pytest.raises(NotRepairable):
        FleetState(s, PlanResult.failure(Status.TIMEOUT, "x", "late"))


def test_event_json_round_trip_and_errors():
    evs = [
        BlockCells(((1, 2),)),
        FreeCells(((0, 0), (1, 1))),
        Sensed(((2, 3),), "a"),
        SetGoal("a", (1.5, 2.5)),
        Delay("b", 2.0),
        Stop("a"),
        AddRobot(Robot("c", (0.5, 0.5), (1.5, 0.5), 0.3, 0.8)),
        RemoveRobot("b"),
    ]
    assert list(events_from_list([e.to_dict() for e in evs])) == evs
    for bad, where in [
        ({"kind": "nope"}, "events[0].kind"),
        ({"kind": "block_cells", "cells": [[1.5, 2]]}, "events[0].cells[0]"),
        ({"kind": "set_goal", "robot": "a"}, "events[0].goal"),
        ({"kind": "delay", "robot": "a", "duration": -1}, "events[0].duration"),
        ({"kind": "add_robot", "robot": {"id": "x", "start": [0, 0]}}, "events[0].robot.goal"),
    ]:
        with pytest.raises(EventError) as e:
            events_from_list([bad])
        assert e.value.field == where
    with pytest.raises(EventError):
        event_from_dict("block")


def test_sense_measures_to_the_cell_square():
    s = scenario(CORRIDOR, [("a", (0, 1), (7, 1))])
    found = sense(s.grid, [(1, 3), (2, 7), (0, 4)], [(0.5, 1.5), (5.5, 0.5)], 1.5)
    # (1, 3): x in [3, 4), y in [1, 2): 2.5 m from robot 0, hypot(1.5, 0.5) = 1.58 m from robot 1: unseen;
    # (2, 7): hypot(1.5, 1.5) from robot 1: unseen; (0, 4): x in [4, 5), y in [0, 1): 0.5 m from robot 1
    assert found == [((0, 4), 1)]
    assert sense(s.grid, [(1, 3)], [(5.5, 0.5)], 1.6) == [((1, 3), 0)]


def test_splice_holds_and_shifts():
    old = Trajectory("a", 0.3, 1.0, np.array([[0.0, 0.0, 0.0], [4.0, 4.0, 0.0]]))
    new = Trajectory("a", 0.3, 1.0, np.array([[0.0, 2.0, 0.0], [2.0, 2.0, 2.0]]))
    out = splice(old, 2.0, new)
    np.testing.assert_allclose(out.samples, [[0, 0, 0], [2, 2, 0], [4, 2, 2]])
    held = splice(old, 2.0, None, hold_from=1.0)
    np.testing.assert_allclose(held.samples, [[0, 0, 0], [1, 1, 0], [2, 1, 0]])


def test_suffix_is_the_part_from_t_with_t_as_time_zero():
    tr = Trajectory("a", 0.3, 1.0, np.array([[0.0, 0.0, 0.0], [2.0, 2.0, 0.0], [3.0, 2.0, 0.0], [5.0, 2.0, 2.0]]))
    np.testing.assert_allclose(suffix(tr, 1.0).samples, [[0, 1, 0], [1, 2, 0], [2, 2, 0], [4, 2, 2]])
    np.testing.assert_allclose(suffix(tr, 2.0).samples, [[0, 2, 0], [1, 2, 0], [3, 2, 2]])  # no repeated sample
    np.testing.assert_allclose(suffix(tr, 6.0).samples, [[0, 2, 2]])  # after its arrival: at the goal


def test_plan_suffix_measures_the_part_from_t():
    a = Trajectory("a", 0.3, 1.0, np.array([[0.0, 0.0, 0.0], [4.0, 4.0, 0.0]]))
    b = Trajectory("b", 0.3, 1.0, np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 2.0], [3.0, 2.0, 2.0]]))
    plan = PlanResult(Status.SOLVED, "m", None, (a, b), None, {"repair": {"t": 1.0}})
    out = plan_suffix(plan, 1.0, Weights(gamma=(1.0, 1.0)), 0.25)
    assert out.solved and out.method == "m" and out.diagnostics == {"repair": {"t": 1.0}}
    assert [t.arrival_time for t in out.trajectories] == [3.0, 2.0]
    m = out.metrics
    assert (m.makespan, m.sum_of_costs, m.planning_time_s) == (3.0, 5.0, 0.25)


def test_segment_square_distance_matches_dense_sampling():
    from planner.replan import _segment_square_distance

    rng = np.random.default_rng(3)
    xy = rng.uniform(0, 4, (6, 2))
    lo = rng.uniform(0, 4, (5, 2))
    hi = lo + 1.0
    got = _segment_square_distance(xy[:-1], xy[1:], lo, hi)
    u = np.linspace(0, 1, 4001)[:, None]
    for k in range(len(xy) - 1):
        pts = xy[k] + u * (xy[k + 1] - xy[k])
        for p in range(len(lo)):
            gap = np.maximum(np.maximum(lo[p] - pts, pts - hi[p]), 0.0)
            assert got[k, p] == pytest.approx(np.hypot(*gap.T).min(), abs=2e-3)


def _random_trajectories(rng, n, resolution=1.0):
    """Trajectories with samples on cell centres and off them (as a repair's splices have), times irregular."""
    out = []
    for k in range(n):
        m = int(rng.integers(1, 12))
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 2.0, m - 1))])
        xy = (rng.integers(0, 20, (m, 2)) + 0.5) * resolution
        off = rng.random(m) < 0.4
        xy[off] += rng.uniform(-0.45, 0.45, (int(off.sum()), 2)) * resolution
        out.append(Trajectory(f"r{k}", 0.3, 1.0, np.column_stack([t, xy])))
    return out


def test_fleet_states_and_cuts_equal_the_per_robot_arithmetic_bit_for_bit():
    """The bulk states at t and trajectories from t (one compiled pass over the plan) reproduce what
    Trajectory.position_at and the per-robot cut compute, exactly: repairs do not change with it."""
    from planner.maps import GridMap
    from planner.replan.states import _EPS_T, _FleetSamples, _splice_all

    rng = np.random.default_rng(7)
    grid = GridMap(np.zeros((20, 20), dtype=bool))
    trajs = _random_trajectories(rng, 40)
    fleet = _FleetSamples(trajs)
    for t in [0.0, *rng.uniform(0.0, 25.0, 30).tolist(), *trajs[3].times.tolist()]:
        pos, entry, _ = fleet.at(grid, t)
        cut = fleet.cut(grid, t, [tr.robot_id for tr in trajs[::2]])
        for k, tr in enumerate(trajs):
            p = tr.position_at(t)
            assert pos[k].tobytes() == p.tobytes()
            centre = grid.cell_center(grid.world_to_cell(p))
            ahead = [q for q in tr.samples[tr.times > t + _EPS_T, 1:] if np.hypot(*(q - p)) > 1e-9]
            ahead = [q for q in ahead if np.allclose(grid.cell_center(grid.world_to_cell(q)), q, rtol=0, atol=1e-9)]
            if np.allclose(centre, p, rtol=0, atol=1e-9) or not ahead:
                assert entry[k].tolist() == [-1, -1]
            else:
                assert entry[k].tolist() == grid.world_to_cell(ahead[0]).tolist()
        for tr in trajs[::2]:
            tail = tr.samples[tr.times > t + _EPS_T].copy()
            tail[:, 0] -= t
            want = np.vstack([[[0.0, *tr.position_at(t)]], tail])
            got = cut[tr.robot_id]
            assert got.samples.tobytes() == want.tobytes() and not got.samples.flags.writeable
            assert (got.radius, got.speed) == (tr.radius, tr.speed)
        other = [
            Trajectory(tr.robot_id, tr.radius, tr.speed, trajs[2 * k + 1].samples) for k, tr in enumerate(trajs[::2])
        ]
        news = [cut[tr.robot_id] if k % 3 else other[k] for k, tr in enumerate(trajs[::2])]  # any tails
        for old, new, got in zip(trajs[::2], news, _splice_all(fleet, grid, t, news), strict=True):
            assert got.samples.tobytes() == splice(old, t, new).samples.tobytes()
