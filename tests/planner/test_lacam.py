"""LaCAM* (method ``lacam``): exact answers on tiny corridors, rings and dead ends, in MAPF and disc mode."""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from pathlib import Path

import numpy as np
import pytest

from planner import Status, load_scenario, solve
from planner import _lacam_core as lacam_core
from planner.lacam import DISC, MAPF, LaCAM
from planner.paths import plan_paths
from planner.scenario import load_movingai_scenario
from planner.validate import validate_plan

from .helpers import scenario

# A 15×4 corridor (row 1, cols 1..13) with a one-cell bay exactly in the middle (row 2, col 7).
BAY = ["@@@@@@@@@@@@@@@", "@.............@", "@@@@@@@.@@@@@@@", "@@@@@@@@@@@@@@@"]
SWAP_ENDS = [("a", (1, 1), (13, 1)), ("b", (13, 1), (1, 1))]
# The same corridor without the bay: two robots can never pass each other.
DEAD_END = ["@@@@@@@", "@.....@", "@@@@@@@"]
# A ring with a two-cell tunnel below it; a's goal is at the tunnel's end, b's at its mouth, and b starts
# in the ring right above the mouth: PIBT alone lets b sit on its goal and a circle for ever.
RING = ["@@@@@@@@", "@......@", "@.@@@@.@", "@......@", "@@@.@@@@", "@@@.@@@@", "@@@@@@@@"]
RING_ROBOTS = [("a", (1, 1), (3, 5)), ("b", (3, 3), (3, 4))]

# A corridor (row 2) with a one-cell bay above and below its middle (col 7). b (0.45 m) heads right, c (0.24 m)
# left from the junction: c must back into a bay, and b cannot follow it round the corner in the same step
# (0.71 m < 0.74 m apart mid-step).
JUNCTION = ["@@@@@@@@@@@@@@@", "@@@@@@@.@@@@@@@", "@.............@", "@@@@@@@.@@@@@@@", "@@@@@@@@@@@@@@@"]
JUNCTION_ROBOTS = [("b", (6, 2), (12, 2), 0.45), ("c", (7, 2), (1, 2), 0.24)]


def _arrivals(plan):
    return {t.robot_id: t.arrival_time for t in plan.trajectories}


def test_corridor_bay_mapf_is_solved_optimally():
    s = scenario(BAY, SWAP_ENDS, connectivity=4, safety_margin=0.0)
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.SOLVED and plan.diagnostics["collision_model"] == MAPF
    # one robot pulls into the bay at t = 7 while the other follows it in; the search proves this optimal
    assert plan.diagnostics["optimal"] is True
    assert plan.metrics.sum_of_costs == 27.0 and plan.metrics.makespan == 14.0
    assert sorted(_arrivals(plan).values()) == [13.0, 14.0]
    bay = (7.5, 2.5)
    assert any(np.any(np.all(np.isclose(t.xy, bay), axis=1)) for t in plan.trajectories)


def test_corridor_bay_disc_mode_keeps_the_margin():
    s = scenario(BAY, SWAP_ENDS, connectivity=8, safety_margin=0.05)
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.SOLVED and plan.diagnostics["collision_model"] == DISC
    assert plan.diagnostics["time_step_s"] == pytest.approx(math.sqrt(2.0))
    validate_plan(s, plan)
    # following b into the bay's mouth at one cell is too close for two 0.35 m discs (0.71 m < 0.75 m), so the
    # disc plan takes at least one step more than the MAPF plan's 14
    assert plan.metrics.makespan >= 15 * math.sqrt(2.0) - 1e-9


def test_dead_end_swap_is_proved_infeasible_in_mapf_mode():
    s = scenario(DEAD_END, [("a", (1, 1), (5, 1)), ("b", (5, 1), (1, 1))], connectivity=4, safety_margin=0.0)
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.INFEASIBLE and "all 10 reachable joint configurations" in plan.reason


def test_dead_end_swap_in_disc_mode_is_unsolved_not_a_proof():
    s = scenario(DEAD_END, [("a", (1, 1), (5, 1)), ("b", (5, 1), (1, 1))], connectivity=8)
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.UNSOLVED and "synchronous" in plan.reason


