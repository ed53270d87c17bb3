"""The time lattice of prioritized planning and what plans on it are made of.

All robots share one step τ; every action takes whole steps and never exceeds the robot's speed, so every
trajectory bends only on the lattice and each step is a pair of linear motions: the collision test is exact in
continuous time, as the validator's. τ = res / (v_max · q) with the smallest q (steps per cell) that loses at
most 2 % speed on straight and diagonal moves of every robot (q = 1 for MAPF mode, 7 for one speed on the
8-connected grid). Also here: the two exact collision models and when vertex/swap conflicts are exact, the
margin kept between robots, a robot on the lattice, a lattice path and the result of one priority order.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from .. import _reservations_core as core
from ..grid import move_length
from ..scenario import Scenario

MAX_STEPS_PER_CELL = 10
SPEED_LOSS = 0.02  # accepted slow-down of a move from rounding its duration up to whole steps
_STEP_EPS = 1e-9


class CollisionModel(enum.StrEnum):
    """How a robot avoids the higher-priority ones (both exact; see :mod:`planner._reservations_core`)."""

    MAPF = "mapf"  # vertex and swap conflicts: 4-connected unit moves at cell centres, discs small enough
    DISC = "disc"  # the continuous distance of discs moving on straight segments

    @property
    def kernel_mode(self) -> int:
        return core.MODE_MAPF if self is CollisionModel.MAPF else core.MODE_DISC


@dataclass(frozen=True, eq=False)
class LatticePath:
    """One robot's space-time path: the end points of its actions.

    Attributes:
        nodes: ``(A,)`` int64 graph nodes (padded cells; ``ncp`` / ``ncp + 1`` the exact start / goal).
        steps: ``(A,)`` int64 lattice steps, from 0 to the arrival step.
        length: metres driven.
    """

    nodes: npt.NDArray[np.int64]
    steps: npt.NDArray[np.int64]
    length: float

    @property
    def arrival(self) -> int:
        return int(self.steps[-1])


@dataclass(frozen=True, eq=False)
class OrderResult:
    """The outcome of planning the robots in one priority order.

    Attributes:
        order: robot indices (scenario order), highest priority first.
        paths: per robot in scenario order, its path or None when it could not plan (or was not reached).
        failures: ``(robot index, status)`` of the robots that could not plan, in planning order.
        expansions: A* expansions spent.
        complete: False when the deadline stopped the evaluation early.
        pruned: True when it stopped early because it could not beat a given bound (see
            :meth:`PrioritizedPlanner.plan_order`); the robots not reached have no path.
    """

    order: tuple[int, ...]
    paths: tuple[LatticePath | None, ...]
    failures: tuple[tuple[int, int], ...]
    expansions: int
    complete: bool = True
    pruned: bool = False

    @property
    def unplanned(self) -> int:
        return sum(p is None for p in self.paths)

    @property
    def feasible(self) -> bool:
        return self.complete and self.unplanned == 0


@dataclass(frozen=True)
class _Robot:
    """A robot on the lattice: its grid, the steps of each move, and its start and goal nodes (a virtual node
    when the exact point is off its cell's centre: ``start_steps`` / ``goal_steps`` > 0 steps away)."""

    clearance: float
    msteps: npt.NDArray[np.int64]  # (8,) steps of a move in direction d
    start_node: int
    start_cell: int
    start_steps: int  # from the exact start to its cell's centre
    goal_cell: int
    goal_node: int
    goal_steps: int  # from the goal cell's centre to the exact goal
    start: tuple[float, float]
    goal: tuple[float, float]
    radius: float
    speed: float


def _steps(distance: float, speed: float, tau: float) -> int:
    if distance <= 0:
        return 0
    return max(1, math.ceil(distance / (speed * tau) - _STEP_EPS))


def choose_time_step(scenario: Scenario, steps_per_cell: int | None = None) -> tuple[float, int]:
    """(τ in s, q steps per cell at the top speed): the coarsest lattice whose rounding slows no move of
    any robot by more than 2 % (or the least lossy q up to 10)."""
    res = scenario.grid.resolution
    vmax = max(r.speed for r in scenario.robots)
    moves = [move_length(0, res)] + ([move_length(1, res)] if scenario.connectivity == 8 else [])  # d = 0, 1
    speeds = sorted({r.speed for r in scenario.robots})

    def loss(q: int) -> float:
        tau = res / (vmax * q)
        return max(_steps(d, v, tau) * tau * v / d - 1.0 for v in speeds for d in moves)

    if steps_per_cell is not None:
        if isinstance(steps_per_cell, bool) or not isinstance(steps_per_cell, int) or steps_per_cell < 1:
            raise ValueError(f"steps_per_cell must be a positive integer, got {steps_per_cell!r}")
        q = steps_per_cell
    else:
        losses = [loss(q) for q in range(1, MAX_STEPS_PER_CELL + 1)]
        ok = [q for q, x in enumerate(losses, start=1) if x <= SPEED_LOSS]
        q = ok[0] if ok else int(np.argmin(losses)) + 1
    return res / (vmax * q), q


def pair_margin(scenario: Scenario) -> float:
    """The safety margin kept between robots: the scenario's, reduced where two starts or two goals are
    already closer than r_i + r_j + margin (the plan could not keep it there)."""
    m = scenario.safety_margin
    radii = np.array([r.radius for r in scenario.robots])
    for key in ("start", "goal"):
        pts = np.array([getattr(r, key) for r in scenario.robots], dtype=np.float64)
        pairs = cKDTree(pts).query_pairs(2 * radii.max() + m, output_type="ndarray")
        if len(pairs):
            d = np.hypot(*(pts[pairs[:, 0]] - pts[pairs[:, 1]]).T) - radii[pairs[:, 0]] - radii[pairs[:, 1]]
            m = min(m, float(max(d.min(), 0.0)))
    return m


def vertex_swap_exact(scenario: Scenario, margin: float) -> bool:
    """Whether robots that move synchronously between 4-connected cell centres, one cell per step, collide
    exactly on a vertex conflict or a swap: 4-connected, every start and goal a cell centre, and
    r_i + r_j + margin <= res/√2 for every pair (see :mod:`planner._reservations_core`)."""
    g = scenario.grid
    if scenario.connectivity != 4:
        return False
    pts = np.array([p for r in scenario.robots for p in (r.start, r.goal)], dtype=np.float64).reshape(-1, 2)
    off = np.hypot(*(pts - g.cell_center(g.world_to_cell(pts))).T)  # one array op: 1000 robots in 0.2 ms
    if np.any(off > 1e-9 * g.resolution):
        return False
    radii = sorted(r.radius for r in scenario.robots)
    widest = radii[-1] + (radii[-2] if len(radii) > 1 else radii[-1]) + margin
    return widest <= g.resolution / math.sqrt(2.0)
