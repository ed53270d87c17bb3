"""The conventions of the planners' grid, defined once for the compiled kernels and for Python alike.

See docs/conventions.md. Every grid kernel (:mod:`planner._dstar_core`, :mod:`planner._spacetime_core`) works
on the **padded** grid: the map with a one-cell ring around it, flattened row-major, so that a neighbour of a
map cell never needs a bounds test. Kernels take their grid arrays in one style: flat padded arrays (``kind``,
``slope``, the raw occupancy) and the padded width.

- Cell codes (``kind``, uint8): :data:`FREE` (0), :data:`BLOCKED` (1: an inflated obstacle, a move touching it
  costs ρ) and :data:`OUTSIDE` (2: the padding ring; no move enters it).
- Padded cell index: ``i = (row + 1) · padded_width + (col + 1)`` (:func:`padded_index`, :func:`padded_cell`).
- Directions d = 0..7: d·45° counter-clockwise from +x, ``(drow, dcol) = (DR[d], DC[d])``; odd d are the
  diagonals. 4-connected grids use the even ones (:func:`directions`).
- No corner cutting: a diagonal move is only as free as its two side cells (:func:`cuts_corner`).
- A move's length: the resolution, √2 times it on a diagonal (:func:`move_length`).
- A cell's centre: ``(ox + (col + 0.5)·res, oy + (row + 0.5)·res)`` (:func:`cell_centre`).

The plain functions broadcast over numpy arrays (Python callers); the ``jit_`` twins are the same functions
compiled for the kernels (``njit(inline="always")``: no call overhead in the hot loops).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import njit

__all__ = [
    "BLOCKED",
    "DC",
    "DIRECTIONS",
    "DR",
    "FREE",
    "NO_HEADING",
    "OUTSIDE",
    "SQRT2",
    "cell_centre",
    "cuts_corner",
    "directions",
    "move_length",
    "neighbour",
    "padded_cell",
    "padded_index",
    "padded_shape",
]

#: Cell codes of a padded ``kind`` array.
FREE, BLOCKED, OUTSIDE = 0, 1, 2

#: ``(8,)`` row and column steps of direction d = 0..7.
DR = np.array([0, 1, 1, 1, 0, -1, -1, -1], dtype=np.int64)
DC = np.array([1, 1, 0, -1, -1, -1, 0, 1], dtype=np.int64)
#: ``(8, 2)`` (drow, dcol) of direction d = 0..7, counter-clockwise from +x in 45° steps.
DIRECTIONS = np.stack([DR, DC], axis=1)
#: The heading index of "no heading yet" (a start), after the eight directions.
NO_HEADING = 8
#: √2, a diagonal move's length in cells.
SQRT2 = math.sqrt(2.0)


def directions(connectivity: int) -> npt.NDArray[np.int64]:
    """The direction indices of a 4- or 8-connected grid."""
    if connectivity not in (4, 8):
        raise ValueError(f"connectivity must be 4 or 8, got {connectivity}")
    return np.arange(0, 8, 8 // connectivity, dtype=np.int64)


def padded_shape(shape: tuple[int, int]) -> tuple[int, int]:
    """``(H + 2, W + 2)``: the padded grid of an ``(H, W)`` map."""
    return int(shape[0]) + 2, int(shape[1]) + 2


def padded_index(row: Any, col: Any, padded_width: int) -> Any:
    """Flat padded index of map cell (row, col) (ints or arrays)."""
    return (row + 1) * padded_width + (col + 1)


def padded_cell(index: Any, padded_width: int) -> tuple[Any, Any]:
    """Map cell (row, col) of a flat padded index (ints or arrays); the inverse of :func:`padded_index`."""
    return index // padded_width - 1, index % padded_width - 1


def cell_centre(row: Any, col: Any, origin_x: float, origin_y: float, resolution: float) -> tuple[Any, Any]:
    """World (x, y) of the centre of cell (row, col) (ints, floats or arrays); row grows with +y."""
    return origin_x + (col + 0.5) * resolution, origin_y + (row + 0.5) * resolution


def move_length(d: int, resolution: float) -> float:
    """Length (m) of a grid move in direction ``d``: ``resolution``, or ``√2 · resolution`` on a diagonal."""
    return resolution * (SQRT2 if d & 1 else 1.0)


def _neighbour(u: int, d: int, padded_width: int) -> int:
    """The padded cell one move from ``u`` in direction ``d``."""
    return u + DR[d] * padded_width + DC[d]


def _cuts_corner(kind: npt.NDArray[np.uint8], padded_width: int, u: int, d: int) -> bool:
    """A diagonal move from padded cell ``u`` whose side cells are not both free (it would cut a corner)."""
    return (d & 1) == 1 and (kind[u + DC[d]] != FREE or kind[u + DR[d] * padded_width] != FREE)


neighbour = njit(cache=True, inline="always")(_neighbour)
cuts_corner = njit(cache=True, inline="always")(_cuts_corner)
jit_padded_index = njit(cache=True, inline="always")(padded_index)
jit_padded_cell = njit(cache=True, inline="always")(padded_cell)
jit_cell_centre = njit(cache=True, inline="always")(cell_centre)
jit_move_length = njit(cache=True, inline="always")(move_length)