def test_unreachable_goal_is_infeasible_at_once():
    rows = ["@@@@@@@", "@..@..@", "@@@@@@@"]
    s = scenario(rows, [("a", (1, 1), (4, 1)), ("b", (2, 1), (1, 1))], connectivity=4, safety_margin=0.0)
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.INFEASIBLE and "'a'" in plan.reason


def test_ring_tunnel_pibt_alone_livelocks_lacam_solves_it():
    s = scenario(RING, RING_ROBOTS, connectivity=4, safety_margin=0.0)
    # PIBT as in the AIJ 2022 paper (no swap emulation): 200 steps without reaching the goals
    configs, reached = LaCAM(s, swap=False).pibt_rollout(200)
    assert not reached and len(configs) == 201
    assert len({c.tobytes() for c in configs}) < 30  # it cycles through a few configurations
    for swap in (False, True):  # LaCAM is complete with either configuration generator
        out = LaCAM(s, swap=swap).run(time.monotonic() + 10.0)
        assert out.configs is not None and out.exhausted  # solved, and proved optimal
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.SOLVED and plan.diagnostics["optimal"] is True
    assert plan.metrics.sum_of_costs == 12.0  # b steps aside, a enters first, b follows to the mouth


def test_disc_pibt_owes_a_pull_it_could_not_make_and_passes_at_a_junction():
    """PIBT's swap emulation sends c into the bay to let b pass, but b cannot follow it round the corner at once.
    Plain PIBT then hands c the junction back every step (a livelock); the owed pull puts b first in the next
    step's order, and both pass."""
    s = scenario(JUNCTION, JUNCTION_ROBOTS, connectivity=4, safety_margin=0.05)
    lc = LaCAM(s)
    assert lc.mode == DISC
    configs, reached = lc.pibt_rollout(200)
    assert reached and len(configs) <= 16
    ws, gr, rng = lc._workspace(), lc._problem(), np.array([12345], np.uint64)
    q = lc.starts.copy()
    assert lacam_core.pibt_step(q, np.array([1, 0], np.int32), gr, ws, rng)  # c (first) reverses into a bay
    assert ws[1][1] != q[1] and ws[1][0] == q[0] and ws[16].tolist() == [1, lacam_core.NIL]  # b's pull is owed
    plan = solve(s, method="lacam", time_limit_s=10.0)
    assert plan.status is Status.SOLVED
    validate_plan(s, plan)


def test_disc_mode_constraints_that_clash_are_dropped_before_pibt():
    """LaCAM's low-level constraints fix some robots' moves; in disc mode two such moves can clash. They are
    checked as they are laid down (as MAPF mode's are), so PIBT never returns a configuration that the
    independent check must reject (before: 802 such in 5 s on this instance)."""
    s = load_movingai_scenario("movingai/random-32-32-10.map", "movingai/random-32-32-10-random-1.scen", 20)
    rng = np.random.default_rng(0)
    robots = tuple(
        dataclasses.replace(r, radius=float(rng.uniform(0.2, 0.45)), speed=float(rng.choice([0.5, 1.0, 1.5])))
        for r in s.robots
    )
    s = dataclasses.replace(s, robots=robots, connectivity=4, safety_margin=0.05)
    lc = LaCAM(s)
    assert lc.mode == DISC
    # anytime: the search goes on after the first solution (about 1000 iterations a second at load 1; the bound
    # below only makes sure the search ran on, whatever the machine's load)
    out = lc.run(time.monotonic() + 3.0, seed=0)
    assert out.configs is not None and out.stats["iterations"] > 100
    assert out.stats["invalid_pibt_configs"] == 0


def test_exhaustion_without_memory_is_not_a_proof():
    s = scenario(DEAD_END, [("a", (1, 1), (5, 1)), ("b", (5, 1), (1, 1))], connectivity=4, safety_margin=0.0)
    lacam = LaCAM(s, memory_bytes=3 * LaCAM(s).bytes_per_config)  # room for a few configurations only
    out = lacam.run(time.monotonic() + 10.0)
    assert out.exhausted and not out.complete and out.configs is None


