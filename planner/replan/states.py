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

from .. import _trajectory_core as core
from ..errors import InputError
from ..events import EventError
from ..limits import MAX_TIME_S
from ..maps import GridMap
from ..result import PlanResult, Status, Trajectory, compute_metrics
from ..scenario import Robot, Scenario, Weights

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


def suffix(traj: Trajectory, t: float) -> Trajectory:
    """The part of ``traj`` from ``t`` on, with ``t`` as time 0 (what :func:`splice` joins on at t)."""
    samples = traj.samples
    tail = samples[samples[:, 0] > t + _EPS_T].copy()
    tail[:, 0] -= t
    head = np.array([[0.0, *traj.position_at(t)]])
    return Trajectory(traj.robot_id, traj.radius, traj.speed, np.vstack([head, tail]))


def plan_suffix(plan: PlanResult, t: float, weights: Weights, planning_time_s: float) -> PlanResult:
    """A solved plan from ``t`` on (every trajectory's :func:`suffix`), its metrics measured on that part with
    ``weights``; the diagnostics are the plan's."""
    trajs = tuple(suffix(tr, t) for tr in plan.trajectories)
    metrics = compute_metrics(trajs, weights, planning_time_s)
    return PlanResult(Status.SOLVED, plan.method, None, trajs, metrics, plan.diagnostics)


# ---------------------------------------------------------------------------------------------- states
@dataclass(frozen=True, eq=False)
class _States:
    """The robots' states at t, arrays in the order of the repair scenario's robots.

    ``position`` ``(N, 2)``; ``entry`` ``(N, 2)`` the cell (row, col) of the centre a robot between two cell
    centres is heading for (the next centre of its trajectory after t; -1: at a centre, or none ahead).
    """

    position: npt.NDArray[np.float64]
    entry: npt.NDArray[np.int64]


class _FleetSamples:
    """A plan's trajectories in one array (see :mod:`planner._trajectory_core`): the robots' states at t and
    their trajectories from t in one pass each, instead of one small numpy call per robot. Built once per plan
    (a :class:`~planner.replan.FleetState` keeps it with its plan)."""

    def __init__(self, trajectories: Sequence[Trajectory]) -> None:
        self.trajectories = tuple(trajectories)
        self.index = {tr.robot_id: i for i, tr in enumerate(self.trajectories)}
        self.samples = np.ascontiguousarray(np.concatenate([tr.samples for tr in self.trajectories]))
        self.off = np.zeros(len(self.trajectories) + 1, dtype=np.int64)
        np.cumsum([len(tr.samples) for tr in self.trajectories], out=self.off[1:])
        self._at: tuple[float, tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64]]] | None
        self._at = None

    def at(
        self, grid: GridMap, t: float
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """Each robot's position at t ``(N, 2)`` (exactly :meth:`Trajectory.position_at`), the cell of the centre
        it is heading for between centres ``(N, 2)`` (-1: none) and its first sample row later than t ``(N,)``."""
        if self._at is None or self._at[0] != t:
            ox, oy = (float(v) for v in grid.origin)
            self._at = (t, core.states_at(self.samples, self.off, float(t), _EPS_T, ox, oy, float(grid.resolution)))
        return self._at[1]

    def cut(self, grid: GridMap, t: float, ids: Sequence[str]) -> dict[str, Trajectory]:
        """The trajectories of robots ``ids`` from t on, with t as time 0 (their samples later than t, after
        the position at t)."""
        pos, _, first = self.at(grid, t)
        keep = np.array([self.index[i] for i in ids], dtype=np.int64)
        rows, off = core.cut_at(self.samples, self.off, first, pos, float(t), keep)
        out = {}
        for a, i in enumerate(keep.tolist()):
            tr = self.trajectories[i]
            out[tr.robot_id] = Trajectory.adopt(tr.robot_id, tr.radius, tr.speed, rows[off[a] : off[a + 1]])
        return out


def _splice_all(fleet: _FleetSamples, grid: GridMap, t: float, new: Sequence[Trajectory]) -> list[Trajectory]:
    """:func:`splice` of each of ``fleet``'s robots named by ``new`` (trajectories from t) in one pass: the
    same samples."""
    pos, _, _ = fleet.at(grid, t)
    rows = np.array([fleet.index[tr.robot_id] for tr in new], dtype=np.int64)
    tails = np.concatenate([tr.samples for tr in new])
    tail_off = np.zeros(len(new) + 1, dtype=np.int64)
    np.cumsum([len(tr.samples) for tr in new], out=tail_off[1:])
    out, off = core.splice_at(fleet.samples, fleet.off, rows, float(t), _EPS_T, pos, tails, tail_off)
    olds = [fleet.trajectories[i] for i in rows.tolist()]
    return [
        Trajectory.adopt(old.robot_id, old.radius, old.speed, out[off[a] : off[a + 1]]) for a, old in enumerate(olds)
    ]


def _passing_near(
    trajectories: Sequence[Trajectory],
    need: npt.NDArray[np.float64],
    lo: npt.NDArray[np.float64],
    hi: npt.NDArray[np.float64],
) -> npt.NDArray[np.int64]:
    """Indices of the trajectories whose path comes closer than ``need`` ``(N,)`` (+ 1e-9) to one of the
    squares ``[lo, hi]`` ``(P, 2)`` (a trajectory of one sample: its point). The exact distance
    (:func:`_segment_square_distance`) is computed only for segments whose bounding box comes that close."""
    if not trajectories:
        return np.zeros(0, dtype=np.int64)
    xy = np.concatenate([tr.samples for tr in trajectories])[:, 1:]
    n = np.array([len(tr.samples) for tr in trajectories], dtype=np.int64)
    first = np.zeros(len(n), dtype=np.int64)
    np.cumsum(n[:-1], out=first[1:])
    pieces = np.maximum(n - 1, 1)
    owner = np.repeat(np.arange(len(n)), pieces)
    ia = first[owner] + np.arange(len(owner)) - np.repeat(np.cumsum(pieces) - pieces, pieces)
    ib = ia + (n[owner] > 1)
    a, b = xy[ia], xy[ib]
    gap = np.maximum(np.maximum(lo[None] - np.maximum(a, b)[:, None], np.minimum(a, b)[:, None] - hi[None]), 0.0)
    reach = need[owner] + 1e-6  # a margin over the exact test's 1e-9: the box distance rounds differently
    close = np.flatnonzero((np.hypot(gap[..., 0], gap[..., 1]) < reach[:, None]).any(axis=1))
    if not close.size:
        return np.zeros(0, dtype=np.int64)
    d = _segment_square_distance(a[close], b[close], lo, hi).min(axis=1)
    return np.unique(owner[close][d < need[owner[close]] + 1e-9])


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
    if isinstance(t, bool) or not isinstance(t, int | float) or not (math.isfinite(t) and 0 <= t <= MAX_TIME_S):
        raise InputError(f"must be a time in [0, {MAX_TIME_S:g}] s, got {t!r}", field="t")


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


def _moved(r: Robot, start: tuple[float, float], goal: tuple[float, float]) -> Robot:
    """``r`` with a new start and goal (plain float pairs: what :class:`Robot` would convert them to)."""
    out = object.__new__(Robot)
    for name, value in (("id", r.id), ("start", start), ("goal", goal), ("radius", r.radius), ("speed", r.speed)):
        object.__setattr__(out, name, value)
    return out


def _note(parked: Sequence[str]) -> str | None:
    if not parked:
        return None
    return f"robot(s) {', '.join(parked)} cannot reach their goals on the known map and wait where they are"
