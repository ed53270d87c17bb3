"""Safe interval path planning (SIPP) in MAPF mode against other robots' reserved paths.

An explicit, incremental reservation table (:class:`SafeIntervalTable`) and the search over (cell, safe
interval) states (Phillips & Likhachev, ICRA 2011; as MAPF-LNS2 replans neighbourhoods, Li et al., AAAI 2022),
compiled in :mod:`planner._sipp_core` (see its docstring for the table's layout and the goal-holding rule).
``lns`` uses it as its replanner in MAPF mode; it finds the same earliest arrival as the space-time A*.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from . import _sipp_core as core
from ._spacetime_core import FOUND, INF_STEPS
from .grid import FREE, OUTSIDE, directions

__all__ = ["Group", "SafeIntervalTable", "warm_up"]

_WORD = 64


@dataclass
class Group:
    """Robots to replan one after the other (an LNS neighbourhood), for :meth:`SafeIntervalTable.replan_group`.

    Inputs, per robot ``order[a]``: cell codes ``kinds[a]``, heuristic ``hs[a]``, start and goal cell, arrival
    alone ``lbs[a]``, its current path's cell at every step ``old_cells[old_off[a] : old_off[a + 1]]``; with
    ``soc`` the new arrivals must sum to at most ``budget``. Outputs: ``done`` robots replanned, robot
    ``order[a]``'s action path ``nodes[node_off[a] : node_off[a + 1]]`` (``steps`` alike) and its cell at
    every step ``cells[cell_off[a] : cell_off[a + 1]]``; ``reused[a]``: it keeps its old path (no action path is
    returned), which is still free and arrives as early as a search would."""

    order: npt.NDArray[np.int64]
    kinds: npt.NDArray[np.uint8]
    hs: npt.NDArray[np.int64]
    dirs: npt.NDArray[np.int64]
    starts: npt.NDArray[np.int64]
    goals: npt.NDArray[np.int64]
    lbs: npt.NDArray[np.int64]
    old_cells: npt.NDArray[np.int64]
    old_off: npt.NDArray[np.int64]
    soc: bool
    budget: int
    done: int = 0
    nodes: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    steps: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    node_off: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    cells: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    cell_off: npt.NDArray[np.int64] = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    reused: npt.NDArray[np.uint8] = field(default_factory=lambda: np.zeros(0, dtype=np.uint8))

    @property
    def complete(self) -> bool:
        """Every robot of the group was replanned."""
        return self.done == self.order.size

    def arrivals(self) -> npt.NDArray[np.int64]:
        """The new arrival step of each replanned robot."""
        return np.diff(self.cell_off[: self.done + 1]) - 1

    def moves(self) -> npt.NDArray[np.int64]:
        """The number of moves (cells travelled) of each replanned robot's new path (``reused``: its old one)."""
        cells = self.cells[: self.cell_off[self.done]]
        moved = np.concatenate([[0], np.cumsum(np.diff(cells) != 0)])
        return moved[self.cell_off[1 : self.done + 1] - 1] - moved[self.cell_off[: self.done]]

    def collides_with(self, other: Group) -> bool:
        """Whether one of this group's new paths collides with one of ``other``'s (vertex or swap, goals
        held for good)."""
        return bool(core.groups_collide(self.cells, self.cell_off[: self.done + 1], other.cells,
                                        other.cell_off[: other.done + 1]))  # fmt: skip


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

    def _fit(self, steps: int, *, exact: bool = False) -> None:
        """Cover at least ``steps`` steps: twice the words at least (amortised growth), or with ``exact`` just
        enough words."""
        if steps <= self.horizon:
            return
        words = -(-steps // _WORD) if exact else max(2 * self.bits.shape[1], -(-steps // _WORD))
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

    def copy(self) -> SafeIntervalTable:
        """An independent table with the same reservations (a replica for a parallel LNS worker)."""
        other = SafeIntervalTable.__new__(SafeIntervalTable)
        other.n_cells, other.wp = self.n_cells, self.wp
        other.code, other.bits = self.code.copy(), self.bits.copy()
        other.rest_from, other.rest_robot = self.rest_from.copy(), self.rest_robot.copy()
        return other

    def reserve_horizon(self, steps: int) -> None:
        """Make the dense table cover ``steps`` steps, rounded up to 64 (:meth:`replan_group` searches no
        arrival beyond it)."""
        self._fit(int(steps), exact=True)

    def occupy_group(self, group: Group) -> None:
        """Reserve a group's new paths (those :meth:`replan_group` found)."""
        core.occupy_group(self.code, self.bits, self.rest_from, self.rest_robot, group.cells, group.cell_off,
                          group.order[: group.done], self.wp)  # fmt: skip

    def vacate_old(self, group: Group) -> None:
        """Remove a group's old paths."""
        core.vacate_group(self.code, self.bits, self.rest_from, self.rest_robot, group.old_cells, group.old_off,
                          group.order)  # fmt: skip

    def replan_group(self, group: Group, *, max_expansions: int, restore: bool = False) -> Group:
        """Replan ``group`` (its old paths reserved here) as :func:`planner._sipp_core.replan_group` does:
        afterwards its first ``group.done`` robots hold their new paths here and the rest none, or, with
        ``restore``, the table is as before. Releases the GIL: tables that are copies of each other replan
        disjoint groups in parallel threads."""
        g = group
        g.done, g.nodes, g.steps, g.node_off, g.cells, g.cell_off, g.reused = core.replan_group(
            g.kinds, g.hs, self.wp, g.dirs, self.code, self.bits, self.rest_from, self.rest_robot, g.order,
            g.starts, g.goals, g.lbs, g.old_cells, g.old_off, g.soc, g.budget, max_expansions, restore,
        )  # fmt: skip
        return g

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
    # the same robot replanned as a group in a copy: dodging a robot that comes the other way along row 2
    other = np.array([13, 12, 11], dtype=np.int64)
    group = Group(
        order=np.zeros(1, dtype=np.int64), kinds=kind[None, :], hs=h[None, :], dirs=directions(4),
        starts=np.array([11], dtype=np.int64), goals=np.array([13], dtype=np.int64), lbs=np.array([2]),
        old_cells=path, old_off=np.array([0, 3], dtype=np.int64), soc=True, budget=10,
    )  # fmt: skip
    copy = table.copy()
    copy.replan_group(group, max_expansions=100, restore=True)  # the table as before: the old path reserved
    copy.vacate_old(group)
    copy.occupy_group(group)  # the new one instead
    group.collides_with(group)
    core.groups_collide(other, np.array([0, 3], dtype=np.int64), path, np.array([0, 3], dtype=np.int64))
