"""The independent plan validator, in continuous time.

Robots are discs moving on the straight segments between their ``[t, x, y]`` samples at constant speed,
resting at their last sample afterwards. A plan is valid when every robot of the scenario has exactly one
trajectory that starts at t = 0 at its start, ends at its goal, has strictly increasing times, never
exceeds the robot's speed (1e-6 relative tolerance), keeps the disc clear of every occupied square and of
the map's border at every instant, and keeps every two discs apart (distance ≥ r_i + r_j) at every
instant.

The geometry is exact (segment–square distance, closest approach of two linear motions), not sampled, and
shares no code with the planners' own collision machinery. Used by every planner's result (see
:func:`planner.solve`), by ``fleetplan validate`` and by the tests.
"""

from __future__ import annotations

from collections.abc import Collection, Sequence

import numpy as np

from .errors import PlanViolation
from .geometry import closest_approach, segment_clearance, segment_lengths
from .result import PlanResult, Trajectory
from .scenario import Scenario

__all__ = ["find_violations", "validate_plan"]

SPEED_RTOL = 1e-6
DIST_TOL = 1e-9  # m: discs may touch, not overlap
_PAIR_CHUNK = 2_000_000  # pair-intervals per vectorised block
_WINDOW = 4  # sample intervals per broad-phase window (2-8 measured alike on 1000 MAPF robots)
_POS_BUDGET = 1 << 22  # robot positions (16 bytes each) the pair check holds at once: 64 MiB


def validate_plan(
    scenario: Scenario, plan: PlanResult | Sequence[Trajectory], *, only: Collection[str] | None = None
) -> None:
    """Raise :class:`PlanViolation` for the first problem (format problems first, then the earliest in
    time); return None when the plan is safe and complete.

    ``only``: check the map clearance of these robots and every pair that involves one of them (the format
    of every trajectory is checked anyway). Plan repair uses it for the robots it replanned: the others'
    trajectories are unchanged and were checked before.
    """
    found = find_violations(scenario, plan, first_only=True, only=only)
    if found:
        raise found[0]


def find_violations(
    scenario: Scenario,
    plan: PlanResult | Sequence[Trajectory],
    *,
    first_only: bool = False,
    only: Collection[str] | None = None,
) -> list[PlanViolation]:
    """All violations found (sorted: format problems, then by time); empty when the plan is valid."""
    trajs = tuple(plan.trajectories if isinstance(plan, PlanResult) else plan)
    found = _check_format(scenario, trajs)
    if found:
        return found[:1] if first_only else found
    by_id = {t.robot_id: t for t in trajs}
    ordered = [by_id[r.id] for r in scenario.robots]
    mask = None if only is None else np.array([r.id in only for r in scenario.robots])
    found = _check_static(scenario, ordered, mask) + _check_pairs(scenario, ordered, mask)
    found.sort(key=lambda v: v.time if v.time is not None else -1.0)
    return found[:1] if first_only else found


def _check_format(scenario: Scenario, trajs: tuple[Trajectory, ...]) -> list[PlanViolation]:
    out: list[PlanViolation] = []
    wanted = {r.id for r in scenario.robots}
    seen: set[str] = set()
    for t in trajs:
        if t.robot_id in seen:
            out.append(PlanViolation("has more than one trajectory", robots=(t.robot_id,)))
        elif t.robot_id not in wanted:
            out.append(PlanViolation("is not a robot of the scenario", robots=(t.robot_id,)))
        seen.add(t.robot_id)
    for rid in sorted(wanted - seen):
        out.append(PlanViolation("has no trajectory", robots=(rid,)))
    if out:
        return out
    tol = 1e-6 * max(1.0, scenario.grid.resolution)
    by_id = {t.robot_id: t for t in trajs}
    for robot in scenario.robots:
        t = by_id[robot.id]
        s = t.samples
        if not np.all(np.isfinite(s)):
            out.append(PlanViolation("trajectory holds non-finite numbers", robots=(robot.id,)))
            continue
        if abs(s[0, 0]) > 1e-9:
            out.append(PlanViolation(f"trajectory starts at t={s[0, 0]:g}, not 0", robots=(robot.id,)))
        dt = np.diff(s[:, 0])
        if np.any(dt <= 0):
            k = int(np.flatnonzero(dt <= 0)[0])
            out.append(
                PlanViolation(
                    f"times not strictly increasing (sample {k + 1}: t={s[k + 1, 0]:g} after t={s[k, 0]:g})",
                    robots=(robot.id,),
                    time=float(s[k, 0]),
                )
            )
            continue
        if np.hypot(*(s[0, 1:] - robot.start)) > tol:
            out.append(
                PlanViolation(
                    f"starts at ({s[0, 1]:g}, {s[0, 2]:g}), not at its start {robot.start}",
                    robots=(robot.id,),
                    time=0.0,
                )
            )
        if np.hypot(*(s[-1, 1:] - robot.goal)) > tol:
            out.append(
                PlanViolation(
                    f"ends at ({s[-1, 1]:g}, {s[-1, 2]:g}), not at its goal {robot.goal}",
                    robots=(robot.id,),
                    time=float(s[-1, 0]),
                )
            )
        if len(s) > 1:
            v = segment_lengths(s[:, 1:]) / dt
            over = np.flatnonzero(v > robot.speed * (1 + SPEED_RTOL) + 1e-12)
            if over.size:
                k = int(over[0])
                out.append(
                    PlanViolation(
                        f"too fast: {v[k]:.6g} m/s > its speed {robot.speed:g} m/s",
                        robots=(robot.id,),
                        time=float(s[k, 0]),
                    )
                )
    return out


