"""D* Lite path planning on the 8-connected grid (Koenig & Likhachev, AAAI 2002), with f_pp edge costs.

Two levels of API, like ``skimage.graph``:

* :class:`DStarLite` for repeated queries on one map and goal: :meth:`~DStarLite.plan` the first time,
  then :meth:`~DStarLite.move_to` as the robot advances and :meth:`~DStarLite.update_cells` when the map
  changes; the next :meth:`~DStarLite.plan` repairs the previous search instead of starting over.
* :func:`plan_path` for one query.

f_pp = ρ + α1·d + α2·s + α3·t (Guo & Parker 2002): d the move length (m), s = d·(σ_u + σ_v)/2 the slope
integrated along the move (σ = |∇z| per cell), t the heading change in units of 45°, ρ added when the move
touches an inflated obstacle or cuts a blocked corner. A path costing ρ or more is "no collision-free path"
and raises :class:`~planner.errors.NoPathError`; it is never returned. With α3 > 0 the search state carries
the heading so the turning cost is exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from . import _dstar_core as core
from .costgrid import CostGrid
from .errors import NoPathError
from .geometry import polyline_length
from .grid import NO_HEADING
from .maps import GridMap
from .scenario import Weights

__all__ = ["DStarLite", "GridPath", "plan_path"]


@dataclass(frozen=True, eq=False)
class GridPath:
    """A planned path.

    Attributes:
        cells: ``(K, 2)`` int64 (row, col) from the start cell to the goal cell.
        points: ``(M, 2)`` world polyline (m): the exact start, the cell centres, the exact goal.
        length: metric length of ``points`` (m).
        cost: f_pp summed over the cell moves.
        expansions: states expanded by the search that produced it.
    """

    cells: npt.NDArray[np.int64]
    points: npt.NDArray[np.float64]
    length: float
    cost: float
    expansions: int = 0

    @property
    def n_turns(self) -> int:
        """Number of heading changes along the cell path."""
        if len(self.cells) < 3:
            return 0
        steps = np.diff(self.cells, axis=0)
        return int(np.count_nonzero(np.any(steps[1:] != steps[:-1], axis=1)))


class DStarLite:
    """Incremental D* Lite for one robot: one goal, a moving start, a changing map.

    Args:
        costs: the robot's :class:`CostGrid` (owned and updated by this object from now on).
        start: (row, col) start cell.
        goal: (row, col) goal cell.
        heading: the robot's initial heading (direction index 0..7) when turns cost; None = no turn cost
            for the first move.
    """

    def __init__(
        self, costs: CostGrid, start: tuple[int, int], goal: tuple[int, int], *, heading: int | None = None
    ) -> None:
        self.costs = costs
        for name, c in (("start", start), ("goal", goal)):
            if not costs.contains(c):
                raise ValueError(f"{name} cell {tuple(c)} is outside the {costs.height}x{costs.width} grid")
        self.nh = 9 if costs.alpha[2] > 0 else 1
        n = costs.kind.size * self.nh
        self._g = np.empty(n)
        self._rhs = np.empty(n)
        self._pos = np.empty(n, dtype=np.int64)
        self._heap_k1 = np.empty(n)
        self._heap_k2 = np.empty(n)
        self._heap_states = np.empty(n, dtype=np.int64)
        self._heap_size = np.zeros(1, dtype=np.int64)
        self.goal = (int(goal[0]), int(goal[1]))
        self._goal_i = int(costs.index(self.goal))
        self._start_state = self._state(start, heading)
        self._last_cell = self._start_state // self.nh
        self._km = 0.0
        self._initialised = False
        self.expansions_total = 0

    # ------------------------------------------------------------------ state
    def _state(self, cell: tuple[int, int], heading: int | None) -> int:
        i = int(self.costs.index(cell))
        if self.nh == 1:
            return i
        h = NO_HEADING if heading is None else int(heading)
        if not 0 <= h <= NO_HEADING:
            raise ValueError(f"heading must be a direction index 0..7 or None, got {heading}")
        return i * self.nh + h

    @property
    def start(self) -> tuple[int, int]:
        rc = self.costs.cell(self._start_state // self.nh)
        return (int(rc[0]), int(rc[1]))

    def _args(self) -> tuple:
        c = self.costs
        return (c.kind, c.slope, c.padded_width, self.nh, c.dirs, c.resolution, c.rho, *c.alpha, c.connectivity == 8)

    def _search(self) -> tuple:
        return (self._g, self._rhs, self._pos, self._heap_k1, self._heap_k2, self._heap_states, self._heap_size)

    def _sync_start(self) -> None:
        """Apply the key modifier for a start that moved since the last repair (k_m += h(s_last, s_start))."""
        cell = self._start_state // self.nh
        if cell != self._last_cell:
            c = self.costs
            self._km += core.heuristic(
                self._last_cell, cell, c.padded_width, c.resolution, c.alpha[0], c.connectivity == 8
            )
            self._last_cell = cell

    # ------------------------------------------------------------------ API
    def reset(self) -> None:
        """Forget the previous search (the next plan starts from scratch)."""
        self._initialised = False

    def move_to(self, cell: tuple[int, int], heading: int | None = None) -> None:
        """The robot is now at ``cell`` (with ``heading``, when turns cost)."""
        if not self.costs.contains(cell):
            raise ValueError(f"cell {tuple(cell)} is outside the {self.costs.height}x{self.costs.width} grid")
        self._start_state = self._state(cell, heading)

    def update_cells(self, cells: npt.ArrayLike, occupied: bool | npt.ArrayLike) -> int:
        """Raw cells ``(K, 2)`` became occupied (or free). Re-inflates locally and queues the repair.

        Returns the number of cells whose inflated status changed.
        """
        changed = self.costs.set_cells(cells, occupied)
        if changed.size and self._initialised:
            self._sync_start()
            kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, eight = self._args()
            core.repair(
                changed, self._start_state, self._goal_i, self._km, kind, slope, wp, nh, dirs, res, rho,
                a1, a2, a3, eight, *self._search(),
            )  # fmt: skip
        return int(changed.size)

    def plan(self, *, max_expansions: int = 0) -> GridPath:
        """The cheapest path from the current start to the goal, repairing the previous search.

        Raises:
            NoPathError: every path costs at least ρ (crosses an inflated obstacle).
            TimeoutError: ``max_expansions`` (> 0) ran out.
        """
        kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, eight = self._args()
        if not self._initialised:
            self._km = 0.0
            self._last_cell = self._start_state // nh
            core.init_search(self._goal_i, self._last_cell, nh, dirs, wp, res, a1, eight, *self._search())
            self._initialised = True
        else:
            self._sync_start()
        n = core.compute_shortest_path(
            self._start_state, self._goal_i, self._km, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3,
            eight, *self._search(), int(max_expansions),
        )  # fmt: skip
        if n < 0:
            raise TimeoutError(f"D* Lite expanded {max_expansions} states without finishing")
        self.expansions_total += n
        cells_i, cost = core.extract_path(
            self._start_state, self._goal_i, kind, slope, wp, nh, dirs, res, rho, a1, a2, a3, self._g
        )
        if len(cells_i) == 0 or not cost < rho:
            raise NoPathError(
                f"no collision-free path from cell {self.start} to cell {self.goal} "
                f"(every path crosses an inflated obstacle; cost >= rho = {rho:g})"
            )
        cells = self.costs.cell(cells_i)
        points = self.costs.grid.cell_center(cells)
        return GridPath(cells, points, polyline_length(points), float(cost), int(n))

    def cost_to_goal(self) -> float:
        """g of the current start after the last plan (ρ or more: blocked)."""
        return float(min(self._g[self._start_state], self._rhs[self._start_state]))


def plan_path(
    grid: GridMap,
    start: tuple[int, int],
    goal: tuple[int, int],
    *,
    clearance: float,
    weights: Weights | None = None,
    connectivity: int = 8,
    heading: int | None = None,
) -> GridPath:
    """One-shot D* Lite query between two cells of ``grid`` for a robot of the given clearance (m)."""
    costs = CostGrid(grid, clearance, weights, connectivity=connectivity)
    return DStarLite(costs, start, goal, heading=heading).plan()


def with_endpoints(path: GridPath, start_xy: npt.ArrayLike, goal_xy: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``(M, 2)`` world polyline: the exact start, the path's cell centres, the exact goal (no repeats).

    A start (goal) that lies on the first (last) move between two centres, e.g. a robot stopped mid-move,
    joins that move directly instead of doubling back to its own cell's centre: the shortened segment is part
    of the move, so it is exactly as clear of obstacles.
    """
    start, goal = np.asarray(start_xy, float), np.asarray(goal_xy, float)
    centres = path.points
    if len(centres) >= 2 and _on_segment(start, centres[0], centres[1]):
        centres = centres[1:]
    if len(centres) >= 2 and _on_segment(goal, centres[-1], centres[-2]):
        centres = centres[:-1]
    pts = np.vstack([start[None], centres, goal[None]])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)
    return pts[keep]


def _on_segment(p: npt.NDArray[np.float64], a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> bool:
    """Whether ``p`` lies on the segment a→b (strictly past a, up to b)."""
    ab, ap = b - a, p - a
    ll = float(ab @ ab)
    t = float(ap @ ab) / ll if ll > 0 else 0.0
    cross = abs(float(ab[0] * ap[1] - ab[1] * ap[0]))
    return 0.0 < t <= 1.0 and cross <= 1e-9 * ll
