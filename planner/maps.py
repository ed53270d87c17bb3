"""The grid map: occupancy, resolution, origin, optional heightmap, and what is derived from them.

Frames (see docs/conventions.md): cell ``(row r, col c)`` covers
``x ∈ [ox + c·res, ox + (c+1)·res)``, ``y ∈ [oy + r·res, oy + (r+1)·res)``; its centre is
``(ox + (c + 0.5)·res, oy + (r + 0.5)·res)``. Row index grows with +y.

Inflation (the configuration space of a disc robot) is exact for square cells: a cell is blocked for a robot
of clearance ``R`` (radius + safety margin) when its centre is closer than ``R`` to any occupied square or to
the map's border. The nearest point of a union of grid squares, seen from a cell centre or a cell corner,
always lies on the half-cell lattice, so one Euclidean distance transform
(``scipy.ndimage.distance_transform_edt``) on that lattice gives the exact distances.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage

__all__ = ["GridMap", "inflate_occupancy", "obstacle_distance", "slope_magnitude"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class GridMap:
    """An occupancy grid with optional terrain.

    Attributes:
        occupancy: ``(H, W)`` bool, True where the cell is an obstacle.
        resolution: metres per cell (> 0).
        origin: ``(2,)`` world (x, y) of the corner of cell (0, 0).
        heightmap: ``(H, W)`` float64 terrain height in metres per cell, or None for a flat floor.
    """

    occupancy: npt.NDArray[np.bool_]
    resolution: float = 1.0
    origin: npt.NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    heightmap: npt.NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupancy)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise ValueError(f"occupancy must have shape (H, W) with H, W >= 1, got {occ.shape}")
        if occ.dtype != np.bool_:
            raise ValueError(f"occupancy must be a bool array, got dtype {occ.dtype}")
        res = float(self.resolution)
        if not np.isfinite(res) or res <= 0:
            raise ValueError(f"resolution must be a positive finite number of metres per cell, got {res}")
        origin = np.asarray(self.origin, dtype=np.float64)
        if origin.shape != (2,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin must be a finite (x, y) pair, got {self.origin!r}")
        object.__setattr__(self, "occupancy", _readonly(occ))
        object.__setattr__(self, "resolution", res)
        object.__setattr__(self, "origin", _readonly(origin))
        if self.heightmap is not None:
            hm = np.asarray(self.heightmap, dtype=np.float64)
            if hm.shape != occ.shape:
                raise ValueError(f"heightmap must have the occupancy's shape {occ.shape}, got {hm.shape}")
            if not np.all(np.isfinite(hm)):
                raise ValueError("heightmap holds non-finite heights")
            object.__setattr__(self, "heightmap", _readonly(hm))

    # ------------------------------------------------------------------ geometry
    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)``: rows, columns."""
        return (int(self.occupancy.shape[0]), int(self.occupancy.shape[1]))

    @property
    def extent(self) -> npt.NDArray[np.float64]:
        """``(2, 2)`` world bounds ``[[xmin, ymin], [xmax, ymax]]``."""
        h, w = self.shape
        lo = self.origin
        return np.array([lo, lo + self.resolution * np.array([w, h])])

    def cell_center(self, cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """World (x, y) of cell centres; ``cells`` is ``(..., 2)`` integer (row, col)."""
        rc = np.asarray(cells, dtype=np.float64)
        x = self.origin[0] + (rc[..., 1] + 0.5) * self.resolution
        y = self.origin[1] + (rc[..., 0] + 0.5) * self.resolution
        return np.stack([x, y], axis=-1)

    def world_to_cell(self, xy: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """Integer (row, col) of the cell containing each world point ``(..., 2)`` (may lie outside)."""
        p = np.asarray(xy, dtype=np.float64)
        col = np.floor((p[..., 0] - self.origin[0]) / self.resolution)
        row = np.floor((p[..., 1] - self.origin[1]) / self.resolution)
        return np.stack([row, col], axis=-1).astype(np.int64)

    def contains(self, xy: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Whether world points ``(..., 2)`` lie inside the map's extent."""
        rc = self.world_to_cell(xy)
        h, w = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)

    def in_bounds(self, cells: npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """Whether integer (row, col) cells ``(..., 2)`` are inside the grid."""
        rc = np.asarray(cells)
        h, w = self.shape
        return (rc[..., 0] >= 0) & (rc[..., 0] < h) & (rc[..., 1] >= 0) & (rc[..., 1] < w)

    # ------------------------------------------------------------------ derived maps
    def slope(self) -> npt.NDArray[np.float64]:
        """``(H, W)`` terrain slope per cell, |∇z| (rise over run, dimensionless); zeros without terrain."""
        if self.heightmap is None:
            return np.zeros(self.shape)
        return slope_magnitude(self.heightmap, self.resolution)

    def inflated(self, clearance: float) -> npt.NDArray[np.bool_]:
        """``(H, W)`` bool: cells whose centre is closer than ``clearance`` (m) to an obstacle or the border."""
        return inflate_occupancy(self.occupancy, self.resolution, clearance)

    def inflated_at(self, cells: npt.ArrayLike, clearance: float | npt.ArrayLike) -> npt.NDArray[np.bool_]:
        """``(N,)`` bool: :meth:`inflated` at the given ``(N, 2)`` (row, col) cells only (``clearance``: one
        value, or one a cell), from :meth:`obstacle_distance_at`: checking a few starts and goals on a large map
        costs microseconds, not a whole-map distance transform."""
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        clear = np.broadcast_to(np.asarray(clearance, dtype=np.float64), (len(rc),))
        if not (np.isfinite(clear).all() and (clear >= 0).all()):
            raise ValueError(f"clearance must be a finite distance >= 0, got {clearance}")
        return self.occupancy[rc[:, 0], rc[:, 1]] | (self.obstacle_distance_at(rc, clear) < clear)

    def obstacle_distance_at(self, cells: npt.ArrayLike, horizon: float | npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(N,)`` :func:`obstacle_distance` (border a wall) at the given ``(N, 2)`` (row, col) cells, exact where
        it is below ``horizon`` (m; one value, or one a cell) and some value >= ``horizon`` elsewhere.

        Each cell looks at a window of about ``horizon`` around it, clipped to the map (the border is a wall, so
        nothing farther than it matters): the same exact distances as the whole map's. When the windows together
        would hold more cells than the map, one whole-map transform is cheaper and is used instead, so the cost
        stays below a whole-map transform whatever the horizons (a robot's radius and margin are its clients').
        """
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        horizons = np.broadcast_to(np.asarray(horizon, dtype=np.float64), (len(rc),))
        if not (np.isfinite(horizons).all() and (horizons >= 0).all()):
            raise ValueError(f"horizon must be a finite distance >= 0, got {horizon}")
        if not self.in_bounds(rc).all():
            raise ValueError("cells outside the map")
        h, w = self.shape
        r, c = rc[:, 0], rc[:, 1]
        border = np.min([r + 0.5, c + 0.5, h - r - 0.5, w - c - 0.5], axis=0) * self.resolution
        k = np.ceil(np.minimum(horizons, border) / self.resolution).astype(np.int64) + 1
        r0, r1 = np.maximum(r - k, 0), np.minimum(r + k + 1, h)
        c0, c1 = np.maximum(c - k, 0), np.minimum(c + k + 1, w)
        if int(((r1 - r0) * (c1 - c0)).sum()) > h * w:
            return obstacle_distance(self.occupancy, self.resolution)[r, c]
        out = np.full(len(rc), np.inf)
        for i in range(len(rc)):
            # a window that reaches the map's edge gets the outside's wall there, as the whole-map transform does
            pads = ((int(r0[i] == 0), int(r1[i] == h)), (int(c0[i] == 0), int(c1[i] == w)))
            window = np.pad(self.occupancy[r0[i] : r1[i], c0[i] : c1[i]], pads, constant_values=True)
            dist = obstacle_distance(window, self.resolution, border_is_wall=False)
            out[i] = dist[r[i] - r0[i] + pads[0][0], c[i] - c0[i] + pads[1][0]]
        return out

    def with_occupancy(self, occupancy: npt.ArrayLike) -> GridMap:
        """A copy with another occupancy of the same shape (terrain kept)."""
        return GridMap(np.asarray(occupancy, dtype=bool), self.resolution, self.origin, self.heightmap)

    def with_cells(self, cells: npt.ArrayLike, occupied: bool | npt.ArrayLike) -> GridMap:
        """A copy with the given (row, col) cells set to ``occupied``."""
        rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
        if rc.size and not np.all(self.in_bounds(rc)):
            bad = rc[~self.in_bounds(rc)][0]
            raise ValueError(f"cell {tuple(int(v) for v in bad)} is outside the {self.shape} grid")
        occ = np.array(self.occupancy, copy=True)
        occ[rc[:, 0], rc[:, 1]] = occupied
        return self.with_occupancy(occ)


def slope_magnitude(heightmap: npt.ArrayLike, resolution: float) -> npt.NDArray[np.float64]:
    """``(H, W)`` |∇z| of a heightmap by central differences (one-sided at the border)."""
    z = np.asarray(heightmap, dtype=np.float64)
    if z.shape[0] < 2 and z.shape[1] < 2:
        return np.zeros_like(z)
    grads = []
    for axis in (0, 1):
        grads.append(np.gradient(z, resolution, axis=axis) if z.shape[axis] >= 2 else np.zeros_like(z))
    return np.hypot(grads[0], grads[1])


def _half_lattice_obstacles(occ_padded: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
    """``(2h+1, 2w+1)`` bool: lattice points (multiples of half a cell) lying in a closed occupied square."""
    h, w = occ_padded.shape
    lattice = np.zeros((2 * h + 1, 2 * w + 1), dtype=bool)
    lattice[1::2, 1::2] = occ_padded
    return np.asarray(ndimage.binary_dilation(lattice, structure=np.ones((3, 3), dtype=bool)), dtype=bool)


def obstacle_distance(
    occupancy: npt.ArrayLike, resolution: float, *, border_is_wall: bool = True
) -> npt.NDArray[np.float64]:
    """``(H, W)`` exact distance (m) from each cell centre to the nearest occupied square.

    With ``border_is_wall`` the outside of the map counts as occupied, so the distance is also bounded by
    the distance to the map's edge.
    """
    occ = np.asarray(occupancy, dtype=bool)
    padded = np.pad(occ, 1, constant_values=border_is_wall)
    lattice = _half_lattice_obstacles(padded)
    if not lattice.any():
        return np.full(occ.shape, np.inf)
    dist = np.asarray(ndimage.distance_transform_edt(~lattice, sampling=0.5 * resolution), dtype=np.float64)
    # Cell centres of the padded grid are the odd lattice points; drop the pad ring.
    return np.asarray(dist[1::2, 1::2][1:-1, 1:-1], dtype=np.float64)


def inflate_occupancy(
    occupancy: npt.ArrayLike,
    resolution: float,
    clearance: float,
    *,
    border_is_wall: bool = True,
    distance: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.bool_]:
    """``(H, W)`` bool: True where a disc of radius ``clearance`` centred on the cell centre would touch an
    occupied square (or leave the map, with ``border_is_wall``). Occupied cells are always blocked.

    ``distance``: the map's :func:`obstacle_distance` (with the same ``border_is_wall``) when the caller has it
    already: many clearances on one map then cost one distance transform, not one each."""
    occ = np.asarray(occupancy, dtype=bool)
    if clearance < 0 or not np.isfinite(clearance):
        raise ValueError(f"clearance must be a finite distance >= 0, got {clearance}")
    if distance is None:
        distance = obstacle_distance(occ, resolution, border_is_wall=border_is_wall)
    return occ | (distance < clearance)
