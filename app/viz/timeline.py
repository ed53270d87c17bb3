"""The animation's time axis: many robots' trajectories evaluated at once, spliced plans, the playback clock.

A :class:`TrajectoryBundle` packs N trajectories into padded ``(N, K)`` arrays so that every robot's position
and motion state at a time comes from one vectorised evaluation (no per-robot Python in the frame loop): this
is what keeps 50 animated robots far below the 33 ms frame budget of 30 Hz.

Replanning "from the current time" splices: the new plan's t = 0 is the splice time ``t0`` on the global
animation clock, so a :class:`Timeline` is a list of :class:`Segment` (t0, plan), each valid from its t0 to
the next one's. Plans follow ../shared/interfaces.md: straight segments at constant speed between ``[t, x, y]``
samples, resting at the last sample afterwards.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from planner import PlanResult, Trajectory
from planner.coordination import CoordinationDiagnostics

__all__ = ["MotionState", "Playback", "Segment", "Timeline", "TrajectoryBundle"]

_MOVING_EPS = 1e-9  # m/s: slower than this is halted


class MotionState(enum.IntEnum):
    """What a robot is doing at an instant."""

    MOVING = 0
    HALTED = 1  # waiting before its arrival (yielding to another robot, or holding for a replan)
    ARRIVED = 2  # at its goal for good


@dataclass(frozen=True, eq=False)
class TrajectoryBundle:
    """N robots' trajectories as padded arrays.

    Attributes:
        times: ``(N, K)`` sample times; rows padded with +inf after their last sample.
        xy: ``(N, K, 2)`` sample positions; padding repeats the last position.
        arrival: ``(N,)`` arrival time of each robot (from which it rests at its goal).
    """

    times: npt.NDArray[np.float64]
    xy: npt.NDArray[np.float64]
    arrival: npt.NDArray[np.float64]

    @classmethod
    def from_trajectories(cls, trajectories: Sequence[Trajectory]) -> TrajectoryBundle:
        n = len(trajectories)
        k = max([len(t.samples) for t in trajectories] + [1]) + 1  # at least one padding column
        times = np.full((n, k), np.inf)
        xy = np.zeros((n, k, 2))
        for i, t in enumerate(trajectories):
            m = len(t.samples)
            times[i, :m] = t.times
            xy[i, :m] = t.xy
            xy[i, m:] = t.xy[-1]
        arrival = np.array([t.arrival_time for t in trajectories], dtype=np.float64)
        return cls(times, xy, arrival)

    @classmethod
    def static(cls, points: npt.ArrayLike, goals: npt.ArrayLike | None = None) -> TrajectoryBundle:
        """Robots standing still at ``points`` ``(N, 2)`` (no plan yet, or a plan that failed): those at their
        ``goals`` ``(N, 2)`` have arrived, the others are halted (arrival = +inf)."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        times = np.column_stack([np.zeros(len(p)), np.full(len(p), np.inf)])
        arrival = np.full(len(p), np.inf)
        if goals is not None:
            at_goal = np.hypot(*(p - np.asarray(goals, dtype=np.float64).reshape(-1, 2)).T) < 1e-9
            arrival[at_goal] = 0.0
        return cls(times, np.stack([p, p], axis=1), arrival)

    @property
    def n(self) -> int:
        return int(self.times.shape[0])

    @property
    def end_time(self) -> float:
        """The latest finite arrival (the plan's makespan; 0 for robots that never arrive)."""
        done = self.arrival[np.isfinite(self.arrival)]
        return float(done.max()) if done.size else 0.0

    def _index(self, t: float) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        k = np.clip(np.count_nonzero(self.times <= t, axis=1) - 1, 0, self.times.shape[1] - 2)
        rows = np.arange(self.n)
        t0, t1 = self.times[rows, k], self.times[rows, k + 1]
        with np.errstate(invalid="ignore"):
            frac = np.where(np.isfinite(t1), (t - t0) / (t1 - t0), 0.0)
        return k, np.clip(frac, 0.0, 1.0)

    def positions(self, t: float) -> npt.NDArray[np.float64]:
        """``(N, 2)`` positions at time ``t`` (s, the plan's own clock)."""
        if self.n == 0:
            return np.zeros((0, 2))
        k, f = self._index(t)
        rows = np.arange(self.n)
        a, b = self.xy[rows, k], self.xy[rows, k + 1]
        return a + f[:, None] * (b - a)

    def states(self, t: float) -> npt.NDArray[np.int8]:
        """``(N,)`` :class:`MotionState` values at time ``t``."""
        if self.n == 0:
            return np.zeros(0, dtype=np.int8)
        k, _ = self._index(t)
        rows = np.arange(self.n)
        dt = self.times[rows, k + 1] - self.times[rows, k]
        step = np.hypot(*(self.xy[rows, k + 1] - self.xy[rows, k]).T)
        with np.errstate(invalid="ignore", divide="ignore"):
            speed = np.where(np.isfinite(dt) & (dt > 0), step / dt, 0.0)
        out = np.where(speed > _MOVING_EPS, MotionState.MOVING, MotionState.HALTED).astype(np.int8)
        out[(t >= self.arrival) & (speed <= _MOVING_EPS)] = MotionState.ARRIVED
        return out


