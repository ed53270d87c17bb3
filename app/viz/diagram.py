"""The coordination-diagram view (Guo & Parker 2002, §III; O'Donnell & Lozano-Pérez's coordination space).

Each robot's fixed path is cut into K_i steps; a point (k_1..k_N) of the N-dimensional lattice says how far
each robot has got. A pairwise collision region is the set of (k_i, k_j) where robots i and j would collide;
a schedule is a monotone lattice path from 0 to (K_1..K_N) avoiding every region, row t of it at time t·Δt.

This module reads the coordination planner's ``result.diagnostics["coordination"]``, a
:class:`planner.coordination.CoordinationDiagnostics` (or its JSON form), and turns it into pictures:
a 2D image of one pair's diagram with the schedule curve and the current point, and, for three robots, region
prisms and a curve for a 3D view. Pure numpy/Pillow: no viser.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from planner.coordination import CoordinationDiagnostics, DiagnosticsFormatError

__all__ = [
    "Diagram",
    "DiagramFormatError",
    "PairImage",
    "Region",
    "pair_image",
    "region_prism_mesh",
    "schedule_points_3d",
]

FREE_RGB = (250, 250, 248)
REGION_RGB = (205, 72, 58)
CURVE_RGB = (30, 90, 200)
AXIS_RGB = (60, 60, 60)
MARKER_RGB = (255, 200, 0)


class DiagramFormatError(ValueError):
    """The diagnostics do not follow the coordination-diagram format; the message says which part."""


@dataclass(frozen=True, eq=False)
class Region:
    """One pairwise collision region: robots ``i`` < ``j`` (indices into the diagram's robots), lattice
    offset ``lo`` = (k_i0, k_j0) and ``mask`` ``(A, B)`` bool over (k_i0 + a, k_j0 + b)."""

    i: int
    j: int
    lo: tuple[int, int]
    mask: npt.NDArray[np.bool_]


@dataclass(frozen=True, eq=False)
class Diagram:
    """A parsed coordination diagram.

    Attributes:
        robot_ids: the robots, in diagram axis order.
        dt: Δt, seconds per schedule row.
        steps: ``(N,)`` K_i, the last lattice index of each axis.
        step_length: ``(N,)`` metres of path per step.
        regions: the pairwise collision regions.
        schedule: ``(T + 1, N)`` int64 lattice points; ``(0, N)`` when no schedule was found.
        conflict_intervals: robot id → arc-length intervals (m) of its path inside some region.
        paths: robot id → ``(M, 2)`` world polyline the steps are measured along.
        selected: the candidate whose schedule was chosen (None if none).
    """

    robot_ids: tuple[str, ...]
    dt: float
    steps: npt.NDArray[np.int64]
    step_length: npt.NDArray[np.float64]
    regions: tuple[Region, ...]
    schedule: npt.NDArray[np.int64]
    conflict_intervals: Mapping[str, tuple[tuple[float, float], ...]]
    paths: Mapping[str, npt.NDArray[np.float64]]
    selected: str | None

    @property
    def n(self) -> int:
        return len(self.robot_ids)

    @classmethod
    def from_diagnostics(cls, diag: CoordinationDiagnostics | Mapping[str, Any]) -> Diagram:
        """The diagram of ``diagnostics["coordination"]`` (typed, or its JSON form, which is checked); raises
        :class:`DiagramFormatError` naming the bad part."""
        try:
            d = diag if isinstance(diag, CoordinationDiagnostics) else CoordinationDiagnostics.from_json(diag)
            index = {rid: k for k, rid in enumerate(d.robots)}
            regions = tuple(
                Region(index[a], index[b], r.lo, r.mask) for k, r in enumerate(d.regions) for a, b in [r.robots]
            )
        except DiagnosticsFormatError as exc:
            raise DiagramFormatError(str(exc)) from None
        except KeyError as exc:
            bad = next(k for k, r in enumerate(d.regions) if not set(r.robots) <= set(index))
            raise DiagramFormatError(f"regions[{bad}] is malformed (unknown robot {exc})") from None
        return cls(
            d.robots,
            d.dt,
            np.array([d.steps[rid] for rid in d.robots], dtype=np.int64),
            np.array([d.step_length[rid] for rid in d.robots], dtype=np.float64),
            regions,
            d.schedule,
            d.conflict_intervals,
            d.paths,
            d.selected,
        )

    # ------------------------------------------------------------------ queries
    def point_at(self, t: float) -> npt.NDArray[np.float64]:
        """``(N,)`` lattice point of the schedule at plan time ``t`` (s), linear between rows; the end point
        after the last row. Zeros when there is no schedule."""
        if len(self.schedule) == 0:
            return np.zeros(self.n)
        f = float(np.clip(t / self.dt, 0.0, len(self.schedule) - 1))
        a = int(np.floor(f))
        b = min(a + 1, len(self.schedule) - 1)
        return self.schedule[a] + (f - a) * (self.schedule[b] - self.schedule[a])

    def pair_mask(self, i: int, j: int) -> npt.NDArray[np.bool_]:
        """``(K_i + 1, K_j + 1)`` bool: the union of the regions of robots i and j, rows over k_i."""
        out = np.zeros((self.steps[i] + 1, self.steps[j] + 1), dtype=bool)
        for r in self.regions:
            if {r.i, r.j} != {i, j}:
                continue
            m, lo = (r.mask, r.lo) if r.i == i else (r.mask.T, (r.lo[1], r.lo[0]))
            a0, b0 = lo
            a1, b1 = min(a0 + m.shape[0], out.shape[0]), min(b0 + m.shape[1], out.shape[1])
            out[a0:a1, b0:b1] |= m[: a1 - a0, : b1 - b0]
        return out

    def pairs(self) -> list[tuple[int, int]]:
        """All robot pairs (i < j), those with collision regions first."""
        with_regions = sorted({(min(r.i, r.j), max(r.i, r.j)) for r in self.regions})
        rest = [(i, j) for i in range(self.n) for j in range(i + 1, self.n) if (i, j) not in with_regions]
        return with_regions + rest


# ---------------------------------------------------------------------------------------------- 2D image
@dataclass(frozen=True, eq=False)
class PairImage:
    """A rendered pair diagram: ``image`` ``(H, W, 3)`` uint8 and the lattice → pixel map of its plot area."""

    image: npt.NDArray[np.uint8]
    i: int
    j: int
    origin: tuple[float, float]  # pixel (x, y) of lattice point (-0.5, -0.5), the plot's lower-left corner
    cell: tuple[float, float]  # pixels per lattice step along k_i (x) and k_j (up)

    def pixel(self, ki: npt.ArrayLike, kj: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(..., 2)`` pixel (x, y) of lattice coordinates (k_i, k_j)."""
        x = self.origin[0] + (np.asarray(ki, dtype=np.float64) + 0.5) * self.cell[0]
        y = self.origin[1] - (np.asarray(kj, dtype=np.float64) + 0.5) * self.cell[1]
        return np.stack([x, y], axis=-1)

    def with_marker(self, point: Sequence[float]) -> npt.NDArray[np.uint8]:
        """A copy of the image with the current lattice point (k_i, k_j) marked."""
        img = Image.fromarray(self.image)
        x, y = self.pixel(point[0], point[1])
        r = 5
        ImageDraw.Draw(img).ellipse((x - r, y - r, x + r, y + r), fill=MARKER_RGB, outline=(0, 0, 0), width=2)
        return np.asarray(img)


def pair_image(diagram: Diagram, i: int, j: int, *, size: int = 300) -> PairImage:
    """The 2D coordination diagram of robots i and j: k_i to the right, k_j up, collision regions filled,
    the chosen schedule's projection as a curve from (0, 0) to (K_i, K_j)."""
    if not (0 <= i < diagram.n and 0 <= j < diagram.n and i != j):
        raise ValueError(f"need two different robot indices below {diagram.n}, got {i} and {j}")
    left, bottom, top, right = 30, 26, 8, 10
    plot = size - max(left + right, top + bottom)
    mask = diagram.pair_mask(i, j).T[::-1]  # image rows: k_j from the top down; columns: k_i
    if max(mask.shape) > plot:  # shrinking: a pixel shows a region if any lattice point under it collides
        hit = np.asarray(Image.fromarray(mask.astype(np.float32)).resize((plot, plot), Image.Resampling.BOX)) > 0
    else:
        hit = np.asarray(Image.fromarray(mask.astype(np.uint8)).resize((plot, plot), Image.Resampling.NEAREST)) > 0
    tile = Image.fromarray(np.where(hit[:, :, None], np.uint8(REGION_RGB), np.uint8(FREE_RGB)).astype(np.uint8))
    img = Image.new("RGB", (left + plot + right, top + plot + bottom), (255, 255, 255))
    img.paste(tile, (left, top))
    out = PairImage(
        np.zeros((1, 1, 3), np.uint8),
        i,
        j,
        (float(left), float(top + plot)),
        (plot / (diagram.steps[i] + 1), plot / (diagram.steps[j] + 1)),
    )
    draw = ImageDraw.Draw(img)
    draw.rectangle((left - 1, top - 1, left + plot, top + plot), outline=AXIS_RGB)
    if len(diagram.schedule):
        pts = out.pixel(diagram.schedule[:, i], diagram.schedule[:, j])
        draw.line([tuple(p) for p in pts.tolist()], fill=CURVE_RGB, width=2)
        for p in (pts[0], pts[-1]):
            draw.ellipse((p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3), fill=CURVE_RGB)
    font = ImageFont.load_default(size=13)
    ids = diagram.robot_ids
    draw.text((left, top + plot + 5), f"{ids[i]}: steps 0..{diagram.steps[i]} ->", fill=AXIS_RGB, font=font)
    label = Image.new("RGB", (plot, 18), (255, 255, 255))
    ImageDraw.Draw(label).text((0, 1), f"{ids[j]}: steps 0..{diagram.steps[j]} ->", fill=AXIS_RGB, font=font)
    img.paste(label.rotate(90, expand=True), (left - 22, top))
    return PairImage(np.asarray(img), i, j, out.origin, out.cell)


# ---------------------------------------------------------------------------------------------- 3D view
_QUAD = np.array([[0, 1, 2], [0, 2, 3]])


def _side_quads(mask: npt.NDArray[np.bool_], axis: int, step: int) -> npt.NDArray[np.float64]:
    """``(Q, 2, 2)`` ends (e0, e1), in (a, b) lattice units, of the cell edges where a collision cell of
    ``mask`` meets a free cell (or the mask's border) in direction ``step`` (±1) along ``axis``, ordered so
    that the extruded quad e0, e1, e1 + c, e0 + c faces outwards (its normal is e1 − e0 turned clockwise)."""
    pad = np.pad(mask, 1)
    inner = pad[1:-1, 1:-1]
    shifted = np.roll(pad, -step, axis=axis)[1:-1, 1:-1]
    a, b = np.nonzero(inner & ~shifted)
    if axis == 0:
        x = a + (step > 0)
        e0, e1 = np.stack([x, b], 1), np.stack([x, b + 1], 1)
    else:
        y = b + (step > 0)
        e0, e1 = np.stack([a, y], 1), np.stack([a + 1, y], 1)
    if (axis == 0) == (step < 0):
        e0, e1 = e1, e0
    return np.stack([e0, e1], 1).astype(np.float64)


def region_prism_mesh(
    diagram: Diagram, region: int, axes: tuple[int, int, int], side: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """The closed surface of one pairwise region in the 3D diagram of robots ``axes`` (a cube of edge
    ``side`` m): the region's cells extruded along the third robot's whole axis. Only boundary faces (no
    faces between neighbouring cells, so translucency shows no inner stripes), outward normals.

    Lattice point k occupies [k, k + 1) · side / (K + 1) along its axis. Returns vertices ``(V, 3)`` and
    faces ``(F, 3)`` (empty when a robot of the region is not among ``axes``).
    """
    r = diagram.regions[region]
    if r.i not in axes or r.j not in axes:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    k = np.array([diagram.steps[a] for a in axes], dtype=np.float64)
    unit = side / (k + 1)
    ai, aj = axes.index(r.i), axes.index(r.j)
    ak = 3 - ai - aj
    height = k[ak] + 1
    quads = []  # (Q, 4, 3) in (a, b, c) lattice coordinates, counter-clockwise from outside
    for axis, step in ((0, 1), (0, -1), (1, 1), (1, -1)):
        e = _side_quads(r.mask, axis, step)
        lo, hi = np.zeros((len(e), 1)), np.full((len(e), 1), height)
        quads.append(np.stack([np.hstack([e[:, 0], lo]), np.hstack([e[:, 1], lo]),
                               np.hstack([e[:, 1], hi]), np.hstack([e[:, 0], hi])], 1))  # fmt: skip
    a, b = np.nonzero(r.mask)
    cells = [np.stack([a, b], 1), np.stack([a + 1, b], 1), np.stack([a + 1, b + 1], 1), np.stack([a, b + 1], 1)]
    top = np.stack([np.hstack([c, np.full((len(a), 1), height)]) for c in cells], 1)
    bottom = np.stack([np.hstack([c, np.zeros((len(a), 1))]) for c in cells[::-1]], 1)
    q = np.concatenate([*quads, top, bottom]).astype(np.float64)
    q[..., 0] += r.lo[0]
    q[..., 1] += r.lo[1]
    verts = np.zeros(q.shape)
    for src, dst in ((0, ai), (1, aj), (2, ak)):
        verts[..., dst] = q[..., src] * unit[dst]
    faces = (np.arange(len(q))[:, None, None] * 4 + _QUAD[None]).reshape(-1, 3)
    if np.linalg.det(np.eye(3)[[ai, aj, ak]]) < 0:  # an odd axis permutation mirrors: keep normals outward
        faces = faces[:, ::-1]
    return verts.reshape(-1, 3), faces.astype(np.int64)


def schedule_points_3d(
    diagram: Diagram, axes: tuple[int, int, int], side: float, point: npt.ArrayLike | None = None
) -> npt.NDArray[np.float64]:
    """``(T + 1, 3)`` the schedule curve in the 3D view's frame (or the one lattice ``point`` ``(N,)`` as
    ``(1, 3)``): lattice coordinate k maps to (k + 0.5)·side / (K + 1)."""
    k = np.array([diagram.steps[a] for a in axes], dtype=np.float64)
    src = diagram.schedule if point is None else np.asarray(point, dtype=np.float64).reshape(1, -1)
    if len(src) == 0:
        return np.zeros((0, 3))
    return (src[:, list(axes)] + 0.5) * (side / (k + 1))
