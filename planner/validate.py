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
    out = []
    for k, (robot, t) in enumerate(zip(scenario.robots, trajs, strict=True)):
        if mask is not None and not mask[k]:
            continue
        xy = t.xy
        p0 = xy[:-1] if len(xy) > 1 else xy
        p1 = xy[1:] if len(xy) > 1 else xy
        clear = segment_clearance(scenario.grid, p0, p1, search_radius=robot.radius)
        bad = np.flatnonzero(clear < robot.radius - DIST_TOL)
        if bad.size:
            k = int(bad[0])
            out.append(
                PlanViolation(
                    f"disc (radius {robot.radius:g} m) overlaps an occupied cell or leaves the map on the "
                    f"segment ({p0[k, 0]:g}, {p0[k, 1]:g}) -> ({p1[k, 0]:g}, {p1[k, 1]:g}) "
                    f"(clearance {clear[k]:.4g} m)",
                    robots=(robot.id,),
                    time=float(t.times[k]),
                )
            )
    return out


def _first_contact(d0: np.ndarray, d1: np.ndarray, r: float) -> float:
    """Interval fraction where |d0 + u·(d1 − d0)| first drops below r (0 if it starts below)."""
    e = d1 - d0
    a, b, c = float(e @ e), 2.0 * float(d0 @ e), float(d0 @ d0) - r * r
    if c <= 0 or a == 0:
        return 0.0
    disc = max(b * b - 4 * a * c, 0.0)
    return float(np.clip((-b - np.sqrt(disc)) / (2 * a), 0.0, 1.0))


def _check_pairs(scenario: Scenario, trajs: list[Trajectory], mask: np.ndarray | None) -> list[PlanViolation]:
    n = len(trajs)
    if n < 2 or (mask is not None and not mask.any()):
        return []
    times = np.unique(np.concatenate([t.times for t in trajs] + [np.zeros(1)]))
    pos = np.stack([t.position_at(times) for t in trajs])  # (N, K, 2)
    radii = np.array([r.radius for r in scenario.robots])
    ii, jj = np.triu_indices(n, k=1)
    if mask is not None:
        keep = mask[ii] | mask[jj]
        ii, jj = ii[keep], jj[keep]
    k = len(times)
    per_chunk = max(1, _PAIR_CHUNK // max(k, 1))
    worst: dict[tuple[int, int], tuple[float, float, float]] = {}
    for a in range(0, len(ii), per_chunk):
        i, j = ii[a : a + per_chunk], jj[a : a + per_chunk]
        d = pos[i] - pos[j]  # (P, K, 2)
        need = (radii[i] + radii[j])[:, None] - DIST_TOL
        if k == 1:
            dist = np.hypot(d[..., 0], d[..., 1])
            u = np.zeros_like(dist)
            t_at = np.zeros_like(dist)
        else:
            d0 = d[:, :-1].reshape(-1, 2)
            d1 = d[:, 1:].reshape(-1, 2)
            dist, u = closest_approach(d0, d1)
            dist = dist.reshape(len(i), k - 1)
            u = u.reshape(len(i), k - 1)
            t_at = times[:-1][None, :] + u * np.diff(times)[None, :]
        bad_p, bad_k = np.nonzero(dist < need)
        for p, kk in zip(bad_p.tolist(), bad_k.tolist(), strict=True):
            key = (int(i[p]), int(j[p]))
            if key in worst:  # keep the first (earliest) interval of this pair
                continue
            r_sum = float(need[p, 0] + DIST_TOL)
            t_first = float(t_at[p, kk])
            if k > 1:
                t_first = times[kk] + _first_contact(d[p, kk], d[p, kk + 1], r_sum) * (times[kk + 1] - times[kk])
            worst[key] = (t_first, float(dist[p, kk]), r_sum)
    out = []
    for (a, b), (t_at, dist, need) in worst.items():
        out.append(
            PlanViolation(
                f"discs overlap: closest centre distance {dist:.4g} m < {need:g} m (sum of radii)",
                robots=(scenario.robots[a].id, scenario.robots[b].id),
                time=t_at,
            )
        )
    return out
