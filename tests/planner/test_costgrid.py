"""CostGrid: the padded layout, the inflation, exact f_pp edge costs, local re-inflation and the csgraph export."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import CostGrid, GridMap, Robot, Scenario, Status, Weights, grid_from_rows, solve
from planner.costgrid import free_path_bound
from planner.dstar import plan_path
from planner.grid import BLOCKED, FREE, OUTSIDE

from .helpers import ascii_grid, scenario


def test_layout_codes_and_indexing():
    cg = CostGrid(ascii_grid("...", ".@.", "..."), 0.0)
    assert (cg.height, cg.width, cg.padded_height, cg.padded_width) == (3, 3, 5, 5)
    kind = cg.kind.reshape(5, 5)
    assert kind[0].tolist() == [OUTSIDE] * 5 and kind[:, 0].tolist() == [OUTSIDE] * 5
    assert kind[2, 2] == BLOCKED and kind[1, 1] == FREE
    assert cg.index((1, 1)) == 12 and cg.index([[0, 0], [2, 2]]).tolist() == [6, 18]
    assert cg.cell([6, 18]).tolist() == [[0, 0], [2, 2]]
    assert cg.blocked.tolist() == [[False] * 3, [False, True, False], [False] * 3]
    assert cg.contains((2, 2)) and not cg.contains((3, 0)) and not cg.contains((0, -1))


def test_inflation_blocks_cells_whose_centre_is_closer_than_the_clearance():
    grid = ascii_grid(".....", ".....", "..@..", ".....", ".....")
    # centre (1, 2) is 0.5 m from the obstacle's square, (1, 1) is √0.5 ≈ 0.71 m, (0, 2) 1.5 m; the border 0.5 m
    cg = CostGrid(grid, 0.6)
    assert cg.blocked[1, 2] and not cg.blocked[1, 1] and cg.blocked[0, 2]  # (0, 2) is 0.5 m from the border
    assert not CostGrid(grid, 0.5).blocked[1, 2]  # closer than, not at


def test_edge_costs_are_exact():
    w = Weights(rho=1e4, alpha=(2.0, 3.0, 1.0))  # above any free path's cost on this map: kept as it is
    hm = np.array([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]])
    cg = CostGrid(GridMap(np.zeros((2, 3), dtype=bool), 1.0, heightmap=hm), 0.0, w)
    # slope 1 everywhere: a straight move costs α1·1 + α2·1·(1 + 1)/2 = 5, a diagonal √2 times that
    assert cg.edge_cost((0, 0), 0) == pytest.approx(5.0)
    assert cg.edge_cost((0, 0), 1) == pytest.approx(5.0 * math.sqrt(2.0))
    # turning from heading 2 (+row) to direction 0 (+col) is 2·45°: α3·2
    assert cg.edge_cost((0, 0), 0, heading=2) == pytest.approx(7.0)
    assert cg.edge_cost((0, 0), 4) == math.inf  # out of the map
    assert cg.weights_tuple == (1e4, 2.0, 3.0, 1.0)


def test_set_cells_reinflates_and_reports_what_changed():
    cg = CostGrid(ascii_grid("....", "....", "...."), 0.0)
    changed = cg.set_cells([(1, 1)], True)
    assert cg.cell(changed).tolist() == [[1, 1]] and cg.blocked[1, 1] and cg.occupancy[1, 1]
    assert cg.set_cells([(1, 1)], True).size == 0  # no change the second time
    assert cg.cell(cg.set_cells([(1, 1)], False)).tolist() == [[1, 1]] and not cg.blocked.any()
    with pytest.raises(ValueError, match="outside the 3x4 grid"):
        cg.set_cells([(3, 0)], True)


def test_to_csgraph_holds_every_move_of_the_grid():
    cg = CostGrid(ascii_grid("..", ".."), 0.0, Weights(rho=100.0))
    g = cg.to_csgraph()
    # 4 cells, 3 moves each (two straight, one diagonal) on a 2 x 2 map
    assert g.nnz == 12 and g.shape == (16, 16)
    assert g[cg.index((0, 0)), cg.index((1, 1))] == pytest.approx(math.sqrt(2.0))


def test_of_scenario_uses_the_scenarios_weights_and_connectivity():
    s = scenario(["...."], [("a", (0, 0), (3, 0))], connectivity=4, weights=Weights(rho=700.0))
    cg = CostGrid.of_scenario(s, s.clearance(s.robots[0]))
    assert cg.connectivity == 4 and cg.dirs.tolist() == [0, 2, 4, 6] and cg.rho == 700.0
    assert cg.clearance == pytest.approx(0.35 + s.safety_margin)


def test_rho_exceeds_every_free_path_so_a_long_corridor_is_not_an_obstacle():
    """A path costing more than the weights' ρ (here 100 m along a 1 x 201 corridor, ρ = 50) is still free:
    the grid raises ρ above any free path's cost, and D* Lite finds the corridor rather than a 'crossing'."""
    g = grid_from_rows(["." * 201])
    w = Weights(rho=50.0)
    cg = CostGrid(g, 0.3, w)
    assert cg.rho > 9 * 201 * math.sqrt(2) and cg.rho == free_path_bound((1, 201), 1.0, 0.0, w.alpha)
    assert CostGrid(g, 0.3, Weights(rho=1e9)).rho == 1e9  # a larger ρ is kept
    path = plan_path(g, (0, 0), (0, 200), clearance=0.3, weights=w)
    assert path.cost == pytest.approx(200.0) and len(path.cells) == 201
    s = Scenario("long", g, (Robot("a", (0.5, 0.5), (200.5, 0.5), 0.3, 1.0),), weights=w, method="prioritized")
    plan = solve(s)
    assert plan.status is Status.SOLVED and plan.trajectories[0].arrival_time == pytest.approx(200.0)