def test_start_equals_goal_is_an_empty_plan():
    s = scenario(BAY, [("a", (1, 1), (1, 1)), ("b", (13, 1), (13, 1))], connectivity=4, safety_margin=0.0)
    plan = solve(s, method="lacam", time_limit_s=5.0)
    assert plan.status is Status.SOLVED and plan.metrics.sum_of_costs == 0.0


def test_a_seed_reproduces_its_plan():
    s = load_movingai_scenario("movingai/room-32-32-4.map", "movingai/room-32-32-4-random-1.scen", 32)
    lacam = LaCAM(s)
    a = lacam.run(time.monotonic() + 10.0, seed=3, anytime=False)
    b = lacam.run(time.monotonic() + 10.0, seed=3, anytime=False)
    assert a.configs is not None and np.array_equal(a.configs, b.configs)


def test_movingai_instance_with_many_agents_is_solved_and_valid():
    s = load_movingai_scenario("movingai/random-32-32-10.map", "movingai/random-32-32-10-random-1.scen", 128)
    plan = solve(s, method="lacam", time_limit_s=2.0)
    assert plan.status is Status.SOLVED  # solve() validated it
    assert plan.diagnostics["first_solution_s"] < 2.0
    assert plan.metrics.sum_of_costs >= plan.diagnostics["lower_bound_sum_of_costs"]


def test_mixed_radii_and_speeds_disc_mode_is_valid():
    rows = ["..........", "..@@..@@..", "..........", "..@@..@@..", ".........."]
    robots = [
        ("a", (0, 0), (9, 4), 0.2, 1.0),
        ("b", (9, 4), (0, 0), 0.45, 0.5),
        ("c", (0, 4), (9, 0), 0.3, 1.5),
        ("d", (9, 0), (0, 4), 0.45, 1.0),
        ("e", (4, 2), (5, 0), 0.25, 1.0),
    ]
    s = scenario(rows, robots, connectivity=8)
    plan = solve(s, method="lacam", time_limit_s=3.0)
    assert plan.status is Status.SOLVED and plan.diagnostics["collision_model"] == DISC
    assert plan.diagnostics["time_step_s"] == pytest.approx(math.sqrt(2.0) / 0.5)  # the slowest robot's diagonal
    for t in plan.trajectories:  # never faster than the robot's speed
        seg = np.hypot(*np.diff(t.xy, axis=0).T) / np.diff(t.times)
        assert np.all(seg <= t.speed * (1 + 1e-9))


HILLS = Path(__file__).resolve().parents[2] / "static_maps" / "hills.json"


def test_terrain_cost_to_go_is_dstars_fpp_in_seconds():
    """On terrain h is the weighted cost-to-go: for each robot alone, its start's value is D* Lite's f_pp of the
    best path over α1·v (exact up to the integer unit, 2⁻³² of a step)."""
    hills = load_scenario(HILLS)
    for robot in hills.robots:
        one = hills.replace(robots=(robot,))
        lc = LaCAM(one)
        assert lc.weighted
        a1 = one.weights.alpha[0]
        want = plan_paths(one)[0].grid_path.cost / (a1 * robot.speed)
        got = lc.wt[0][0, lc.starts[0]] * lc.cost_unit
        assert got == pytest.approx(want, rel=1e-8)
        assert lc.wt[2] * lc.cost_unit == pytest.approx(lc.time_step)  # a wait costs one step's time


def test_terrain_fleet_is_solved_safely_and_priced_in_seconds():
    hills = load_scenario(HILLS)
    plan = solve(hills, method="lacam", time_limit_s=20.0)  # solve() validates it
    assert plan.solved
    d = plan.diagnostics
    lone = sum(
        plan_paths(hills)[i].grid_path.cost / (hills.weights.alpha[0] * r.speed) for i, r in enumerate(hills.robots)
    )
    assert d["cost_model"] == "f_pp"
    assert lone * (1 - 1e-9) <= d["cost"] <= d["first_cost"]  # h's bound below, the anytime search improves


def test_flat_maps_keep_the_time_search():
    s = scenario(
        ["......", "......"], [("a", (0, 0), (5, 0)), ("b", (5, 1), (0, 1))], connectivity=4, safety_margin=0.0
    )
    lc = LaCAM(s)
    assert not lc.weighted and lc.wt is None
    plan = solve(s, method="lacam", time_limit_s=5.0)
    assert plan.diagnostics["cost_model"] == "steps" and plan.diagnostics["cost"] == 10  # agent-steps


