"""Exact continuous geometry of discs moving on straight segments, for the validator and input checks, and the
one definition of a polyline's length.

Deliberately independent of the planners' own collision machinery (inflated grids, sampled collision
regions): the validator must not share a bug with what it judges. Everything is vectorised numpy.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .maps import GridMap

__all__ = [
    "closest_approach",
    "point_box_distance",
    "polyline_arclength",
    "polyline_length",
    "segment_box_distance",
    "segment_clearance",
    "segment_lengths",
]

_MAX_CANDIDATES = 4_000_000  # cells gathered per chunk in segment_clearance


def segment_lengths(points: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``(M - 1,)`` lengths (m) of the segments of a polyline ``(M, 2)`` (empty for fewer than two points)."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return np.hypot(*np.diff(p, axis=0).T) if len(p) > 1 else np.zeros(0)


def polyline_arclength(points: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """``(M,)`` cumulative arc length (m) at each point of a polyline ``(M, 2)``, from 0."""
    return np.concatenate([[0.0], np.cumsum(segment_lengths(points))])


def polyline_length(points: npt.ArrayLike) -> float:
    """The length (m) of a polyline ``(M, 2)``."""
    return float(segment_lengths(points).sum())


def point_box_distance(
    p: npt.NDArray[np.float64], lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Distance from points ``(M, 2)`` to axis-aligned boxes ``[lo, hi]`` ``(M, 2)``; 0 inside."""
    d = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return np.hypot(d[:, 0], d[:, 1])


def _point_segment_distance(
    c: npt.NDArray[np.float64], p0: npt.NDArray[np.float64], v: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    vv = np.einsum("ij,ij->i", v, v)
    safe = np.where(vv > 0, vv, 1.0)
    u = np.clip(np.einsum("ij,ij->i", c - p0, v) / safe, 0.0, 1.0)
    u = np.where(vv > 0, u, 0.0)
    q = p0 + u[:, None] * v - c
    return np.hypot(q[:, 0], q[:, 1])


def _segment_hits_box(
    p0: npt.NDArray[np.float64],
    v: npt.NDArray[np.float64],
    lo: npt.NDArray[np.float64],
    hi: npt.NDArray[np.float64],
) -> npt.NDArray[np.bool_]:
    """Liang–Barsky: does the segment ``p0 + u·v, u ∈ [0, 1]`` meet the closed box?"""
    tmin = np.zeros(len(p0))
    tmax = np.ones(len(p0))
    ok = np.ones(len(p0), dtype=bool)
    for a in range(2):
        va = v[:, a]
        still = va == 0
        ok &= ~still | ((p0[:, a] >= lo[:, a]) & (p0[:, a] <= hi[:, a]))
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (lo[:, a] - p0[:, a]) / va
            t2 = (hi[:, a] - p0[:, a]) / va
        tmin = np.where(still, tmin, np.maximum(tmin, np.minimum(t1, t2)))
        tmax = np.where(still, tmax, np.minimum(tmax, np.maximum(t1, t2)))
    return ok & (tmin <= tmax)


def segment_box_distance(
    p0: npt.ArrayLike, p1: npt.ArrayLike, lo: npt.ArrayLike, hi: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """Exact distance between segments ``p0→p1`` and boxes ``[lo, hi]``, all ``(M, 2)``; 0 if they meet."""
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=np.float64).reshape(-1, 2)
    lo = np.asarray(lo, dtype=np.float64).reshape(-1, 2)
    hi = np.asarray(hi, dtype=np.float64).reshape(-1, 2)
    v = p1 - p0
    d = np.minimum(point_box_distance(p0, lo, hi), point_box_distance(p1, lo, hi))
    for cx, cy in ((lo[:, 0], lo[:, 1]), (lo[:, 0], hi[:, 1]), (hi[:, 0], lo[:, 1]), (hi[:, 0], hi[:, 1])):
        d = np.minimum(d, _point_segment_distance(np.stack([cx, cy], axis=1), p0, v))
    return np.where(_segment_hits_box(p0, v, lo, hi), 0.0, d)


def segment_clearance(
    grid: GridMap, p0: npt.ArrayLike, p1: npt.ArrayLike, *, search_radius: float
) -> npt.NDArray[np.float64]:
    """``(M,)`` distance from each segment ``p0→p1`` (``(M, 2)`` world points) to the nearest occupied
    square or to the map's border (0 when a point lies outside the map).

    Only squares within ``search_radius`` of the segment's bounding box are looked at, so a returned value
    ``>= search_radius`` means "at least search_radius".
    """
    p0 = np.asarray(p0, dtype=np.float64).reshape(-1, 2)
    p1 = np.asarray(p1, dtype=np.float64).reshape(-1, 2)
    (xmin, ymin), (xmax, ymax) = grid.extent
    border = np.inf * np.ones(len(p0))
    for p in (p0, p1):
        border = np.minimum(border, np.min([p[:, 0] - xmin, xmax - p[:, 0], p[:, 1] - ymin, ymax - p[:, 1]], axis=0))
    out = np.maximum(border, 0.0)
    if not grid.occupancy.any() or len(p0) == 0:
        return out
    h, w = grid.shape
    res = grid.resolution
    lo_xy = np.minimum(p0, p1) - search_radius
    hi_xy = np.maximum(p0, p1) + search_radius
    c0 = np.clip(np.floor((lo_xy[:, 0] - grid.origin[0]) / res), 0, w - 1).astype(np.int64)
    c1 = np.clip(np.floor((hi_xy[:, 0] - grid.origin[0]) / res), 0, w - 1).astype(np.int64)
    r0 = np.clip(np.floor((lo_xy[:, 1] - grid.origin[1]) / res), 0, h - 1).astype(np.int64)
    r1 = np.clip(np.floor((hi_xy[:, 1] - grid.origin[1]) / res), 0, h - 1).astype(np.int64)
    nr, nc = r1 - r0 + 1, c1 - c0 + 1
    counts = nr * nc
    start = 0
    while start < len(p0):
        # Chunk so that the gathered candidate cells stay bounded in memory.
        cum = np.cumsum(counts[start:])
        stop = start + max(1, int(np.searchsorted(cum, _MAX_CANDIDATES, side="right")))
        idx = np.arange(start, stop)
        seg = np.repeat(idx, counts[idx])
        first = np.repeat(np.cumsum(counts[idx]) - counts[idx], counts[idx])
        local = np.arange(len(seg)) - first
        rr = r0[seg] + local // nc[seg]
        cc = c0[seg] + local % nc[seg]
        hit = grid.occupancy[rr, cc]
        if hit.any():
            seg, rr, cc = seg[hit], rr[hit], cc[hit]
            lo = np.stack([grid.origin[0] + cc * res, grid.origin[1] + rr * res], axis=1)
            d = segment_box_distance(p0[seg], p1[seg], lo, lo + res)
            np.minimum.at(out, seg, d)
        start = stop
    return out


def closest_approach(
    d0: npt.NDArray[np.float64], d1: npt.NDArray[np.float64]
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """For relative positions moving linearly from ``d0`` to ``d1`` (``(M, 2)``) over an interval, the
    minimum distance ``(M,)`` and the interval fraction ``u ∈ [0, 1]`` where it occurs."""
    e = d1 - d0
    ee = np.einsum("ij,ij->i", e, e)
    u = np.where(ee > 0, np.clip(-np.einsum("ij,ij->i", d0, e) / np.where(ee > 0, ee, 1.0), 0.0, 1.0), 0.0)
    q = d0 + u[:, None] * e
    return np.hypot(q[:, 0], q[:, 1]), u