def _check_static(scenario: Scenario, trajs: list[Trajectory], mask: np.ndarray | None) -> list[PlanViolation]:
    checked = [k for k in range(len(trajs)) if mask is None or mask[k]]
    if not checked:
        return []
    segs = [_segments(trajs[k].xy) for k in checked]
    p0 = np.concatenate([s[0] for s in segs])
    p1 = np.concatenate([s[1] for s in segs])
    # One call for the whole fleet: with the largest radius as search radius every clearance below a
    # robot's own radius is still exact (only squares farther than the search radius are skipped).
    clear = segment_clearance(scenario.grid, p0, p1, search_radius=max(scenario.robots[k].radius for k in checked))
    ends = np.cumsum([len(s[0]) for s in segs])
    out = []
    for k, stop, n_seg in zip(checked, ends, (len(s[0]) for s in segs), strict=True):
        robot, t = scenario.robots[k], trajs[k]
        start = stop - n_seg
        bad = np.flatnonzero(clear[start:stop] < robot.radius - DIST_TOL)
        if bad.size:
            q = start + int(bad[0])
            out.append(
                PlanViolation(
                    f"disc (radius {robot.radius:g} m) overlaps an occupied cell or leaves the map on the "
                    f"segment ({p0[q, 0]:g}, {p0[q, 1]:g}) -> ({p1[q, 0]:g}, {p1[q, 1]:g}) "
                    f"(clearance {clear[q]:.4g} m)",
                    robots=(robot.id,),
                    time=float(t.times[int(bad[0])]),
                )
            )
    return out


