"""Safe interval path planning (SIPP) in MAPF mode against other robots' reserved paths.

An explicit, incremental reservation table (:class:`SafeIntervalTable`) and the search over (cell, safe
interval) states (Phillips & Likhachev, ICRA 2011; as MAPF-LNS2 replans neighbourhoods, Li et al., AAAI 2022),
compiled in :mod:`planner._sipp_core` (see its docstring for the table's layout and the goal-holding rule).
``lns`` uses it as its replanner in MAPF mode; it finds the same earliest arrival as the space-time A*.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from . import _sipp_core as core
from ._spacetime_core import FOUND, INF_STEPS
from .grid import FREE, OUTSIDE, directions

__all__ = ["SafeIntervalTable", "warm_up"]

_WORD = 64


class SafeIntervalTable:
    """Which robot holds which padded cell at which step, for ``n_cells`` padded cells (MAPF mode).

    Args:
        n_cells: padded cells of the grid (``kind.size``).
        padded_width: the padded grid's width.
        horizon: steps to make room for at first (it grows as longer paths are added).
    """

    def __init__(self, n_cells: int, padded_width: int, horizon: int = _WORD) -> None:
        self.n_cells, self.wp = int(n_cells), int(padded_width)
        words = max(1, -(-int(horizon) // _WORD))
        self.code = np.zeros((self.n_cells, words * _WORD), dtype=np.uint8)
        self.bits = np.zeros((self.n_cells, words), dtype=np.uint64)
        self.rest_from = np.full(self.n_cells, INF_STEPS, dtype=np.int64)
        self.rest_robot = np.full(self.n_cells, -1, dtype=np.int64)

    @property
    def horizon(self) -> int:
        """Steps the dense table covers (beyond it only robots resting at their goals hold cells)."""
        return int(self.code.shape[1])

    def _fit(self, steps: int) -> None:
        if steps <= self.horizon:
            return
        words = max(2 * self.bits.shape[1], -(-steps // _WORD))
        code = np.zeros((self.n_cells, words * _WORD), dtype=np.uint8)
        bits = np.zeros((self.n_cells, words), dtype=np.uint64)
        code[:, : self.horizon] = self.code
        bits[:, : self.bits.shape[1]] = self.bits
        self.code, self.bits = code, bits

    def occupy(self, j: int, cells: npt.NDArray[np.int64]) -> None:
        """Reserve robot ``j`` at ``cells[k]`` at step k, then resting at ``cells[-1]`` for good."""
        cells = np.ascontiguousarray(cells, dtype=np.int64)
        self._fit(cells.size)
        core.occupy(self.code, self.bits, self.rest_from, self.rest_robot, cells, j, self.wp)

    def occupy_all(self, at_all, toff, tK, members: npt.NDArray[np.int64]) -> None:
        """:meth:`occupy` for the robots ``members`` of an LNS store (cells ``at_all[toff[j]:][: tK[j] + 1]``)."""
        if members.size:
            self._fit(int(tK[members].max()) + 1)
        core.occupy_all(self.code, self.bits, self.rest_from, self.rest_robot, at_all, toff, tK, members, self.wp)

    def vacate(self, j: int, cells: npt.NDArray[np.int64]) -> None:
        """Remove robot ``j``'s reservation made by :meth:`occupy` with the same ``cells``."""
        core.vacate(self.code, self.bits, self.rest_from, self.rest_robot, np.ascontiguousarray(cells), j)

    def search(
        self,
        kind: npt.NDArray[np.uint8],
        dirs: npt.NDArray[np.int64],
        start: int,
        goal: int,
        h: npt.NDArray[np.int64],
        *,
        max_expansions: int,
        max_arrival: int = int(INF_STEPS),
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]] | None:
        """The earliest-arrival path ``(nodes, steps)`` (action end points) from padded cell ``start`` at
        step 0 to ``goal``, arriving by ``max_arrival``, colliding with nobody reserved and then resting at
        the goal for good; None when there is none within the bound (or ``max_expansions`` ran out)."""
        status, nodes, steps, _ = core.sipp(
            kind, self.wp, dirs, start, goal, h, self.code, self.bits, self.rest_from, max_expansions, max_arrival
        )
        return (nodes, steps) if status == FOUND else None


def warm_up() -> None:
    """Compile (or load from numba's cache) the table's and the search's kernels: a robot dodging another on a
    free 3×3 grid (padded to 5×5)."""
    kind = np.full((5, 5), OUTSIDE, dtype=np.uint8)
    kind[1:4, 1:4] = FREE
    kind = kind.ravel()
    path = np.array([8, 7, 6], dtype=np.int64)  # the other robot: row 1, from column 3 to column 1
    table = SafeIntervalTable(kind.size, 5)
    table.occupy_all(path, np.zeros(1, dtype=np.int64), np.array([2], dtype=np.int64), np.zeros(1, dtype=np.int64))
    h = np.array([abs(c % 5 - 3) + abs(c // 5 - 2) for c in range(kind.size)], dtype=np.int64)
    table.search(kind, directions(4), 11, 13, h, max_expansions=100)
    table.vacate(0, path)
    table.occupy(0, path)
