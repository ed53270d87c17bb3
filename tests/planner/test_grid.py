"""The grid conventions of planner.grid: one definition, the same answers from Python and from the kernels."""

from __future__ import annotations

import numpy as np
import pytest

from planner import _dstar_core, _spacetime_core
from planner.grid import (
    BLOCKED,
    DIRECTIONS,
    FREE,
    OUTSIDE,
    cell_centre,
    cuts_corner,
    directions,
    jit_move_length,
    jit_padded_cell,
    jit_padded_index,
    move_length,
    neighbour,
    padded_cell,
    padded_index,
    padded_shape,
)


def test_cell_codes_and_directions():
    assert (FREE, BLOCKED, OUTSIDE) == (0, 1, 2)
    assert DIRECTIONS.tolist() == [[0, 1], [1, 1], [1, 0], [1, -1], [0, -1], [-1, -1], [-1, 0], [-1, 1]]
    assert directions(8).tolist() == list(range(8)) and directions(4).tolist() == [0, 2, 4, 6]
    with pytest.raises(ValueError, match="4 or 8"):
        directions(6)


def test_padded_index_and_its_inverse():
    assert padded_shape((3, 5)) == (5, 7)
    assert padded_index(0, 0, 7) == 8 and padded_index(2, 4, 7) == 26  # (r + 1)·7 + (c + 1)
    assert padded_cell(26, 7) == (2, 4) and padded_cell(0, 7) == (-1, -1)  # the ring's corner
    rows, cols = np.meshgrid(np.arange(3), np.arange(5), indexing="ij")
    idx = padded_index(rows, cols, 7)
    assert np.unique(idx).size == 15
    back = padded_cell(idx, 7)
    assert back[0].tolist() == rows.tolist() and back[1].tolist() == cols.tolist()
    assert jit_padded_index(2, 4, 7) == 26 and jit_padded_cell(26, 7) == (2, 4)


def test_cell_centres_follow_the_conventions():
    assert cell_centre(0, 0, 0.0, 0.0, 1.0) == (0.5, 0.5)
    assert cell_centre(2, 1, 10.0, -4.0, 0.5) == (10.75, -2.75)  # x from the column, y from the row


def test_a_move_is_one_resolution_long_and_a_diagonal_root_two():
    assert [move_length(d, 0.5) for d in range(8)] == [0.5, 0.5 * np.sqrt(2.0)] * 4
    assert jit_move_length(3, 2.0) == 2.0 * np.sqrt(2.0) and jit_move_length(6, 2.0) == 2.0


def test_a_diagonal_never_cuts_a_blocked_corner():
    # padded 4 x 4 grid, map cells (0..1, 0..1); map cell (0, 1) blocked
    kind = np.full(16, OUTSIDE, dtype=np.uint8)
    for r in range(2):
        for c in range(2):
            kind[padded_index(r, c, 4)] = FREE
    kind[padded_index(0, 1, 4)] = BLOCKED
    u = padded_index(0, 0, 4)
    assert neighbour(u, 1, 4) == padded_index(1, 1, 4)
    assert cuts_corner(kind, 4, u, 1)  # (1, 1) from (0, 0): its side cell (0, 1) is blocked
    assert not cuts_corner(kind, 4, u, 2)  # straight moves have no corner
    assert not cuts_corner(kind, 4, padded_index(1, 0, 4), 0)
    # the kernels apply the same rule: D* Lite charges ρ, space-time A* forbids the move
    slope = np.zeros(16)
    cost = _dstar_core.edge_cost(kind, slope, 4, u, 1, _dstar_core.NO_HEADING, 1.0, 100.0, 1.0, 0.0, 0.0)
    assert cost == pytest.approx(100.0 + np.sqrt(2.0))
    assert _spacetime_core._move_allowed(kind, 4, u, 1) == -1
    assert _spacetime_core._move_allowed(kind, 4, u, 2) == padded_index(1, 0, 4)
