"""Pure scene geometry: terrain, instances, path segments, conflict stretches, ray picking."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from app.viz import geometry as geo
from planner import GridMap
from tests.planner.helpers import ascii_grid


def _terrain() -> GridMap:
    hm = np.array([[0.0, 1.0, 2.0], [0.0, 1.0, 2.0]])  # rises 1 m per cell along +x
    return GridMap(np.zeros((2, 3), dtype=bool), 1.0, np.array([10.0, 20.0]), hm)


def test_corner_heights_average_the_adjacent_cells():
    zc = geo.corner_heights(_terrain())
    assert zc.shape == (3, 4)
    np.testing.assert_allclose(zc[1], [0.0, 0.5, 1.5, 2.0])
    np.testing.assert_allclose(geo.corner_heights(ascii_grid("..", "..")), np.zeros((3, 3)))


def test_ground_height_is_bilinear_on_the_corners():
    g = _terrain()
    np.testing.assert_allclose(
        geo.ground_height(g, [[10.0, 21.0], [11.0, 21.0], [11.5, 21.0], [13.0, 22.0]]), [0, 0.5, 1.0, 2.0]
    )
    assert geo.ground_height(ascii_grid("..."), np.zeros((4, 2))).shape == (4,)


def test_terrain_mesh_covers_the_map_and_is_coloured():
    g = _terrain()
    m = geo.terrain_mesh(g)
    assert m.vertices.shape == (12, 3) and m.faces.shape == (12, 3)
    np.testing.assert_allclose(m.bounds, [[10.0, 20.0, 0.0], [13.0, 22.0, 2.0]])
    assert np.all(m.face_normals[:, 2] > 0)  # faces up
    cols = m.visual.vertex_colors[:, :3]
    assert len(np.unique(cols, axis=0)) > 2  # height ramp, not one colour
    slope = geo.terrain_mesh(g, "slope").visual.vertex_colors
    assert not np.array_equal(slope, m.visual.vertex_colors)
    with pytest.raises(ValueError, match="colour_by"):
        geo.terrain_mesh(g, "rainbow")


def test_a_flat_map_gets_a_flat_floor():
    m = geo.terrain_mesh(ascii_grid("....", "....", resolution=0.5))
    np.testing.assert_allclose(m.bounds, [[0, 0, 0], [2.0, 1.0, 0]])


def test_obstacle_instances_stand_on_the_ground_at_cell_centres():
    g = ascii_grid("..@", "@..", resolution=0.5)
    pos, scl = geo.obstacle_instances(g, np.argwhere(g.occupancy), 0.4)
    np.testing.assert_allclose(pos, [[1.25, 0.25, 0.2], [0.25, 0.75, 0.2]])
    np.testing.assert_allclose(scl, [[0.5, 0.5, 0.4]] * 2)
    assert geo.obstacle_instances(g, np.zeros((0, 2)), 0.4)[0].shape == (0, 3)


def test_obstacle_blocks_merge_neighbouring_cells_into_rectangles_that_cover_exactly_the_cells():
    g = ascii_grid("@@..@", "@@..@", "@@@.@", resolution=0.5)  # rows top-down: row 2 first
    pos, scl = geo.obstacle_blocks(g, g.occupancy, 0.4)
    assert len(pos) == 3  # rows 0-1 cols 0-1, row 2 cols 0-2, col 4 rows 0-2
    covered = np.zeros(g.shape, dtype=int)
    for (x, y, z), (sx, sy, sz) in zip(pos, scl, strict=True):
        assert z == pytest.approx(0.2) and sz == pytest.approx(0.4)
        c0, c1 = round((x - sx / 2) / 0.5), round((x + sx / 2) / 0.5)
        r0, r1 = round((y - sy / 2) / 0.5), round((y + sy / 2) / 0.5)
        covered[r0:r1, c0:c1] += 1
    np.testing.assert_array_equal(covered, g.occupancy.astype(int))  # every cell once, no free cell
    assert geo.obstacle_blocks(g, np.zeros(g.shape, bool), 0.4)[0].shape == (0, 3)


def test_path_segments_are_the_polyline_on_flat_maps_and_drape_on_terrain():
    g = ascii_grid("....", "....")
    seg = geo.path_segments([[0.5, 0.5], [2.5, 0.5], [2.5, 1.5]], g, 0.05)
    np.testing.assert_allclose(seg, [[[0.5, 0.5, 0.05], [2.5, 0.5, 0.05]], [[2.5, 0.5, 0.05], [2.5, 1.5, 0.05]]])
    assert geo.path_segments([[0.5, 0.5]], g, 0.05).shape == (0, 2, 3)
    t = _terrain()
    draped = geo.path_segments([[10.0, 21.0], [13.0, 21.0]], t, 0.0)
    assert len(draped) == 6  # half-cell pieces
    np.testing.assert_allclose(draped[:, 0, 2], geo.ground_height(t, draped[:, 0, :2]))


def test_a_plan_polyline_is_drawn_as_its_straight_runs():
    """A plan's points step cell by cell and repeat while a robot waits: drawn as they are, warehouse-100's
    paths were thousands of segments."""
    g = ascii_grid("......", "......", "......")
    plan = [[0.5, 0.5], [1.5, 0.5], [1.5, 0.5], [2.5, 0.5], [3.5, 0.5], [3.5, 1.5], [3.5, 2.5], [2.5, 2.5]]
    np.testing.assert_allclose(geo.straight_runs(plan), [[0.5, 0.5], [3.5, 0.5], [3.5, 2.5], [2.5, 2.5]])
    seg = geo.path_segments(plan, g, 0.0)
    assert len(seg) == 3
    np.testing.assert_allclose(seg[:, 0, :2], [[0.5, 0.5], [3.5, 0.5], [3.5, 2.5]])
    back = [[0.5, 0.5], [2.5, 0.5], [1.5, 0.5]]  # a turn back is a corner, not a straight run
    np.testing.assert_allclose(geo.straight_runs(back), back)
    diagonal = [[0.5, 0.5], [1.5, 1.5], [2.5, 2.5], [3.5, 2.5]]
    np.testing.assert_allclose(geo.straight_runs(diagonal), [[0.5, 0.5], [2.5, 2.5], [3.5, 2.5]])
    assert geo.path_segments([[0.5, 0.5], [0.5, 0.5]], g, 0.0).shape == (0, 2, 3)  # waiting only: nothing


def test_cut_polyline_and_interval_segments_give_exact_stretches():
    pts = [[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]]
    np.testing.assert_allclose(geo.cut_polyline(pts, 1.0, 3.0), [[1.0, 0.0], [2.0, 0.0], [2.0, 1.0]])
    np.testing.assert_allclose(geo.cut_polyline(pts, -5, 0.5), [[0.0, 0.0], [0.5, 0.0]])
    g = ascii_grid("...", "...", "...")
    seg = geo.interval_segments(pts, [[0.5, 1.0], [3.5, 9.0]], g, 0.1)
    np.testing.assert_allclose(seg[:, :, :2], [[[0.5, 0.0], [1.0, 0.0]], [[2.0, 1.5], [2.0, 2.0]]])
    assert geo.interval_segments(pts, [], g, 0.1).shape == (0, 2, 3)


def test_robot_colours_are_distinct():
    c = geo.robot_colors(50)
    assert c.shape == (50, 3) and c.dtype == np.uint8
    assert len(np.unique(c, axis=0)) == 50
    np.testing.assert_array_equal(geo.robot_colors(3), geo.PALETTE[:3])


def test_a_small_fleets_colours_are_far_apart():
    """The shipped scenarios have 2 to 9 robots: office's 4 once had a blue and a teal one could not tell apart."""
    c = geo.robot_colors(6).astype(float)
    d = np.linalg.norm(c[:, None] - c[None], axis=2)[np.triu_indices(6, 1)]
    assert d.min() > 75  # (blue and teal: 61)