def test_in_a_portfolio_lacam_stops_refining_once_a_rival_has_a_plan():
    """auto's members share the cores: lacam is the complete fallback, and with another member's plan in hand it
    returns its first solution instead of refining (the others refine)."""
    from planner import SolveContext
    from planner.lacam import solve as lacam_solve

    s = load_movingai_scenario("movingai/random-32-32-10.map", "movingai/random-32-32-10-random-1.scen", 100)
    rival = lacam_solve(s, time_limit_s=10.0, seed=0, context=SolveContext(rival_solved=lambda: True).start(10.0))
    assert rival.solved and rival.diagnostics["refinement_stopped"] == "another portfolio member had a plan"
    assert rival.diagnostics["cost"] == rival.diagnostics["first_cost"]
    alone = lacam_solve(s, time_limit_s=1.0, seed=0, context=SolveContext(rival_solved=lambda: False).start(1.0))
    assert alone.solved and alone.diagnostics["refinement_stopped"] is None


# Two equal routes round a wall: b drives the top row to its goal at the top right; a, from the middle of the
# left end to the middle of the right end, would pass b's goal after b rests there if it took the top route.
TWO_ROUTES = ["@@@@@@@@@@@@@", "@...........@", "@.@@@@@@@@@.@", "@...........@", "@@@@@@@@@@@@@"]


def test_suo_guides_avoid_a_goal_that_another_robot_rests_on():
    s = scenario(TWO_ROUTES, [("a", (1, 2), (11, 2)), ("b", (1, 1), (11, 1))], connectivity=4, safety_margin=0.0)
    for seed in range(8):  # the shortest paths' ties are drawn at random: some seeds start on the top route
        lc = LaCAM(s)
        lc._guides(seed, math.inf)
        paths, plen = lc.guide_paths
        assert lc.suo_stats["collisions"][-1] == 0
        a = paths[0, : plen[0] + 1]
        assert int(lc.goals[1]) not in a.tolist()
        assert plen[0] == lc.start_distance[0]  # the other route is as short
        # the guidance leads PIBT along a's guide: every move it names is the guide's next vertex
        for t in range(plen[0]):
            k = lc.scat[0, a[t]]
            assert k >= 0 and lc.nbr[a[t], k] == a[t + 1]


def test_suo_guides_are_walks_within_the_margin_and_cut_collisions():
    from planner.suo import MARGIN as SUO_MARGIN

    s = load_movingai_scenario(
        "static_maps/movingai/room-32-32-4.map", "static_maps/movingai/room-32-32-4-random-1.scen", 128
    )
    lc = LaCAM(s)
    lc._guides(0, math.inf)
    paths, plen = lc.guide_paths
    hist = lc.suo_stats["collisions"]
    assert len(hist) >= 1 and hist == sorted(hist, reverse=True)
    for i in range(lc.n):
        p = paths[i, : plen[i] + 1]
        assert p[0] == lc.starts[i] and p[-1] == lc.goals[i]
        assert lc.start_distance[i] <= plen[i] <= lc.start_distance[i] + SUO_MARGIN
        m = lc.emask[lc.group[i]]
        for u, v in itertools.pairwise(p):
            if u != v:
                k = int(np.flatnonzero(lc.nbr[u, : lc.deg[u]] == v)[0])
                assert (int(m[u]) >> k) & 1
    # and the plan LaCAM finds with them is a valid one
    plan = solve(s, method="lacam", time_limit_s=10.0, seed=0)
    assert plan.status is Status.SOLVED and plan.diagnostics["suo"]["collisions"] == hist


def test_without_suo_there_is_no_guidance():
    s = scenario(TWO_ROUTES, [("a", (1, 2), (11, 2)), ("b", (1, 1), (11, 1))], connectivity=4, safety_margin=0.0)
    lc = LaCAM(s, suo=False)
    out = lc.run(time.monotonic() + 5, seed=0)
    assert out.configs is not None and lc.scat.size == 0 and out.stats["suo"] is None
