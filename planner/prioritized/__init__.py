"""Prioritized planning with private obstacles in space-time (method ``prioritized``).

Robots plan one at a time in a priority order (Erdmann & Lozano-Pérez 1987): each robot searches the
time-expanded grid (x, y, t) with waits (Silver 2005, "Cooperative pathfinding") for its earliest arrival,
treating the trajectories of all higher-priority robots as moving obstacles — including waiting at their
starts before they move and resting at their goals forever after they arrive. A robot may only finish when
its goal stays free from its arrival on. The search is A* with an exact backward-Dijkstra heuristic per
robot; the compiled core is :mod:`planner._spacetime_core`, whose docstring gives the two exact collision
models (MAPF vertex/swap conflicts, and continuous disc distance r_i + r_j + margin).

The package: :mod:`~planner.prioritized.lattice` (the time lattice, collision models, objectives, paths and
order results), :mod:`~planner.prioritized.reservations` (the higher-priority robots as the core's arrays),
:mod:`~planner.prioritized.bounds` (pruning orders against a bound), :mod:`~planner.prioritized.planner`
(:class:`PrioritizedPlanner`), :mod:`~planner.prioritized.method` (the registered :func:`solve`).

The fixed order of method ``prioritized`` is longest shortest-path (in time) first, ties by scenario order;
:mod:`planner.priority_search` searches over orders.
"""

from .lattice import CollisionModel, LatticePath, Objective, OrderResult, choose_time_step, pair_margin
from .method import METHOD, solve, warm_up
from .planner import DEFAULT_MAX_EXPANSIONS, PrioritizedPlanner

__all__ = [
    "DEFAULT_MAX_EXPANSIONS",
    "METHOD",
    "CollisionModel",
    "LatticePath",
    "Objective",
    "OrderResult",
    "PrioritizedPlanner",
    "choose_time_step",
    "pair_margin",
    "solve",
    "warm_up",
]