def test_cylinder_stands_on_the_ground_with_unit_radius():
    v, f = geo.cylinder_mesh()
    np.testing.assert_allclose(v[:, 2].min(), 0.0, atol=1e-12)
    np.testing.assert_allclose(v[:, 2].max(), 1.0)
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]).max(), 1.0)
    assert f.max() < len(v)


# ---------------------------------------------------------------------------------------------- picking
def _occ(g):
    return np.array(g.occupancy)


def test_a_ray_from_above_picks_the_cell_below():
    g = ascii_grid(".....", ".....", ".....")
    hit = geo.pick_cell(g, (3.2, 1.7, 10.0), (0, 0, -1), _occ(g), 1.0)
    assert hit.cell == (1, 3) and not hit.on_obstacle
    np.testing.assert_allclose(hit.point, [3.2, 1.7, 0.0], atol=1e-6)


def test_an_oblique_ray_hits_the_side_of_a_box_before_the_ground_behind_it():
    g = ascii_grid(".....", "..@..", ".....")
    # from the left at 0.5 m height, going right and slightly down: it meets the box's left face at x = 2
    hit = geo.pick_cell(g, (0.0, 1.5, 0.5), (1.0, 0.0, -0.1), _occ(g), 1.0)
    assert hit.cell == (1, 2) and hit.on_obstacle
    np.testing.assert_allclose(hit.point[0], 2.0, atol=1e-6)
    free = np.zeros_like(_occ(g))  # without the box the same ray reaches the floor at x = 5: off the map
    assert geo.pick_cell(g, (0.0, 1.5, 0.5), (1.0, 0.0, -0.1), free, 1.0) is None
    low = geo.pick_cell(g, (0.0, 1.5, 0.5), (1.0, 0.0, -0.2), free, 1.0)  # floor at x = 2.5
    assert low.cell == (1, 2) and not low.on_obstacle


