"""Robot states at time t on a plan, and splicing: where each robot is at t (and, between two cell centres,
the centre it is heading for), a trajectory cut and re-joined at t, what the robots sense, and the geometry
and input checks the repair builds on."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from ..errors import InputError
from ..events import EventError
from ..maps import GridMap
from ..result import Trajectory
from ..scenario import Scenario

_EPS_T = 1e-9


# ---------------------------------------------------------------------------------------------- sensing
def sense(
    grid: GridMap, hidden: Iterable[tuple[int, int]], positions: npt.ArrayLike, sensor_range: float
) -> list[tuple[tuple[int, int], int]]:
    """Hidden cells within ``sensor_range`` (m, from the disc centre to the nearest point of the cell's
    square) of any robot at ``positions`` ``(N, 2)``: ``(cell, index of the nearest robot)`` per cell."""
    left = list(hidden)
    if not left:
        return []
    pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
    centres = grid.cell_center(np.array(left, dtype=np.int64))
    half = 0.5 * grid.resolution
    gap = np.maximum(np.abs(pos[:, None, :] - centres[None, :, :]) - half, 0.0)  # (N, K, 2)
    dist = np.hypot(gap[..., 0], gap[..., 1])
    seen = np.flatnonzero(dist.min(axis=0) <= sensor_range)
    return [(left[k], int(dist[:, k].argmin())) for k in seen.tolist()]


# ---------------------------------------------------------------------------------------------- splicing
def splice(old: Trajectory, t: float, new: Trajectory | None, *, hold_from: float | None = None) -> Trajectory:
    """The old trajectory up to ``t`` and then ``new`` (whose time 0 is ``t``; None: rest at the position at
    t). ``hold_from`` < t: the robot stood still from then to t (an added robot: from 0)."""
    s = old.samples
    cut = t if hold_from is None else hold_from
    head = s[s[:, 0] < cut - _EPS_T]
    p_cut = old.position_at(cut)
    rows = [head, [[cut, *p_cut]]]
    if cut < t - _EPS_T:
        rows.append([[t, *p_cut]])
    if new is not None and len(new.samples) > 1:
        tail = np.array(new.samples[1:], copy=True)
        tail[:, 0] += t
        rows.append(tail)
    samples = np.vstack([np.asarray(r, dtype=np.float64).reshape(-1, 3) for r in rows])
    return Trajectory(old.robot_id, old.radius, old.speed, samples)


def _shift(traj: Trajectory, t: float) -> Trajectory:
    """The part of ``traj`` from t on, with t as time 0."""
    s = traj.samples
    tail = s[s[:, 0] > t + _EPS_T].copy()
    tail[:, 0] -= t
    head = np.array([[0.0, *traj.position_at(t)]])
    return Trajectory(traj.robot_id, traj.radius, traj.speed, np.vstack([head, tail]))


# ---------------------------------------------------------------------------------------------- states
@dataclass(frozen=True)
class _State:
    position: tuple[float, float]
    entry: tuple[int, int] | None  # the cell centre it is heading for (None: free to go anywhere)


def _is_centre(grid: GridMap, p: npt.NDArray[np.float64]) -> bool:
    c = grid.cell_center(grid.world_to_cell(p))
    return bool(np.all(np.abs(c - p) <= 1e-9 * max(1.0, grid.resolution)))


def _state_at(grid: GridMap, traj: Trajectory, t: float) -> _State:
    """Position at t and, between cell centres, the next centre of the trajectory after t."""
    p = traj.position_at(t)
    pos = (float(p[0]), float(p[1]))
    if _is_centre(grid, p):
        return _State(pos, None)
    s = traj.samples
    for k in np.flatnonzero(s[:, 0] > t + _EPS_T).tolist():
        q = s[k, 1:]
        if np.hypot(*(q - p)) > 1e-9 and _is_centre(grid, q):
            rc = grid.world_to_cell(q)
            return _State(pos, (int(rc[0]), int(rc[1])))
    return _State(pos, None)


def _segment_square_distance(
    a: npt.NDArray[np.float64], b: npt.NDArray[np.float64], lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """``(S, P)`` exact distance from each segment ``a → b`` ``(S, 2)`` to each axis-aligned square
    ``[lo, hi]`` ``(P, 2)``: 0 when they meet, else the least of the end points' distances to the square and
    the corners' distances to the segment (a segment and a convex polygon apart)."""
    a = a[:, None, :]
    b = b[:, None, :]
    lo_, hi_ = lo[None], hi[None]

    def to_box(p: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        g = np.maximum(np.maximum(lo_ - p, p - hi_), 0.0)
        return np.hypot(g[..., 0], g[..., 1])

    best = np.minimum(to_box(a), to_box(b))
    ab = b - a
    ll = np.maximum((ab * ab).sum(-1), 1e-300)
    for cx, cy in (
        (lo_[..., 0], lo_[..., 1]),
        (lo_[..., 0], hi_[..., 1]),
        (hi_[..., 0], lo_[..., 1]),
        (hi_[..., 0], hi_[..., 1]),
    ):
        c = np.stack(np.broadcast_arrays(cx, cy), -1)
        u = np.clip(((c - a) * ab).sum(-1) / ll, 0.0, 1.0)
        d = c - a - u[..., None] * ab
        best = np.minimum(best, np.hypot(d[..., 0], d[..., 1]))
    # Liang–Barsky: does the segment cross the square?
    t0 = np.zeros(best.shape)
    t1 = np.ones(best.shape)
    for k in range(2):
        dk = np.broadcast_to(ab[..., k], best.shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = (lo_[..., k] - a[..., k]) / dk
            tb = (hi_[..., k] - a[..., k]) / dk
        flat = np.abs(dk) < 1e-300
        inside = (a[..., k] >= lo_[..., k]) & (a[..., k] <= hi_[..., k])
        t0 = np.where(flat, np.where(inside, t0, 2.0), np.maximum(t0, np.minimum(ta, tb)))
        t1 = np.where(flat, np.where(inside, t1, -1.0), np.minimum(t1, np.maximum(ta, tb)))
    return np.where(t0 <= t1, 0.0, best)


def _check_time(t: Any) -> None:
    if isinstance(t, bool) or not isinstance(t, int | float) or not (math.isfinite(t) and t >= 0):
        raise InputError(f"must be a finite time >= 0 (s), got {t!r}", field="t")


def _centre(grid: GridMap, xy: tuple[float, float], where: str, robot: str) -> tuple[float, float]:
    p = np.asarray(xy, dtype=np.float64)
    if not grid.contains(p):
        raise EventError(f"{tuple(xy)} is outside the map", field=where, robot=robot)
    c = grid.cell_center(grid.world_to_cell(p))
    return (float(c[0]), float(c[1]))


def _unchecked(s: Scenario, **changes: Any) -> Scenario:
    """``s`` with ``changes``, without :meth:`Scenario.check` (the caller has checked what can fail, or the
    scenario is a record, e.g. starts that a cell blocked long after the robots left)."""
    out = object.__new__(Scenario)
    for f in Scenario.__dataclass_fields__:
        object.__setattr__(out, f, changes.get(f, getattr(s, f)))
    if "grid" in changes:
        object.__setattr__(out, "map_spec", None)
    return out


def _note(parked: Sequence[str]) -> str | None:
    if not parked:
        return None
    return f"robot(s) {', '.join(parked)} cannot reach their goals on the known map and wait where they are"