@dataclass(frozen=True, eq=False)
class Segment:
    """One plan on the global clock, valid from ``t0`` until the next segment's ``t0``.

    Attributes:
        t0: global time (s) of the plan's t = 0 (the splice time).
        bundle: the robots' motion (a static bundle when the plan failed).
        result: the plan, or None while the first plan is being computed.
        paths: robot id → ``(M, 2)`` world polyline drawn for this segment (the plan's or the D* Lite paths).
        diagnostics: the coordination diagnostics of the plan, when its method gave them.
    """

    t0: float
    bundle: TrajectoryBundle
    result: PlanResult | None = None
    paths: Mapping[str, npt.NDArray[np.float64]] = field(default_factory=dict)
    diagnostics: CoordinationDiagnostics | None = None

    @property
    def end(self) -> float:
        return self.t0 + self.bundle.end_time


class Timeline:
    """Segments in increasing ``t0``; the positions at any global time come from the segment holding it."""

    def __init__(self, first: Segment) -> None:
        self.segments: list[Segment] = [first]

    @property
    def current(self) -> Segment:
        """The last segment (the plan the robots follow now)."""
        return self.segments[-1]

    @property
    def end(self) -> float:
        """Global time at which every robot has arrived on the last plan."""
        return max(self.current.end, self.current.t0)

    def at(self, t: float) -> Segment:
        for seg in reversed(self.segments):
            if seg.t0 <= t:
                return seg
        return self.segments[0]

    def positions(self, t: float) -> npt.NDArray[np.float64]:
        seg = self.at(t)
        return seg.bundle.positions(t - seg.t0)

    def states(self, t: float) -> npt.NDArray[np.int8]:
        seg = self.at(t)
        return seg.bundle.states(t - seg.t0)

    def trails(self, upto: Segment) -> list[npt.NDArray[np.float64]]:
        """Per robot, the ``(M, 2)`` route driven on the segments before ``upto`` (empty on the first plan):
        what a robot has already done before its current plan took over."""
        k = next((i for i, s in enumerate(self.segments) if s is upto), len(self.segments) - 1)
        n = upto.bundle.n
        parts: list[list[npt.NDArray[np.float64]]] = [[] for _ in range(n)]
        for seg, nxt in zip(self.segments[:k], self.segments[1 : k + 1], strict=True):
            d = nxt.t0 - seg.t0
            b = seg.bundle
            ends = b.positions(d)
            for i in range(min(n, b.n)):
                inside = b.times[i] < d
                parts[i].append(np.vstack([b.xy[i][inside], ends[i : i + 1]]))
        return [np.vstack(p) if p else np.zeros((0, 2)) for p in parts]

    def splice(self, segment: Segment) -> None:
        """Continue on ``segment`` from its t0, dropping every segment that starts at or after it."""
        self.segments = [s for s in self.segments if s.t0 < segment.t0] + [segment]


@dataclass
class Playback:
    """The global animation clock: play/pause, speed (simulated s per wall s), loop, and a hold.

    ``hold`` freezes the clock at a splice time while its replan runs, so the robots wait where the new plan
    will start instead of driving on along the old one.
    """

    t: float = 0.0
    playing: bool = True
    speed: float = 1.0
    loop: bool = False
    hold: float | None = None

    def advance(self, wall_dt: float, end: float) -> float:
        """Move the clock on by ``wall_dt`` wall seconds; loop (or stop) at ``end``. Returns the new time."""
        if self.playing:
            self.t += max(0.0, wall_dt) * self.speed
        if self.hold is not None:
            self.t = min(self.t, self.hold)
        elif self.t >= end:
            self.t = 0.0 if (self.loop and self.playing and end > 0) else end
        return self.t