def test_the_top_of_a_box_picks_the_box():
    g = ascii_grid(".....", "..@..", ".....")
    hit = geo.pick_cell(g, (2.5, 1.5, 5.0), (0.0, 0.0, -1.0), _occ(g), 1.0)
    assert hit.cell == (1, 2) and hit.on_obstacle
    np.testing.assert_allclose(hit.point[2], 1.0, atol=1e-6)


def test_rays_that_miss_the_map_pick_nothing():
    g = ascii_grid("...", "...")
    assert geo.pick_cell(g, (10.0, 10.0, 5.0), (0, 0, -1), _occ(g), 1.0) is None
    assert geo.pick_cell(g, (1.0, 1.0, 5.0), (0, 0, 1), _occ(g), 1.0) is None  # looking up
    assert geo.pick_cell(g, (1.0, 1.0, 5.0), (1, 0, 0), _occ(g), 1.0) is None  # level, above everything


def test_picking_on_terrain_finds_the_surface():
    t = _terrain()
    hit = geo.pick_cell(t, (12.5, 20.5, 10.0), (0, 0, -1), np.zeros((2, 3), bool), 1.0)
    assert hit.cell == (0, 2)
    np.testing.assert_allclose(hit.point[2], geo.ground_height(t, [[12.5, 20.5]])[0], atol=1e-6)


@given(
    x=st.floats(0.01, 7.99),
    y=st.floats(0.01, 4.99),
    dx=st.floats(-0.5, 0.5),
    dy=st.floats(-0.5, 0.5),
)
def test_any_downward_ray_on_a_flat_free_map_picks_the_cell_it_reaches_the_floor_in(x, y, dx, dy):
    assume(min(abs(x - round(x)), abs(y - round(y))) > 1e-6)  # not on a cell border
    g = ascii_grid(*["." * 8] * 5)
    origin = np.array([x - 4 * dx, y - 4 * dy, 4.0])  # reaches z = 0 at (x, y)
    hit = geo.pick_cell(g, origin, (dx, dy, -1.0), _occ(g), 1.0)
    assert hit is not None
    assert hit.cell == tuple(int(v) for v in g.world_to_cell([x, y]))
    np.testing.assert_allclose(hit.point, [x, y, 0.0], atol=1e-6)


def test_robot_colours_stay_clear_of_the_collision_region_red():
    from app.viz.layers import CONFLICT_RGB

    cols = geo.robot_colors(120).astype(float) / 255.0
    mx, mn = cols.max(1), cols.min(1)
    r, g, b = cols.T
    d = np.where(mx > mn, mx - mn, 1.0)
    hue = np.where(mx == r, (g - b) / d % 6, np.where(mx == g, (b - r) / d + 2, (r - g) / d + 4)) / 6.0
    red_like = (np.minimum(hue, 1 - hue) < 0.05) & ((mx - mn) / np.maximum(mx, 1e-9) > 0.5)
    assert not red_like.any()
    dist = np.linalg.norm(geo.robot_colors(120).astype(float) - np.array(CONFLICT_RGB), axis=1)
    assert dist.min() > 80
