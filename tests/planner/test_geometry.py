"""planner.geometry: polyline lengths, exact segment-box distances, map clearance and closest approach."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.geometry import (
    closest_approach,
    point_box_distance,
    polyline_arclength,
    polyline_length,
    segment_box_distance,
    segment_clearance,
    segment_lengths,
)

from .helpers import ascii_grid


def test_polyline_lengths():
    pts = [[0.0, 0.0], [3.0, 4.0], [3.0, 6.0]]
    assert segment_lengths(pts).tolist() == [5.0, 2.0]
    assert polyline_arclength(pts).tolist() == [0.0, 5.0, 7.0] and polyline_length(pts) == 7.0
    assert segment_lengths([[1.0, 1.0]]).size == 0 and polyline_arclength([[1.0, 1.0]]).tolist() == [0.0]
    assert polyline_length(np.zeros((0, 2))) == 0.0


def test_point_and_segment_box_distances():
    lo, hi = np.array([[0.0, 0.0]]), np.array([[1.0, 1.0]])
    assert point_box_distance(np.array([[4.0, 5.0]]), lo, hi).tolist() == [5.0]
    assert point_box_distance(np.array([[0.5, 0.5]]), lo, hi).tolist() == [0.0]
    # a segment passing above the box at height 2, and one crossing it
    assert segment_box_distance([[-3.0, 2.0]], [[3.0, 2.0]], lo, hi).tolist() == [1.0]
    assert segment_box_distance([[-1.0, 0.5]], [[2.0, 0.5]], lo, hi).tolist() == [0.0]
    # the line x + y = 4 passes the corner (1, 1) at distance |2 − 4| / √2 = √2
    assert segment_box_distance([[1.0, 3.0]], [[3.0, 1.0]], lo, hi)[0] == pytest.approx(math.sqrt(2.0))


def test_segment_clearance_to_obstacles_and_the_border():
    grid = ascii_grid(".....", "..@..", ".....")
    # along row 0's centres: 0.5 m to the border below; the obstacle square (2, 1) is 0.5 m above y = 0.5
    got = segment_clearance(grid, [[0.5, 0.5]], [[4.5, 0.5]], search_radius=2.0)
    assert got.tolist() == [0.5]
    far = segment_clearance(ascii_grid("....."), [[2.5, 0.5]], [[2.5, 0.5]], search_radius=2.0)
    assert far.tolist() == [0.5]  # the border only
    assert segment_clearance(grid, [[-1.0, 0.5]], [[0.5, 0.5]], search_radius=1.0).tolist() == [0.0]  # outside


def test_closest_approach_of_two_linear_motions():
    # relative position from (-2, 1) to (2, 1): closest at the middle, 1 m apart
    d, u = closest_approach(np.array([[-2.0, 1.0]]), np.array([[2.0, 1.0]]))
    assert d.tolist() == [1.0] and u.tolist() == [0.5]
    d, u = closest_approach(np.array([[3.0, 4.0]]), np.array([[3.0, 4.0]]))  # no relative motion
    assert d.tolist() == [5.0] and u.tolist() == [0.0]
    d, u = closest_approach(np.array([[1.0, 0.0]]), np.array([[2.0, 0.0]]))  # moving apart: at the start
    assert d.tolist() == [1.0] and u.tolist() == [0.0]
