"""Pure geometry of the 3D scene: meshes, segment arrays, colours and ray picking (no viser here).

Everything is a function of planner objects (a :class:`~planner.maps.GridMap`, world polylines) returning numpy
arrays or trimesh meshes, so the scene's content is testable without a browser. Frames per docs/conventions.md:
x, y on the ground, +Z up; cell (r, c) covers x ∈ [ox + c·res, ox + (c+1)·res), y ∈ [oy + r·res, oy + (r+1)·res).

Terrain is a triangle mesh over the cell *corners* (heights averaged from the adjacent cells), so it covers the
whole map; :func:`ground_height` interpolates the same corner lattice bilinearly, which keeps robots, paths and
markers on the drawn surface.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import trimesh

from planner import GridMap
from planner.geometry import polyline_arclength

from .options import ColourBy

__all__ = [
    "PALETTE",
    "Pick",
    "corner_heights",
    "cut_polyline",
    "cylinder_mesh",
    "ground_height",
    "interval_segments",
    "obstacle_blocks",
    "obstacle_instances",
    "path_segments",
    "pick_cell",
    "robot_colors",
    "straight_runs",
    "terrain_mesh",
    "unit_box",
]

#: Distinct robot colours (RGB 0..255): the Tableau-10 set with its red replaced by teal, because red marks the
#: stretches of paths in collision regions, and the teal moved to the end (next to the blue it was hard to tell
#: apart in the lit scene); more robots get evenly spread hues outside the red band.
PALETTE = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [148, 103, 189],
        [140, 86, 75],
        [227, 119, 194],
        [188, 189, 34],
        [23, 190, 207],
        [127, 127, 127],
        [0, 128, 128],
    ],
    dtype=np.uint8,
)

# Height and slope colour ramps: (stop in [0, 1], RGB).
_HEIGHT_RAMP = ((0.0, (70, 130, 80)), (0.45, (150, 170, 90)), (0.75, (160, 125, 85)), (1.0, (240, 240, 235)))
_SLOPE_RAMP = ((0.0, (90, 160, 90)), (0.5, (235, 210, 90)), (1.0, (200, 60, 50)))


RED_BAND = 0.07  # hues this close to red (0) are kept for collision regions


def robot_colors(n: int) -> npt.NDArray[np.uint8]:
    """``(n, 3)`` uint8 colours: the palette, then evenly spread hues (golden-ratio steps) beyond it."""
    if n <= len(PALETTE):
        return PALETTE[:n].copy()
    extra = n - len(PALETTE)
    # golden-ratio steps over hues 0.07..0.93 (red, the collision-region colour, lies at 0 = 1)
    hue = RED_BAND + ((np.arange(extra) * 0.618033988749895) % 1.0) * (1.0 - 2 * RED_BAND)
    return np.vstack([PALETTE, _hsv_to_rgb(hue, 0.75, 0.9)])


def _hsv_to_rgb(h: npt.NDArray[np.float64], s: float, v: float) -> npt.NDArray[np.uint8]:
    i = np.floor(h * 6).astype(int) % 6
    f = h * 6 - np.floor(h * 6)
    p, q, t = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    table = np.stack(
        [
            np.stack([np.full_like(f, v), t, np.full_like(f, p)], -1),
            np.stack([q, np.full_like(f, v), np.full_like(f, p)], -1),
            np.stack([np.full_like(f, p), np.full_like(f, v), t], -1),
            np.stack([np.full_like(f, p), q, np.full_like(f, v)], -1),
            np.stack([t, np.full_like(f, p), np.full_like(f, v)], -1),
            np.stack([np.full_like(f, v), np.full_like(f, p), q], -1),
        ]
    )
    rgb = table[i, np.arange(len(h))]
    return np.round(rgb * 255).astype(np.uint8)


def _ramp(values: npt.NDArray[np.float64], stops: Sequence[tuple[float, tuple[int, int, int]]]) -> np.ndarray:
    """``(..., 3)`` uint8 colours of values in [0, 1] on a piecewise linear ramp."""
    xs = np.array([s for s, _ in stops])
    cols = np.array([c for _, c in stops], dtype=np.float64)
    v = np.clip(values, 0.0, 1.0)
    return np.stack([np.interp(v, xs, cols[:, k]) for k in range(3)], -1).round().astype(np.uint8)


# ---------------------------------------------------------------------------------------------- terrain
def corner_heights(grid: GridMap) -> npt.NDArray[np.float64]:
    """``(H+1, W+1)`` terrain height at the cell corners (mean of the up to 4 adjacent cells); zeros when flat.

    Corner (i, j) lies at world (ox + j·res, oy + i·res).
    """
    h, w = grid.shape
    if grid.heightmap is None:
        return np.zeros((h + 1, w + 1))
    z = np.pad(np.asarray(grid.heightmap, dtype=np.float64), 1, mode="edge")
    return 0.25 * (z[:-1, :-1] + z[1:, :-1] + z[:-1, 1:] + z[1:, 1:])


def ground_height(grid: GridMap, xy: npt.ArrayLike, corners: npt.NDArray[np.float64] | None = None) -> np.ndarray:
    """``(...,)`` height (m) of the drawn ground under world points ``(..., 2)`` (bilinear on the corners).

    Pass ``corners`` (from :func:`corner_heights`) when calling repeatedly on one map.
    """
    p = np.asarray(xy, dtype=np.float64)
    if grid.heightmap is None:
        return np.zeros(p.shape[:-1])
    zc = corner_heights(grid) if corners is None else corners
    h, w = grid.shape
    u = np.clip((p[..., 0] - grid.origin[0]) / grid.resolution, 0.0, w)
    v = np.clip((p[..., 1] - grid.origin[1]) / grid.resolution, 0.0, h)
    j = np.minimum(np.floor(u).astype(np.int64), w - 1)
    i = np.minimum(np.floor(v).astype(np.int64), h - 1)
    fu, fv = u - j, v - i
    return (
        zc[i, j] * (1 - fu) * (1 - fv)
        + zc[i, j + 1] * fu * (1 - fv)
        + zc[i + 1, j] * (1 - fu) * fv
        + zc[i + 1, j + 1] * fu * fv
    )


def terrain_mesh(grid: GridMap, colour_by: ColourBy | str = ColourBy.HEIGHT) -> trimesh.Trimesh:
    """The ground as one triangle mesh over the cell corners, vertex-coloured by height or slope.

    A flat map gives a flat grey floor of the map's extent (two triangles). ``colour_by``: a
    :class:`~app.viz.options.ColourBy` or its value (``"height"``, ``"slope"``).
    """
    try:
        colour_by = ColourBy(colour_by)
    except ValueError:
        raise ValueError(f"colour_by must be one of {[c.value for c in ColourBy]}, got {colour_by!r}") from None
    h, w = grid.shape
    if grid.heightmap is None:  # one quad is enough for a flat floor
        (x0, y0), (x1, y1) = grid.extent
        verts = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        rgba = np.tile(np.array([222, 224, 228, 255], dtype=np.uint8), (4, 1))
        return trimesh.Trimesh(verts, np.array([[0, 1, 2], [0, 2, 3]]), vertex_colors=rgba, process=False)
    zc = corner_heights(grid)
    jj, ii = np.meshgrid(np.arange(w + 1), np.arange(h + 1))
    verts = np.column_stack(
        [grid.origin[0] + jj.ravel() * grid.resolution, grid.origin[1] + ii.ravel() * grid.resolution, zc.ravel()]
    )
    idx = np.arange((h + 1) * (w + 1)).reshape(h + 1, w + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])  # counter-clockwise: +Z up
    if colour_by is ColourBy.HEIGHT:
        span = float(np.ptp(zc))
        colors = _ramp((zc.ravel() - zc.min()) / span if span > 0 else np.zeros(zc.size), _HEIGHT_RAMP)
    else:
        slope = np.pad(grid.slope(), 1, mode="edge")
        sc = 0.25 * (slope[:-1, :-1] + slope[1:, :-1] + slope[:-1, 1:] + slope[1:, 1:])
        top = float(np.percentile(sc, 98)) or 1.0
        colors = _ramp(sc.ravel() / top, _SLOPE_RAMP)
    rgba = np.column_stack([colors, np.full(len(colors), 255, dtype=np.uint8)])
    return trimesh.Trimesh(vertices=verts, faces=faces, vertex_colors=rgba, process=False)


# ---------------------------------------------------------------------------------------------- instances
def unit_box() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Vertices ``(8, 3)`` and faces ``(12, 3)`` of the unit cube centred at the origin."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)


def cylinder_mesh(sections: int = 24) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """A cylinder of radius 1 and height 1 standing on z = 0: vertices ``(V, 3)``, faces ``(F, 3)``.

    Scaled per instance by (r, r, height) it draws a disc robot of its real radius.
    """
    cyl = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=sections)
    verts = np.asarray(cyl.vertices, dtype=np.float64) + np.array([0.0, 0.0, 0.5])
    return verts, np.asarray(cyl.faces, dtype=np.int64)


def obstacle_instances(
    grid: GridMap, cells: npt.ArrayLike, height: float, corners: npt.NDArray[np.float64] | None = None
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Unit-box instances for occupied cells ``(K, 2)`` (row, col): positions ``(K, 3)`` (box centres, standing
    on the ground) and per-axis scales ``(K, 3)`` = (res, res, height)."""
    rc = np.asarray(cells, dtype=np.int64).reshape(-1, 2)
    xy = grid.cell_center(rc)
    z = ground_height(grid, xy, corners) + 0.5 * height
    pos = np.column_stack([xy, z]) if len(rc) else np.zeros((0, 3))
    scales = np.tile(np.array([grid.resolution, grid.resolution, height]), (len(rc), 1))
    return pos, scales


