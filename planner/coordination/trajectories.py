"""Timed trajectories of a schedule: each robot follows its fixed path at its speed or halts."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ..collision import Lattice
from ..result import Trajectory
from .problem import CoordinationProblem

__all__ = ["schedule_trajectories"]


def schedule_trajectories(problem: CoordinationProblem, schedule: npt.ArrayLike) -> list[Trajectory]:
    """Timed trajectories of a schedule (``(T + 1, N)`` lattice coordinates, row t at t·Δt).

    Each robot follows its path polyline exactly at its speed or halts: samples at every start and stop
    and at every path vertex crossed while moving (a chord between lattice points could cut a corner).
    """
    sched = np.asarray(schedule, dtype=np.int64)
    lat = problem.lattice
    out = []
    for i, rid in enumerate(lat.robot_ids):
        t, s = _robot_profile(lat, i, sched[:, i])
        pts = np.stack([np.interp(s, lat.path_arcs[i], lat.paths[i][:, 0]),
                        np.interp(s, lat.path_arcs[i], lat.paths[i][:, 1])], axis=1)  # fmt: skip
        out.append(Trajectory(rid, float(lat.radii[i]), float(lat.speeds[i]), np.column_stack([t, pts])))
    return out


def _robot_profile(lat: Lattice, i: int, ks: npt.NDArray[np.int64]) -> tuple[np.ndarray, np.ndarray]:
    """``(times, arc lengths)`` of robot i's samples for its lattice coordinates per time step."""
    arc, v, dt, vertices = lat.arcs[i], float(lat.speeds[i]), lat.dt, lat.path_arcs[i]
    edges = np.diff(np.concatenate([[0], (np.diff(ks) > 0).astype(np.int8), [0]]))
    times, arcs = [np.zeros(1)], [np.zeros(1)]
    for t0, t1 in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
        sa, sb = float(arc[ks[t0]]), float(arc[ks[t1]])
        ta = t0 * dt
        if ta > times[-1][-1]:
            times.append(np.array([ta]))
            arcs.append(np.array([sa]))
        inner = vertices[(vertices > sa + 1e-9) & (vertices < sb - 1e-9)]
        run = np.concatenate([inner, [sb]])
        times.append(ta + (run - sa) / v)
        arcs.append(run)
    return np.concatenate(times), np.concatenate(arcs)
