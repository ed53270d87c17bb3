"""Anytime large neighbourhood search (method ``lns``): MAPF-LNS refinement and MAPF-LNS2 repair.

Refinement (MAPF-LNS, Li, Chen, Harabor, Stuckey & Koenig, IJCAI 2021). Start from a collision-free plan
(the first plan of another registered method, or the repair below) and repeat until the time limit: pick a
neighbourhood of ``neighborhood_size`` robots, remove their trajectories, replan them one by one in a random
order (SIPP in MAPF mode, :mod:`planner.sipp`; the space-time planner's compiled A* in disc mode) against all
other robots' trajectories (and the ones already replanned), and keep the new trajectories when the objective
(Γ by default, or the sum of costs) strictly improves. Four neighbourhoods, chosen adaptively as in ALNS (a
weight per heuristic, moved towards the improvement it brought, reaction factor ``REACTION``):

* random: robots drawn uniformly;
* agent-based: the most delayed robot (arrival minus its shortest time alone, not chosen recently), and
  robots whose trajectories pass through the cells of its trajectory (those in its way);
* intersection-based: the robots visiting the cells nearest (breadth-first) to a random intersection cell
  (three or more free neighbours), where robots wait for each other;
* goal-based: a delayed robot whose goal others drive over after it could have arrived, with those robots,
  that robot replanned first.

Repair (MAPF-LNS2, Li, Chen, Harabor, Stuckey & Koenig, AAAI 2022), used when the initial method finds no
plan, e.g. where prioritized planning fails in every order: build a plan with collisions allowed (every
robot, longest first, takes the path with the fewest collisions with the robots before it, then the
earliest arrival: :func:`planner._lns_core.soft_astar`), then repeatedly replan neighbourhoods of colliding
robots the same way against everybody else, keeping the result when the number of colliding pairs does not
grow, until none collide; then refine. Collisions are counted with the space-time planner's exact rules
(vertex and swap conflicts in MAPF mode, the continuous disc distance otherwise).

In MAPF mode refinement replans one neighbourhood per worker a round (``workers``: the cores it is given),
disjoint, in parallel threads, each against its own copy of the SIPP table; the improving ones are kept best
first unless their new paths collide with a group kept before them. A robot whose old path is still free and
as early as any path could be keeps it without a search.

Everything is seeded by one ``np.random.Generator``; a round's outcome does not depend on the threads' timing,
so a seed's result depends only on how many iterations the time limit allows and on the number of workers
(``max_iterations`` makes it exactly reproducible).

Modules: :mod:`.storage` (trajectories and reservation tables), :mod:`.neighbourhoods`, :mod:`.search`
(:class:`LNSSearch`: refinement and repair), :mod:`.method` (:func:`solve`, :func:`refine`).
"""

from .method import (
    DEFAULT_INITIAL_SHARE,
    INITIAL_METHODS,
    METHOD,
    PRIORITIZED,
    default_initial,
    has_first_solution_mode,
    lattice_paths,
    refine,
    solve,
    warm_up,
)
from .neighbourhoods import HEURISTICS, REACTION
from .search import DEFAULT_NEIGHBORHOOD, REPAIR_HEURISTICS, LNSSearch

__all__ = [
    "DEFAULT_INITIAL_SHARE",
    "DEFAULT_NEIGHBORHOOD",
    "HEURISTICS",
    "INITIAL_METHODS",
    "METHOD",
    "PRIORITIZED",
    "REACTION",
    "REPAIR_HEURISTICS",
    "LNSSearch",
    "default_initial",
    "has_first_solution_mode",
    "lattice_paths",
    "refine",
    "solve",
    "warm_up",
]
