"""GridMap frames, slope and exact inflation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner import GridMap, inflate_occupancy
from planner.maps import obstacle_distance

from .helpers import ascii_grid


def test_world_cell_conversions_follow_the_interface():
    g = GridMap(np.zeros((4, 6), dtype=bool), resolution=0.5, origin=np.array([10.0, -2.0]))
    # cell (row 1, col 2) covers x in [11, 11.5), y in [-1.5, -1); centre (11.25, -1.25)
    np.testing.assert_allclose(g.cell_center([1, 2]), [11.25, -1.25])
    assert g.world_to_cell([11.0, -1.5]).tolist() == [1, 2]
    assert g.world_to_cell([11.4999, -1.0001]).tolist() == [1, 2]
    assert g.world_to_cell([11.5, -1.0]).tolist() == [2, 3]
    assert g.contains([10.0, -2.0]) and not g.contains([13.0, 0.0]) and not g.contains([9.99, -1.0])
    np.testing.assert_allclose(g.extent, [[10.0, -2.0], [13.0, 0.0]])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"occupancy": np.zeros(3, dtype=bool)}, "shape"),
        ({"occupancy": np.zeros((2, 2), dtype=int)}, "bool"),
        ({"occupancy": np.zeros((2, 2), dtype=bool), "resolution": 0.0}, "resolution"),
        ({"occupancy": np.zeros((2, 2), dtype=bool), "origin": [0.0, np.nan]}, "origin"),
        ({"occupancy": np.zeros((2, 2), dtype=bool), "heightmap": np.zeros((3, 2))}, "heightmap"),
    ],
)
def test_gridmap_rejects_bad_arrays_with_the_expected_shape_in_the_message(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GridMap(**kwargs)


def test_gridmap_is_immutable():
    g = ascii_grid("..", "..")
    with pytest.raises(ValueError):
        g.occupancy[0, 0] = True
    g2 = g.with_cells([[0, 1]], True)
    assert g2.occupancy[0, 1] and not g.occupancy[0, 1]


def test_slope_of_a_plane_is_its_gradient():
    y, x = np.mgrid[0:5, 0:7] * 0.5
    g = GridMap(np.zeros((5, 7), dtype=bool), 0.5, heightmap=0.3 * x - 0.4 * y)
    np.testing.assert_allclose(g.slope(), 0.5)
    assert not ascii_grid("...").slope().any()


def test_inflation_of_one_cell_is_exact_for_squares():
    occ = np.zeros((5, 5), dtype=bool)
    occ[2, 2] = True
    # 4-neighbours: 0.5 m from the square; diagonal neighbours: √0.5 ≈ 0.707 m; two away: 1.5 m.
    near = inflate_occupancy(occ, 1.0, 0.6, border_is_wall=False)
    assert near.sum() == 5 and near[1, 2] and near[2, 1] and not near[1, 1]
    diag = inflate_occupancy(occ, 1.0, 0.71, border_is_wall=False)
    assert diag.sum() == 9 and not diag[0, 2]
    assert inflate_occupancy(occ, 1.0, 1.5, border_is_wall=False)[0, 2] == 0  # exactly 1.5: touching is fine
    assert inflate_occupancy(occ, 1.0, 1.5001, border_is_wall=False)[0, 2]


def test_the_border_counts_as_a_wall():
    occ = np.zeros((3, 3), dtype=bool)
    blocked = inflate_occupancy(occ, 1.0, 0.6)
    assert blocked.sum() == 8 and not blocked[1, 1]
    assert not inflate_occupancy(occ, 1.0, 0.5).any()
    np.testing.assert_allclose(obstacle_distance(occ, 1.0)[1, 1], 1.5)


def _brute_distance(occ: np.ndarray, res: float) -> np.ndarray:
    h, w = occ.shape
    rr, cc = np.nonzero(np.pad(occ, 1, constant_values=True))
    rr, cc = rr - 1, cc - 1
    out = np.full(occ.shape, np.inf)
    for r in range(h):
        for c in range(w):
            dx = np.maximum(np.abs(cc - c) - 0.5, 0) * res
            dy = np.maximum(np.abs(rr - r) - 0.5, 0) * res
            dx[cc == c] = 0
            dy[rr == r] = 0
            out[r, c] = np.hypot(dx, dy).min()
    return out


@given(
    st.integers(1, 12),
    st.integers(1, 12),
    st.integers(0, 2**32 - 1),
    st.sampled_from([0.25, 0.5, 1.0]),
)
def test_obstacle_distance_equals_brute_force_point_to_square_distance(h, w, seed, res):
    occ = np.random.default_rng(seed).random((h, w)) < 0.25
    np.testing.assert_allclose(obstacle_distance(occ, res), _brute_distance(occ, res), atol=1e-9)


def test_inflated_at_a_few_cells_equals_the_whole_map_inflation():
    rng = np.random.default_rng(0)
    for _ in range(200):
        h, w = (int(v) for v in rng.integers(1, 12, 2))
        grid = GridMap(rng.random((h, w)) < rng.random() * 0.5, float(rng.choice([0.25, 0.3, 0.5, 1.0])))
        clearance = float(rng.choice([0.0, 0.1, 0.25, 0.35, 0.5, 0.75, 1.0, 1.3, grid.resolution]))
        cells = np.argwhere(np.ones((h, w), dtype=bool))
        full = grid.inflated(clearance)
        assert np.array_equal(grid.inflated_at(cells, clearance), full[cells[:, 0], cells[:, 1]])


def test_obstacle_distance_at_some_cells_is_the_whole_maps_below_each_horizon():
    rng = np.random.default_rng(1)
    for _ in range(300):
        h, w = (int(v) for v in rng.integers(1, 16, 2))
        grid = GridMap(rng.random((h, w)) < rng.random() * 0.4, float(rng.choice([0.25, 0.3, 0.5, 1.0])))
        n = int(rng.integers(1, 6))
        cells = np.column_stack([rng.integers(0, h, n), rng.integers(0, w, n)])
        horizons = rng.choice([0.0, 0.2, 0.5, 1.0, 2.5, 7.0, 1e3], n)  # per cell; huge ones reach the whole map
        full = obstacle_distance(grid.occupancy, grid.resolution)[cells[:, 0], cells[:, 1]]
        got = grid.obstacle_distance_at(cells, horizons)
        exact = full < horizons
        assert np.array_equal(got[exact], full[exact]) and (got[~exact] >= horizons[~exact]).all()
        clear = rng.choice([0.0, 0.25, 0.35, 0.5, 1.0, grid.resolution], n)
        assert np.array_equal(grid.inflated_at(cells, clear), grid.occupancy[cells[:, 0], cells[:, 1]] | (full < clear))


def test_a_huge_clearance_costs_no_more_than_the_map():
    """A client sets a robot's radius: 1 km on a 3 x 6 map once padded the whole map by 1000 cells a side and
    ran a 4000 x 4000 distance transform (2.9 s, 600 MB) to say "inflated"."""
    import tracemalloc

    grid = GridMap(np.zeros((3, 6), dtype=bool), 1.0)
    tracemalloc.start()
    try:
        assert grid.inflated_at([[0, 0], [1, 3]], 1000.0).tolist() == [True, True]
        assert grid.obstacle_distance_at([[1, 3]], 1e9).tolist() == [1.5]
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000