def _segments(xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A trajectory's segments ``(p0, p1)``, each ``(M, 2)``; one point is one zero-length segment."""
    return (xy[:-1], xy[1:]) if len(xy) > 1 else (xy, xy)


def _first_contact(d0: np.ndarray, d1: np.ndarray, r: float) -> float:
    """Interval fraction where |d0 + u·(d1 − d0)| first drops below r (0 if it starts below)."""
    e = d1 - d0
    a, b, c = float(e @ e), 2.0 * float(d0 @ e), float(d0 @ d0) - r * r
    if c <= 0 or a == 0:
        return 0.0
    disc = max(b * b - 4 * a * c, 0.0)
    return float(np.clip((-b - np.sqrt(disc)) / (2 * a), 0.0, 1.0))


def _check_pairs(scenario: Scenario, trajs: list[Trajectory], mask: np.ndarray | None) -> list[PlanViolation]:
    """Every pair of discs that ever overlaps, at its earliest contact, in (i, j) order.

    Broad phase: per window of :data:`_WINDOW` sample intervals, each robot's bounding box grown by its
    radius (and a margin far above rounding); only pairs whose boxes overlap go to the narrow phase, the exact
    closest approach of the two linear motions on each interval of the window.
    """
    n = len(trajs)
    if n < 2 or (mask is not None and not mask.any()):
        return []
    times = np.unique(np.concatenate([t.times for t in trajs] + [np.zeros(1)]))
    if len(times) == 1:  # one instant: a zero-length interval gives the same distances, at t = 0
        times = np.concatenate([times, times])
    radii = np.array([r.radius for r in scenario.robots])
    active = np.ones(n, dtype=bool) if mask is None else mask
    worst: dict[tuple[int, int], tuple[float, float, float]] = {}
    # the positions of every robot at every sample time of any robot are N x K: 512 robots with 1000 samples
    # each at their own times made 4 GiB. Blocks of whole windows in time order, each block's positions at most
    # _POS_BUDGET of them: a pair's first violation is still found first, in the earliest block that has one.
    block = max(1, _POS_BUDGET // (_WINDOW * n)) * _WINDOW
    for a in range(0, len(times) - 1, block):
        _pairs_between(times[a : a + block + 1], trajs, radii, active, worst)
    out = []
    for (a, b), (t_at, dist_ab, need_ab) in sorted(worst.items()):
        out.append(
            PlanViolation(
                f"discs overlap: closest centre distance {dist_ab:.4g} m < {need_ab:g} m (sum of radii)",
                robots=(scenario.robots[a].id, scenario.robots[b].id),
                time=t_at,
            )
        )
    return out


def _pairs_between(
    times: np.ndarray,
    trajs: list[Trajectory],
    radii: np.ndarray,
    active: np.ndarray,
    worst: dict[tuple[int, int], tuple[float, float, float]],
) -> None:
    """The pairs that first touch within ``times`` (sorted, at least two), into ``worst`` (``(i, j)`` → (time,
    distance, sum of radii)) unless they are there already (an earlier block found them)."""
    n = len(trajs)
    pos = np.stack([t.position_at(times) for t in trajs])  # (N, K, 2)
    lo, hi = _window_boxes(pos, radii)
    k = len(times)
    per_chunk = max(1, _PAIR_CHUNK // _WINDOW)
    step = max(1, _PAIR_CHUNK // (16 * n))  # windows per broad-phase call: bounded candidate memory
    for w0 in range(0, len(lo), step):  # earlier windows first: a pair's first violation is its earliest
        cand = _candidates(lo[w0 : w0 + step], hi[w0 : w0 + step], active)
        cand[:, 2] += w0
        for a in range(0, len(cand), per_chunk):
            i, j, kk = _intervals(cand[a : a + per_chunk], k)
            d0 = pos[i, kk] - pos[j, kk]
            d1 = pos[i, kk + 1] - pos[j, kk + 1]
            dist, _ = closest_approach(d0, d1)
            need = radii[i] + radii[j] - DIST_TOL
            bad = np.flatnonzero(dist < need)
            _, first = np.unique(i[bad] * n + j[bad], return_index=True)  # (i, j, kk) ascending: the earliest
            for p in bad[first].tolist():
                key = (int(i[p]), int(j[p]))
                if key in worst:
                    continue
                r_sum = float(need[p] + DIST_TOL)
                t0, t1 = times[kk[p]], times[kk[p] + 1]
                t_first = float(t0 + _first_contact(d0[p], d1[p], r_sum) * (t1 - t0))
                worst[key] = (t_first, float(dist[p]), r_sum)


_SMALL_FLEET = 48  # robots up to which the broad phase tests every pair in numpy


def _window_boxes(pos: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per window of :data:`_WINDOW` intervals and robot, the low and high corners ``(W, N, 2)`` of a box
    holding its disc over the whole window (a robot moves linearly between samples)."""
    k = pos.shape[1]
    starts = np.arange(0, k - 1, _WINDOW)
    lo = np.minimum.reduceat(pos, starts, axis=1)  # samples [start_w, start_w+1): add the window's last sample
    hi = np.maximum.reduceat(pos, starts, axis=1)
    lo[:, :-1] = np.minimum(lo[:, :-1], pos[:, starts[1:]])
    hi[:, :-1] = np.maximum(hi[:, :-1], pos[:, starts[1:]])
    grow = (radii + 1e-6 * max(1.0, float(np.abs(pos).max())))[:, None, None]  # margin far above rounding
    lo = np.ascontiguousarray((lo - grow).transpose(1, 0, 2))
    hi = np.ascontiguousarray((hi + grow).transpose(1, 0, 2))
    return lo, hi


def _candidates(lo: np.ndarray, hi: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``(C, 3)`` candidate (i, j, window) rows, i < j, sorted; a pair whose boxes do not overlap in a window
    cannot touch in it. Small fleets test every pair in numpy (so ``fleetplan validate`` of a small plan loads no
    compiled code); larger ones sort and sweep in :mod:`planner._validate_core`."""
    n = lo.shape[1]
    if n <= _SMALL_FLEET:
        ii, jj = np.triu_indices(n, k=1)
        keep = active[ii] | active[jj]
        ii, jj = ii[keep], jj[keep]
        touch = np.all((lo[:, jj] <= hi[:, ii]) & (lo[:, ii] <= hi[:, jj]), axis=-1)  # (W, P)
        w, p = np.nonzero(touch)
        cand = np.stack([ii[p], jj[p], w], axis=1).astype(np.int64)
        return cand[np.lexsort((cand[:, 2], cand[:, 1], cand[:, 0]))]
    from . import _validate_core as core

    buf = np.empty((max(1024, 8 * lo.shape[0] * lo.shape[1]), 3), dtype=np.int64)
    c = core.candidate_windows(lo, hi, active, buf)
    if c > len(buf):
        buf = np.empty((c, 3), dtype=np.int64)
        core.candidate_windows(lo, hi, active, buf)
    cand = buf[:c]
    return cand[np.lexsort((cand[:, 2], cand[:, 1], cand[:, 0]))]


def _intervals(cand: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The candidates' sample intervals: robot indices i, j and interval start kk (each ``(M,)``), in order."""
    first = cand[:, 2] * _WINDOW
    count = np.minimum(_WINDOW, k - 1 - first)
    rep = np.repeat(np.arange(len(cand)), count)
    offset = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
    return cand[rep, 0], cand[rep, 1], first[rep] + offset
