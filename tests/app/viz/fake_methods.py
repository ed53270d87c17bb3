"""Planners and fixtures for the visualiser tests, loaded by the service's worker processes (``make_registry``).

``fake-coordination`` plans like ``independent`` and attaches the coordination planner's typed diagnostics
(:class:`~planner.coordination.CoordinationDiagnostics`), computed by brute force from the plan itself: every
robot's path cut into steps, pairwise regions where two discs at those steps would overlap, the schedule of
the plan. Its diagrams are known exactly (no waiting, regions from the discs alone), which the scene's tests
of the diagram view and the collision highlights rely on.
"""

from __future__ import annotations

import math

import numpy as np

from planner import MethodInfo, PlanResult, Registry, Status, default_registry, independent
from planner.coordination import CoordinationDiagnostics, RegionReport
from planner.geometry import polyline_arclength


def coordination_diagnostics(scenario, trajectories, step: float) -> CoordinationDiagnostics:
    """The coordination diagnostics of a plan whose robots drive their paths at constant speed."""
    ids = [r.id for r in scenario.robots]
    radius = {r.id: r.radius for r in scenario.robots}
    by_id = {t.robot_id: t for t in trajectories}
    paths = {i: np.asarray(by_id[i].xy) for i in ids}
    arcs = {i: polyline_arclength(paths[i]) for i in ids}
    steps = {i: max(1, math.ceil(arcs[i][-1] / step - 1e-9)) for i in ids}
    lattice = {i: _points(paths[i], arcs[i], np.minimum(np.arange(steps[i] + 1) * step, arcs[i][-1])) for i in ids}
    regions, intervals = [], {i: [] for i in ids}
    for a in range(len(ids)):
        for b in range(a + 1, len(ids)):
            i, j = ids[a], ids[b]
            d = np.linalg.norm(lattice[i][:, None, :] - lattice[j][None, :, :], axis=-1)
            hit = d < radius[i] + radius[j] + scenario.safety_margin
            if not hit.any():
                continue
            rows, cols = np.nonzero(hit)
            lo = (int(rows.min()), int(cols.min()))
            sub = hit[lo[0] : rows.max() + 1, lo[1] : cols.max() + 1]
            regions.append(RegionReport((i, j), lo, sub))
            intervals[i].append([lo[0] * step, min(arcs[i][-1], (rows.max()) * step)])
            intervals[j].append([lo[1] * step, min(arcs[j][-1], (cols.max()) * step)])
    speed = min(r.speed for r in scenario.robots)
    dt = step / speed
    horizon = max(t.arrival_time for t in trajectories)
    times = np.arange(0.0, horizon + dt, dt)
    schedule = []
    for t in times:
        row = []
        for i in ids:
            p = by_id[i].position_at(t)
            k = np.argmin(np.linalg.norm(lattice[i] - p, axis=1))
            row.append(int(k))
        schedule.append(row)
    for r in range(1, len(schedule)):  # monotone, as a real schedule is
        schedule[r] = [max(x, y) for x, y in zip(schedule[r], schedule[r - 1], strict=True)]
    schedule[-1] = [steps[i] for i in ids]
    return CoordinationDiagnostics(
        robots=tuple(ids),
        dt=dt,
        step_length={i: step for i in ids},
        steps=steps,
        paths=paths,
        regions=tuple(regions),
        conflict_intervals={i: tuple(tuple(iv) for iv in ivs) for i, ivs in intervals.items()},
        schedule=np.array(schedule, dtype=np.int64),
        selected=ids[0],
    )


def _points(points, arc, s):
    return np.column_stack([np.interp(s, arc, points[:, 0]), np.interp(s, arc, points[:, 1])])


def fake_coordination(scenario, *, time_limit_s, seed, context=None):
    result = independent.solve(scenario, time_limit_s=time_limit_s, seed=seed, context=context)
    if not result.solved:
        return PlanResult.failure(Status.INFEASIBLE, "fake-coordination", result.reason or "no plan")
    diag = coordination_diagnostics(scenario, result.trajectories, 0.5 * scenario.grid.resolution)
    return PlanResult.success(scenario, "fake-coordination", result.trajectories, diagnostics={"coordination": diag})


def never(scenario, *, time_limit_s, seed, context=None):
    return PlanResult.failure(Status.INFEASIBLE, "never", "this test planner never finds a plan")


def make_registry() -> Registry:
    reg = default_registry()
    reg.add(MethodInfo("fake-coordination", fake_coordination, "independent + brute-force coordination diagnostics"))
    reg.add(MethodInfo("never", never, "always infeasible"))
    return reg
