"""Per-robot path planning for a whole scenario (step 1 of the decoupled method) and timed polylines.

Every multi-robot planner starts here: one :class:`~planner.dstar.DStarLite` per robot on its own inflated
:class:`~planner.costgrid.CostGrid` (radius + safety margin), f_pp weights from the scenario.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .costgrid import CostGrid
from .dstar import DStarLite, GridPath, with_endpoints
from .errors import NoPathError
from .geometry import polyline_arclength
from .result import Trajectory
from .scenario import Robot, Scenario

log = logging.getLogger(__name__)

__all__ = ["RobotPath", "constant_speed_trajectory", "make_dstar", "plan_paths"]


@dataclass(frozen=True, eq=False)
class RobotPath:
    """A robot's planned path.

    Attributes:
        robot: the robot.
        grid_path: D* Lite's cell path (None for a path given by the caller).
        points: ``(M, 2)`` world polyline from the exact start to the exact goal (m).
        arclength: ``(M,)`` cumulative arc length at each point (m); ``arclength[-1]`` is the length.
    """

    robot: Robot
    grid_path: GridPath | None
    points: npt.NDArray[np.float64]
    arclength: npt.NDArray[np.float64]

    @property
    def length(self) -> float:
        return float(self.arclength[-1])

    def point_at(self, s: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(..., 2)`` world point at arc length ``s`` (clamped to [0, length])."""
        ss = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        return np.stack(
            [
                np.interp(ss, self.arclength, self.points[:, 0]),
                np.interp(ss, self.arclength, self.points[:, 1]),
            ],
            axis=-1,
        )


def make_dstar(scenario: Scenario, robot: Robot, *, costs: CostGrid | None = None) -> DStarLite:
    """A D* Lite instance for one robot of the scenario (a fresh CostGrid unless one is given)."""
    g = scenario.grid
    cg = costs or CostGrid.of_scenario(scenario, scenario.clearance(robot))
    start = tuple(int(v) for v in g.world_to_cell(robot.start))
    goal = tuple(int(v) for v in g.world_to_cell(robot.goal))
    return DStarLite(cg, start, goal)


def robot_path(robot: Robot, grid_path: GridPath) -> RobotPath:
    pts = with_endpoints(grid_path, robot.start, robot.goal)
    return RobotPath(robot, grid_path, pts, polyline_arclength(pts))


def plan_paths(scenario: Scenario, given: Mapping[str, npt.ArrayLike] | None = None) -> list[RobotPath]:
    """D* Lite paths of all robots, in scenario order.

    ``given`` maps robot ids to polylines to use instead (path hints, e.g. incrementally repaired paths); a hint
    that does not run from the robot's start to its goal is ignored and the robot is planned afresh.

    Raises:
        NoPathError: naming the first robot that has no collision-free path.
    """
    out: list[RobotPath | None] = [None] * scenario.n_robots
    tol = 1e-6 * max(1.0, scenario.grid.resolution)
    todo = []
    for i, robot in enumerate(scenario.robots):
        hint = None if given is None else given.get(robot.id)
        if hint is not None:
            pts = np.asarray(hint, dtype=np.float64).reshape(-1, 2)
            if math.dist(pts[0], robot.start) <= tol and math.dist(pts[-1], robot.goal) <= tol:
                out[i] = RobotPath(robot, None, pts, polyline_arclength(pts))
                continue
            log.warning("path hint of robot %s does not join its start and goal; planning afresh", robot.id)
        todo.append(i)
    # robots of one clearance share a CostGrid, one grid alive at a time (512 radii on a 1024 x 1024 map kept
    # 512 grids); the first robot without a path is the first in scenario order, as before
    failed: tuple[int, NoPathError] | None = None
    grid: tuple[float, CostGrid] | None = None
    for i in sorted(todo, key=lambda i: scenario.clearance(scenario.robots[i])):
        robot = scenario.robots[i]
        clear = scenario.clearance(robot)
        if grid is None or grid[0] != clear:
            grid = None  # the last one goes before the next is made
            grid = (clear, CostGrid.of_scenario(scenario, clear))
        try:
            out[i] = robot_path(robot, make_dstar(scenario, robot, costs=grid[1]).plan())
        except NoPathError as exc:
            if failed is None or i < failed[0]:
                failed = (i, exc)
    if failed is not None:
        rid = scenario.robots[failed[0]].id
        raise NoPathError(f"robot {rid!r}: {failed[1]}", robot=rid)
    return [p for p in out if p is not None]


def constant_speed_trajectory(robot: Robot, points: npt.ArrayLike, t0: float = 0.0) -> Trajectory:
    """The robot drives the polyline at its cruise speed, starting at ``t0`` (resting at the start before)."""
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    s = polyline_arclength(pts)
    t = t0 + s / robot.speed
    samples = np.column_stack([t, pts])
    if t0 > 0:
        samples = np.vstack([[0.0, *pts[0]], samples])
    return Trajectory(robot.id, robot.radius, robot.speed, samples)