def obstacle_blocks(
    grid: GridMap, occupied: npt.ArrayLike, height: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Box instances for the occupied cells of a flat map (``occupied`` ``(H, W)`` bool), adjacent cells merged
    into rectangles: each row's runs of cells, a run stacked on the same run of the row below. Positions and
    scales as :func:`obstacle_instances`. warehouse-100's 480 shelf cells are 25 boxes (software WebGL draws
    every box's faces, the hidden ones between neighbours too)."""
    occ = np.asarray(occupied, dtype=bool)
    open_runs: dict[tuple[int, int], int] = {}  # (c0, c1) -> first row of the rectangle growing upwards
    rects: list[tuple[int, int, int, int]] = []  # (r0, c0, r1, c1), end-exclusive
    for r in range(occ.shape[0] + 1):
        runs = set() if r == occ.shape[0] else set(_row_runs(occ[r]))
        for run in [k for k in open_runs if k not in runs]:
            rects.append((open_runs.pop(run), run[0], r, run[1]))
        for run in runs:
            open_runs.setdefault(run, r)
    if not rects:
        return np.zeros((0, 3)), np.zeros((0, 3))
    b = np.array(sorted(rects), dtype=np.float64)
    res = grid.resolution
    ox, oy = grid.origin
    x = ox + 0.5 * (b[:, 1] + b[:, 3]) * res
    y = oy + 0.5 * (b[:, 0] + b[:, 2]) * res
    pos = np.column_stack([x, y, np.full(len(b), 0.5 * height)])
    scales = np.column_stack([(b[:, 3] - b[:, 1]) * res, (b[:, 2] - b[:, 0]) * res, np.full(len(b), height)])
    return pos, scales


def _row_runs(row: npt.NDArray[np.bool_]) -> list[tuple[int, int]]:
    """``[(c0, c1), ...]`` the runs of True in a row (end-exclusive)."""
    edges = np.diff(np.r_[0, row.astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


# ---------------------------------------------------------------------------------------------- polylines
def _densify(points: npt.NDArray[np.float64], step: float) -> npt.NDArray[np.float64]:
    """The polyline with extra vertices so that no piece is longer than ``step`` (to drape over terrain)."""
    if len(points) < 2:
        return points
    seg = np.diff(points, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) / step).astype(int))
    parts = [points[i] + seg[i] * (np.arange(n[i])[:, None] / n[i]) for i in range(len(seg))]
    return np.vstack([*parts, points[-1:]])


def straight_runs(points: npt.ArrayLike, tol: float = 1e-9) -> npt.NDArray[np.float64]:
    """``(K, 2)`` the corners of a polyline ``(M, 2)``: the same line without repeated points (a robot waiting)
    and without the points inside a straight run (a turn back is a corner)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) < 2:
        return p.copy()
    p = p[np.r_[True, np.any(np.abs(np.diff(p, axis=0)) > tol, axis=1)]]
    if len(p) < 3:
        return p
    a, b = np.diff(p[:-1], axis=0), np.diff(p[1:], axis=0)
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dot = np.sum(a * b, axis=1)
    scale = np.hypot(a[:, 0], a[:, 1]) * np.hypot(b[:, 0], b[:, 1])
    corner = (np.abs(cross) > tol * scale) | (dot <= 0)
    return p[np.r_[True, corner, True]]


def path_segments(
    points: npt.ArrayLike, grid: GridMap, lift: float, corners: npt.NDArray[np.float64] | None = None
) -> npt.NDArray[np.float64]:
    """``(S, 2, 3)`` line segments of a world polyline ``(M, 2)``, ``lift`` metres above the ground.

    On terrain the polyline is subdivided to half-cell pieces so that the line follows the surface; on a flat
    map it is drawn as its straight runs (:func:`straight_runs`: a plan's cell-by-cell points and waits are
    thousands of segments in a 100-robot fleet, which software WebGL draws at a fraction of the frame rate).
    Empty for fewer than two distinct points.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    p = straight_runs(p) if grid.heightmap is None else p
    if len(p) < 2:
        return np.zeros((0, 2, 3))
    if grid.heightmap is not None:
        p = _densify(p, 0.5 * grid.resolution)
    xyz = np.column_stack([p, ground_height(grid, p, corners) + lift])
    return np.stack([xyz[:-1], xyz[1:]], axis=1)


def cut_polyline(points: npt.ArrayLike, s0: float, s1: float) -> npt.NDArray[np.float64]:
    """``(k, 2)`` the part of a polyline ``(M, 2)`` between arc lengths ``s0 <= s1`` (clamped to the line)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(p) == 0:
        return np.zeros((0, 2))
    s = polyline_arclength(p)
    a, b = float(np.clip(s0, 0.0, s[-1])), float(np.clip(s1, 0.0, s[-1]))
    if b < a:
        a, b = b, a

    def at(x: float) -> npt.NDArray[np.float64]:
        return np.array([np.interp(x, s, p[:, 0]), np.interp(x, s, p[:, 1])])

    inner = p[(s > a) & (s < b)]
    return np.vstack([at(a)[None], inner, at(b)[None]])


def interval_segments(
    points: npt.ArrayLike,
    intervals: Sequence[Sequence[float]],
    grid: GridMap,
    lift: float,
    corners: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """``(S, 2, 3)`` segments of the parts of a polyline inside arc-length intervals ``[[s0, s1], ...]`` (m):
    the stretches of a robot's path that lie in some collision region of the coordination diagram."""
    pieces = [path_segments(cut_polyline(points, s0, s1), grid, lift, corners) for s0, s1 in intervals]
    pieces = [q for q in pieces if len(q)]
    return np.concatenate(pieces) if pieces else np.zeros((0, 2, 3))


# ---------------------------------------------------------------------------------------------- picking
@dataclass(frozen=True)
class Pick:
    """Where a click ray meets the scene: the (row, col) ``cell``, whether it hit an obstacle box
    (``on_obstacle``) rather than the ground, and the world ``point`` ``(3,)`` of the hit."""

    cell: tuple[int, int]
    on_obstacle: bool
    point: npt.NDArray[np.float64]


def pick_cell(
    grid: GridMap,
    ray_origin: npt.ArrayLike,
    ray_direction: npt.ArrayLike,
    occupied: npt.NDArray[np.bool_],
    obstacle_height: float,
    corners: npt.NDArray[np.float64] | None = None,
) -> Pick | None:
    """The first cell a click ray hits: an obstacle box (``occupied`` ``(H, W)``, boxes ``obstacle_height`` tall
    on the ground) or the ground itself; None when the ray misses the map.

    The ray is marched in quarter-cell steps through the slab between the lowest ground and the highest box
    top, and the first crossing is refined by bisection, so side faces, tops and terrain are all hit exactly
    enough to name the right cell.
    """
    o = np.asarray(ray_origin, dtype=np.float64)
    d = np.asarray(ray_direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    zc = corner_heights(grid) if corners is None else corners
    z_lo, z_hi = float(zc.min()) - 1e-6, float(zc.max()) + obstacle_height + 1e-6
    if abs(d[2]) < 1e-12:
        if not z_lo <= o[2] <= z_hi:
            return None
        (x0, y0), (x1, y1) = grid.extent
        s_a, s_b = 0.0, float(np.hypot(x1 - x0, y1 - y0) + np.linalg.norm(o[:2] - grid.origin))
    else:
        s_a, s_b = sorted(((z_hi - o[2]) / d[2], (z_lo - o[2]) / d[2]))
        s_a = max(s_a, 0.0)
    if s_b <= s_a:
        return None

    def below(s: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.bool_], npt.NDArray[np.int64]]:
        pts = o + s[:, None] * d
        rc = grid.world_to_cell(pts[:, :2])
        inside = grid.in_bounds(rc)
        rcc = np.clip(rc, 0, np.array(grid.shape) - 1)
        top = ground_height(grid, pts[:, :2], zc) + np.where(occupied[rcc[:, 0], rcc[:, 1]], obstacle_height, 0.0)
        return inside & (pts[:, 2] <= top), rcc

    n = int(min(20_000, max(2, np.ceil((s_b - s_a) / (0.25 * grid.resolution)) + 1)))
    s = np.linspace(s_a, s_b, n)
    hit, _ = below(s)
    k = np.flatnonzero(hit)
    if k.size == 0:
        return None
    hi = float(s[k[0]])
    lo = float(s[k[0] - 1]) if k[0] > 0 else hi
    for _ in range(30):  # bisect the crossing between the last sample above and the first below
        mid = 0.5 * (lo + hi)
        if below(np.array([mid]))[0][0]:
            hi = mid
        else:
            lo = mid
    point = o + hi * d
    _, rc = below(np.array([hi]))
    cell = (int(rc[0, 0]), int(rc[0, 1]))
    return Pick(cell, bool(occupied[cell]), point)
