"""D* Lite: exact costs and paths on hand-built grids, agreement with scipy's Dijkstra on random grids,
incremental repair equal to planning from scratch, and the slope and turn weights."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.sparse.csgraph import dijkstra

from planner import CostGrid, DStarLite, GridMap, NoPathError, Weights, load_scenario, plan_path, plan_paths
from planner.grid import DIRECTIONS

from .helpers import ascii_grid

SQ2 = math.sqrt(2.0)


def cells(path):
    return [tuple(c) for c in path.cells.tolist()]


def test_straight_corridor():
    p = plan_path(ascii_grid("....."), (0, 0), (0, 4), clearance=0.0)
    assert cells(p) == [(0, 0), (0, 1), (0, 2), (0, 3), (0, 4)]
    assert p.cost == pytest.approx(4.0) and p.length == pytest.approx(4.0)
    np.testing.assert_allclose(p.points[[0, -1]], [[0.5, 0.5], [4.5, 0.5]])


def test_open_diagonal_costs_sqrt2_per_step():
    p = plan_path(ascii_grid("...", "...", "..."), (0, 0), (2, 2), clearance=0.0)
    assert cells(p) == [(0, 0), (1, 1), (2, 2)]
    assert p.cost == pytest.approx(2 * SQ2)


def test_no_corner_cutting():
    p = plan_path(ascii_grid(".@", ".."), (0, 0), (1, 1), clearance=0.0)
    assert cells(p) == [(0, 0), (1, 0), (1, 1)]
    assert p.cost == pytest.approx(2.0)


def test_unique_detour_through_a_gap():
    grid = ascii_grid(
        "@@@.@@",
        "......",
        "@@@@@.",
        "......",
    )
    p = plan_path(grid, (3, 0), (0, 3), clearance=0.0)
    # along row 3, up through the gap in column 5, back along row 1, up into (0, 3); every diagonal
    # shortcut would cut a blocked corner
    assert cells(p) == [
        (3, 0),
        (3, 1),
        (3, 2),
        (3, 3),
        (3, 4),
        (3, 5),
        (2, 5),
        (1, 5),
        (1, 4),
        (1, 3),
        (0, 3),
    ]
    assert p.cost == pytest.approx(10.0)


def test_wall_across_the_map_means_no_path():
    with pytest.raises(NoPathError, match="no collision-free path"):
        plan_path(ascii_grid("..@..", "..@..", "..@.."), (0, 0), (2, 4), clearance=0.0)


def test_inflation_closes_a_narrow_gap():
    grid = ascii_grid(".....", "@@.@@", ".....")
    assert plan_path(grid, (0, 0), (2, 4), clearance=0.45).cost < 1e6
    with pytest.raises(NoPathError):
        plan_path(grid, (0, 0), (2, 4), clearance=0.55)  # 0.5 m from both sides of the gap


def test_slope_term_exact_cost():
    g = GridMap(np.zeros((1, 3), dtype=bool), 1.0, heightmap=np.array([[0.0, 1.0, 2.0]]))
    p = plan_path(g, (0, 0), (0, 2), clearance=0.0, weights=Weights(alpha=(1.0, 2.0, 0.0)))
    # σ = 1 in every cell, so each 1 m move costs 1 + 2·1·(1 + 1)/2 = 3
    assert p.cost == pytest.approx(6.0)


def test_turn_term_exact_cost():
    grid = ascii_grid("...", "@@.", "@@.")
    p0 = plan_path(grid, (0, 0), (2, 2), clearance=0.0)
    p1 = plan_path(grid, (0, 0), (2, 2), clearance=0.0, weights=Weights(alpha=(1.0, 0.0, 0.5)))
    assert cells(p1) == [(0, 0), (0, 1), (0, 2), (1, 2), (2, 2)]
    assert p0.cost == pytest.approx(4.0)
    assert p1.cost == pytest.approx(4.0 + 0.5 * 2)  # one 90° turn = 2 units of 45°


def test_edge_cost_definition():
    # ρ = 1e4: above any free path's cost on this map, so the grid keeps it (free_path_bound)
    cg = CostGrid(ascii_grid("...", ".@.", "..."), 0.0, Weights(rho=1e4, alpha=(2.0, 0.0, 1.0)))
    assert cg.rho == 1e4
    assert DIRECTIONS[1].tolist() == [1, 1]  # direction 1 is +x +y: (drow, dcol) = (1, 1)
    assert cg.edge_cost((0, 0), 0) == pytest.approx(2.0)
    assert cg.edge_cost((0, 0), 1) == pytest.approx(1e4 + 2 * SQ2)  # into the obstacle
    assert cg.edge_cost((0, 1), 1, heading=0) == pytest.approx(1e4 + 2 * SQ2 + 1)  # corner cut + 45° turn
    assert cg.edge_cost((0, 0), 0, heading=4) == pytest.approx(2.0 + 4)  # reversing is 180°
    assert cg.edge_cost((0, 0), 4) == math.inf  # off the map


# ------------------------------------------------------------------------------------------------ properties
def _random_case(seed: int, h: int, w: int):
    rng = np.random.default_rng(seed)
    occ = rng.random((h, w)) < rng.uniform(0.0, 0.35)
    hm = rng.random((h, w)) * 2 if rng.random() < 0.5 else None
    grid = GridMap(occ, float(rng.choice([0.5, 1.0])), heightmap=hm)
    weights = Weights(rho=1e5, alpha=(1.0, float(rng.uniform(0, 3)), 0.0))
    conn = int(rng.choice([4, 8]))
    clearance = float(rng.choice([0.0, 0.3, 0.6])) * grid.resolution
    return rng, grid, weights, conn, clearance


def _scipy_cost(cg: CostGrid, start, goal, headings: bool) -> float:
    nh = 9 if headings else 1
    src = int(cg.index(start)) * nh + (8 if headings else 0)
    dist = dijkstra(cg.to_csgraph(headings=headings), directed=True, indices=src)
    gi = int(cg.index(goal))
    return float(dist[gi * nh : (gi + 1) * nh].min())


def _cost_or_inf(ds: DStarLite) -> float:
    try:
        return ds.plan().cost
    except NoPathError:
        return math.inf


@given(st.integers(0, 2**32 - 1), st.integers(2, 64), st.integers(2, 64))
def test_cost_equals_scipy_dijkstra_on_the_same_graph(seed, h, w):
    rng, grid, weights, conn, clearance = _random_case(seed, h, w)
    cg = CostGrid(grid, clearance, weights, connectivity=conn)
    start, goal = (tuple(int(v) for v in rng.integers(0, [h, w])) for _ in range(2))
    ref = _scipy_cost(cg, start, goal, headings=False)
    got = _cost_or_inf(DStarLite(cg, start, goal))
    if ref >= weights.rho:
        assert got == math.inf  # "no collision-free path", never a path through an obstacle
    else:
        assert got == pytest.approx(ref, rel=1e-12, abs=1e-9)


@given(st.integers(0, 2**32 - 1), st.integers(2, 24), st.integers(2, 24))
def test_heading_states_make_the_turn_cost_exact(seed, h, w):
    rng, grid, weights, conn, clearance = _random_case(seed, h, w)
    weights = Weights(rho=weights.rho, alpha=(1.0, weights.alpha[1], float(rng.uniform(0.1, 2.0))))
    cg = CostGrid(grid, clearance, weights, connectivity=conn)
    start, goal = (tuple(int(v) for v in rng.integers(0, [h, w])) for _ in range(2))
    ref = _scipy_cost(cg, start, goal, headings=True)
    got = _cost_or_inf(DStarLite(cg, start, goal))
    assert got == (math.inf if ref >= weights.rho else pytest.approx(ref, rel=1e-12, abs=1e-9))


@given(st.integers(0, 2**32 - 1), st.integers(3, 40), st.integers(3, 40), st.booleans())
def test_incremental_replan_equals_planning_from_scratch(seed, h, w, turns):
    rng, grid, weights, conn, clearance = _random_case(seed, h, w)
    if turns:
        weights = Weights(rho=weights.rho, alpha=(1.0, weights.alpha[1], 0.7))
    start, goal = (tuple(int(v) for v in rng.integers(0, [h, w])) for _ in range(2))
    ds = DStarLite(CostGrid(grid, clearance, weights, connectivity=conn), start, goal)
    _cost_or_inf(ds)
    for _ in range(4):
        batch = rng.integers(0, [h, w], size=(int(rng.integers(1, 8)), 2))
        ds.update_cells(batch, rng.random(len(batch)) < 0.6)
        try:
            path = ds.plan()
            cost = path.cost
        except NoPathError:
            path, cost = None, math.inf
        fresh_costs = CostGrid(grid.with_occupancy(ds.costs.occupancy), clearance, weights, connectivity=conn)
        np.testing.assert_array_equal(fresh_costs.kind, ds.costs.kind)  # local re-inflation is exact
        fresh = _cost_or_inf(DStarLite(fresh_costs, ds.start, goal))
        assert cost == (math.inf if fresh == math.inf else pytest.approx(fresh, rel=1e-12, abs=1e-9))
        if path is not None and len(path.cells) > 2:
            ds.move_to(tuple(int(v) for v in path.cells[1]), heading=None)


def test_incremental_repair_expands_far_fewer_states_than_a_fresh_plan():
    rng = np.random.default_rng(5)
    occ = rng.random((120, 120)) < 0.15
    occ[:3, :3] = occ[-3:, -3:] = False
    grid = GridMap(occ, 1.0)
    ds = DStarLite(CostGrid(grid, 0.4), (1, 1), (118, 118))
    first = ds.plan()
    k = len(first.cells) // 4
    ds.move_to(tuple(first.cells[k]))
    ds.plan()
    ahead = first.cells[k + 5]
    block = [(ahead[0] + dr, ahead[1] + dc) for dr in range(-2, 3) for dc in range(-2, 3)]
    assert ds.update_cells(block, True) > 0
    repaired = ds.plan()
    fresh = DStarLite(CostGrid(grid.with_occupancy(ds.costs.occupancy), 0.4), ds.start, (118, 118)).plan()
    assert repaired.cost == pytest.approx(fresh.cost)
    assert not any(tuple(c) in set(block) for c in repaired.cells.tolist())
    assert repaired.expansions * 5 < fresh.expansions


def test_unreachable_goal_after_an_update_raises_no_path():
    ds = DStarLite(CostGrid(ascii_grid(".....", ".....", "....."), 0.0), (1, 0), (1, 4))
    assert ds.plan().cost == pytest.approx(4.0)
    ds.update_cells([(0, 2), (1, 2), (2, 2)], True)
    with pytest.raises(NoPathError):
        ds.plan()
    ds.update_cells([(2, 2)], False)
    assert ds.plan().cost == pytest.approx(2 + 2 * SQ2)


# ------------------------------------------------------------------------------------------------ weights
def _climb(grid: GridMap, path) -> float:
    z = grid.heightmap[path.cells[:, 0], path.cells[:, 1]]
    return float(np.abs(np.diff(z)).sum())


def test_slope_weight_makes_the_terrain_path_avoid_the_hill():
    s = load_scenario("static_maps/hills.json")
    rover = s.robots[0]
    sloped = plan_paths(s)[0]
    flat = plan_paths(s.replace(weights=Weights(alpha=(1.0, 0.0, 0.0))))[0]
    straight = math.dist(rover.start, rover.goal)
    assert flat.length == pytest.approx(straight, rel=0.02)
    assert sloped.length > 1.2 * flat.length  # goes round
    assert _climb(s.grid, sloped.grid_path) < 0.5 * _climb(s.grid, flat.grid_path)


def test_turn_weight_reduces_the_number_of_turns():
    grid = ascii_grid(*(["." * 30] * 30))
    plain = plan_path(grid, (0, 0), (29, 17), clearance=0.0)
    smooth = plan_path(grid, (0, 0), (29, 17), clearance=0.0, weights=Weights(alpha=(1.0, 0.0, 1.0)))
    assert smooth.n_turns == 1 and smooth.n_turns <= plain.n_turns
    warehouse = load_scenario("static_maps/warehouse.json")
    w_turn = warehouse.replace(weights=Weights(alpha=(1.0, 0.0, 2.0)))
    turns0 = sum(p.grid_path.n_turns for p in plan_paths(warehouse))
    turns1 = sum(p.grid_path.n_turns for p in plan_paths(w_turn))
    assert turns1 < turns0


def test_a_start_on_the_first_move_joins_it_instead_of_doubling_back():
    from planner.dstar import with_endpoints

    p = plan_path(ascii_grid("....."), (0, 0), (0, 4), clearance=0.0)
    # a robot stopped between the centres of cells (0, 0) and (0, 1), and a goal short of the last centre
    pts = with_endpoints(p, (0.8, 0.5), (4.2, 0.5))
    np.testing.assert_allclose(pts, [[0.8, 0.5], [1.5, 0.5], [2.5, 0.5], [3.5, 0.5], [4.2, 0.5]])
    # off the move's line: go to the cell's centre first
    pts = with_endpoints(p, (0.5, 0.7), (4.5, 0.5))
    np.testing.assert_allclose(pts[:2], [[0.5, 0.7], [0.5, 0.5]])
