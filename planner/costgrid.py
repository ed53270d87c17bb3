"""The per-robot traversal graph that D* Lite searches: the inflated grid and the f_pp edge costs.

One :class:`CostGrid` per robot clearance (radius + safety margin). It owns a mutable copy of the raw
occupancy so that a sensed or user-added obstacle is applied with :meth:`CostGrid.set_cells`, which
re-inflates only the window the change can reach and reports the cells whose status changed (what D* Lite
must repair). :meth:`CostGrid.to_csgraph` exports exactly the same graph for a scipy baseline.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import numpy.typing as npt
from scipy import sparse

from . import _dstar_core as core
from .grid import (
    BLOCKED,
    DIRECTIONS,
    FREE,
    NO_HEADING,
    OUTSIDE,
    directions,
    padded_cell,
    padded_index,
    padded_shape,
)
from .maps import GridMap, inflate_occupancy
from .scenario import Scenario, Weights

__all__ = ["CostGrid", "slope_priced"]


def slope_priced(scenario: Scenario) -> bool:
    """Whether f_pp's slope term changes any edge cost: α2 > 0 on a map with slopes (the space-time and
    configuration searches then price terrain, see docs/conventions.md)."""
    return bool(scenario.weights.alpha[1] > 0 and np.any(scenario.grid.slope() > 0))


def free_path_bound(
    shape: tuple[int, int], resolution: float, max_slope: float, alpha: tuple[float, float, float]
) -> float:
    """More than any obstacle-free path can cost on a map of ``shape``: a path of least cost visits each
    (cell, heading) state at most once, and no free move costs more than a diagonal at the steepest slope
    with a U-turn."""
    a1, a2, a3 = alpha
    move = math.sqrt(2.0) * resolution
    return 2.0 * 9 * shape[0] * shape[1] * (a1 * move + a2 * move * max_slope + 4.0 * a3) + 1.0


class CostGrid:
    """Inflated occupancy, slope and weights of one robot, in the padded layout of :mod:`planner.grid`.

    Attributes:
        height, width: the map's rows and columns.
        padded_height, padded_width: the padded grid's (a one-cell ring around the map).
        kind: ``(padded_height · padded_width,)`` uint8 cell codes (:data:`~planner.grid.FREE`, ...).
        slope: ``(padded_height · padded_width,)`` terrain slope |∇z| per padded cell (0 on the ring).
        dirs: the direction indices of the grid's connectivity.
        rho: ρ of the moves into, out of or across blocked cells: the weights' ρ, raised where the map is so
            large that a free path could cost as much (:func:`free_path_bound`), so that a cost ≥ ρ always
            means an obstacle is crossed.

    Args:
        grid: the map (occupancy is copied; the GridMap itself is never modified).
        clearance: robot radius + safety margin (m); cells whose centre is closer than this to an occupied
            square or to the border are blocked (cost ρ).
        weights: ρ and α of f_pp.
        connectivity: 8 (default) or 4.
        obstacle_dist: the map's :func:`~planner.maps.obstacle_distance`, when the caller has it already (the
            inflation is then a threshold, without a distance transform of its own: many clearances, one map).
    """

    def __init__(
        self,
        grid: GridMap,
        clearance: float,
        weights: Weights | None = None,
        *,
        connectivity: int = 8,
        obstacle_dist: npt.NDArray[np.float64] | None = None,
    ) -> None:
        self.dirs = directions(connectivity)
        w = weights or Weights()
        self.grid = grid
        self.clearance = float(clearance)
        self.resolution = grid.resolution
        a1, a2, a3 = (float(a) for a in w.alpha)
        self.alpha = (a1, a2, a3)
        self.connectivity = connectivity
        self.height, self.width = grid.shape
        self.padded_height, self.padded_width = padded_shape(grid.shape)
        self._occ_padded = np.pad(np.array(grid.occupancy, dtype=bool), 1, constant_values=True)
        kind = np.full((self.padded_height, self.padded_width), OUTSIDE, dtype=np.uint8)
        blocked = inflate_occupancy(grid.occupancy, grid.resolution, self.clearance, distance=obstacle_dist)
        kind[1:-1, 1:-1] = np.where(blocked, BLOCKED, FREE)
        self.kind = kind.ravel()
        self._footprint, self._reach = _footprint(self.clearance, self.resolution)
        slope = np.zeros((self.padded_height, self.padded_width))
        slope[1:-1, 1:-1] = grid.slope()
        self.slope = slope.ravel()
        self.rho = max(w.rho, free_path_bound(grid.shape, self.resolution, float(slope.max()), self.alpha))

    @classmethod
    def of_scenario(
        cls, scenario: Scenario, clearance: float, *, obstacle_dist: npt.NDArray[np.float64] | None = None
    ) -> CostGrid:
        """The grid of a robot of ``clearance`` (m, see :meth:`Scenario.clearance`) on the scenario's map, with
        its weights and connectivity (``obstacle_dist``: see the class)."""
        return cls(
            scenario.grid, clearance, scenario.weights, connectivity=scenario.connectivity, obstacle_dist=obstacle_dist
        )

    # ------------------------------------------------------------------ indexing
    def index(self, cells: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Padded flat index of (row, col) cells ``(..., 2)``."""
        rc = np.asarray(cells, dtype=np.int64)
        return padded_index(rc[..., 0], rc[..., 1], self.padded_width)

    def cell(self, index: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """(row, col) ``(..., 2)`` of padded flat indices."""
        return np.stack(padded_cell(np.asarray(index, dtype=np.int64), self.padded_width), axis=-1)

    def contains(self, cell: tuple[int, int]) -> bool:
        """Whether (row, col) is a cell of the map."""
        return 0 <= cell[0] < self.height and 0 <= cell[1] < self.width

    @property
    def blocked(self) -> npt.NDArray[np.bool_]:
        """``(H, W)`` bool view: the inflated obstacles."""
        return self.kind.reshape(self.padded_height, self.padded_width)[1:-1, 1:-1] != FREE

    @property
    def occupancy(self) -> npt.NDArray[np.bool_]:
        """``(H, W)`` the current raw occupancy (after :meth:`set_cells`)."""
        return self._occ_padded[1:-1, 1:-1]

    @property
    def weights_tuple(self) -> tuple[float, float, float, float]:
        return (self.rho, *self.alpha)

    # ------------------------------------------------------------------ costs
    def edge_cost(self, cell: tuple[int, int], d: int, heading: int | None = None) -> float:
        """f_pp of one move (Python-level, for tests and diagnostics)."""
        h = NO_HEADING if heading is None else int(heading)
        return float(
            core.edge_cost(
                self.kind, self.slope, self.padded_width, int(self.index(cell)), int(d), h, self.resolution, self.rho,
                *self.alpha,
            )
        )  # fmt: skip

    def path_cost(self, cells: npt.ArrayLike, heading: int | None = None) -> float:
        """f_pp of a cell path ``(K, 2)`` (row, col), consecutive repeats (waits) dropped: the sum of
        :meth:`edge_cost` over its moves, each entered with the previous move's heading (``heading`` for the
        first). What D* Lite minimises; tests and diagnostics compare planners' paths by it."""
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if len(rc) > 1:
            rc = rc[np.concatenate([[True], np.any(rc[1:] != rc[:-1], axis=1)])]
        lookup = {(int(dr), int(dc)): d for d, (dr, dc) in enumerate(DIRECTIONS)}
        total, h = 0.0, heading
        for a, b in itertools.pairwise(rc):
            step = (int(b[0] - a[0]), int(b[1] - a[1]))
            if step not in lookup:
                raise ValueError(f"cells {tuple(a)} and {tuple(b)} are not neighbours")
            d = lookup[step]
            total += self.edge_cost((int(a[0]), int(a[1])), d, h)
            h = d
        return total

    def to_csgraph(self, *, headings: bool = False) -> sparse.csr_matrix:
        """The search graph as a sparse matrix over states (``index · nh + heading``; nh = 9 with headings)."""
        nh = 9 if headings else 1
        src, dst, cost = core.collect_edges(
            self.kind, self.slope, self.padded_width, nh, self.dirs, self.resolution, self.rho, *self.alpha
        )
        n = self.kind.size * nh
        return sparse.csr_matrix((cost, (src, dst)), shape=(n, n))

    # ------------------------------------------------------------------ changes
    def set_cells(self, cells: npt.ArrayLike, occupied: bool | npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Set raw cells ``(K, 2)`` occupied or free and re-inflate around them.

        Returns the padded indices of cells whose blocked status changed (empty when nothing did).
        """
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if rc.size == 0:
            return np.zeros(0, dtype=np.int64)
        inside = (rc[:, 0] >= 0) & (rc[:, 0] < self.height) & (rc[:, 1] >= 0) & (rc[:, 1] < self.width)
        if not inside.all():
            bad = rc[~inside][0]
            raise ValueError(f"cell {tuple(int(v) for v in bad)} is outside the {self.height}x{self.width} grid")
        vals = np.broadcast_to(np.asarray(occupied, dtype=bool), (len(rc),))
        self._occ_padded[rc[:, 0] + 1, rc[:, 1] + 1] = vals
        # Only cells within the clearance of a changed cell can change status: re-inflate that window with the
        # exact footprint (the same answer as the EDT of __init__, cheaper for a small window).
        k = self._reach
        lo = np.maximum(rc.min(axis=0) + 1 - k, 1)
        hi = np.minimum(rc.max(axis=0) + 1 + k, [self.padded_height - 2, self.padded_width - 2])
        return core.reinflate(
            self._occ_padded.ravel(), self.kind, self.padded_height, self.padded_width, int(lo[0]), int(hi[0]),
            int(lo[1]), int(hi[1]), *self._footprint,
        )  # fmt: skip


def _footprint(clearance: float, resolution: float) -> tuple[tuple[np.ndarray, np.ndarray], int]:
    """Offsets (drow, dcol) whose square is closer than ``clearance`` to the cell centre (always (0, 0)),
    nearest first, and how many rows/cols away a change can alter a cell's status."""
    k = math.ceil(clearance / resolution) + 1
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    gap = np.hypot(np.maximum(np.abs(dr) - 0.5, 0.0), np.maximum(np.abs(dc) - 0.5, 0.0)) * resolution
    inside = (gap < clearance) | ((dr == 0) & (dc == 0))
    order = np.argsort(gap[inside], kind="stable")
    fdr = dr[inside][order].astype(np.int64)
    fdc = dc[inside][order].astype(np.int64)
    return (fdr, fdc), k
