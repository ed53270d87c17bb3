"""Prioritized planning with private obstacles in space-time (method ``prioritized``).

Robots plan one at a time in a priority order (Erdmann & Lozano-Pérez 1987): each robot searches the
time-expanded grid (x, y, t) with waits (Silver 2005, "Cooperative pathfinding") for its earliest arrival,
treating the trajectories of all higher-priority robots as moving obstacles — including waiting at their
starts before they move and resting at their goals forever after they arrive. A robot may only finish when
its goal stays free from its arrival on. The search is A* with an exact backward-Dijkstra heuristic per
robot; the compiled core is :mod:`planner._spacetime_core`, whose docstring gives the two exact collision
models (MAPF vertex/swap conflicts, and continuous disc distance r_i + r_j + margin).

Time lattice. All robots share one step τ; every action takes whole steps and never exceeds the robot's
speed, so every trajectory bends only on the lattice and each step is a pair of linear motions: the
collision test is exact in continuous time, as the validator's. τ = res / (v_max · q) with the smallest q
(steps per cell) that loses at most 2 % speed on straight and diagonal moves of every robot (q = 1 for
MAPF mode, 7 for one speed on the 8-connected grid).

The package, one idea a module: :mod:`~planner.prioritized.lattice` (the time lattice, collision models, paths
and order results), :mod:`~planner.prioritized.reservations` (the private obstacles as the core's arrays),
:mod:`~planner.prioritized.bounds` (pruning an order against a bound), :mod:`~planner.prioritized.planner`
(:class:`PrioritizedPlanner`), :mod:`~planner.prioritized.method` (the registered :func:`solve`, the warm-up).

The fixed order of method ``prioritized`` is longest shortest-path (in time) first, ties by scenario order;
:mod:`planner.priority_search` searches over orders.
"""

from ..objective import Objective
from .lattice import MAX_STEPS_PER_CELL as MAX_STEPS_PER_CELL
from .lattice import SPEED_LOSS as SPEED_LOSS
from .lattice import CollisionModel, LatticePath, OrderResult, vertex_swap_exact
from .lattice import choose_time_step as choose_time_step
from .lattice import pair_margin as pair_margin
from .method import METHOD as METHOD
from .method import solve, warm_up
from .planner import DEFAULT_MAX_EXPANSIONS as DEFAULT_MAX_EXPANSIONS
from .planner import PARALLEL_ROBOTS as PARALLEL_ROBOTS
from .planner import PrioritizedPlanner

__all__ = [
    "CollisionModel",
    "LatticePath",
    "Objective",
    "OrderResult",
    "PrioritizedPlanner",
    "solve",
    "vertex_swap_exact",
    "warm_up",
]
