"""The shipped planners, registered explicitly: :func:`default_registry` (nothing registers itself at import).

The entries are :class:`~planner.registry.LazyPlanner` references: building the registry (``fleetplan methods``,
``--help``) imports no planner; each is imported on its first call.
"""

from __future__ import annotations

from .limits import COORDINATION_MAX_ROBOTS
from .registry import LazyPlanner, MethodInfo, Registry

__all__ = ["default_registry"]


def default_registry() -> Registry:
    """The shipped planners, in the order the CLI lists them."""
    reg = Registry()
    reg.add(
        MethodInfo(
            "coordination",
            LazyPlanner("planner.coordination:solve"),
            "D* Lite paths + coordination-diagram velocity planning (move or halt), distributed selection of "
            "the lowest-Γ candidate (Guo & Parker 2002)",
            max_robots=COORDINATION_MAX_ROBOTS,
        )
    )
    reg.add(
        MethodInfo(
            "prioritized",
            LazyPlanner("planner.prioritized:solve"),
            "robots plan one by one in space-time (longest path first), avoiding the higher-priority robots",
        )
    )
    reg.add(
        MethodInfo(
            "hill-climbing",
            LazyPlanner("planner.priority_search:solve"),
            "prioritized planning with a seeded hill-climbing search over priority orders (anytime, objective Γ)",
        )
    )
    reg.add(
        MethodInfo(
            "lns",
            LazyPlanner("planner.lns:solve"),
            "large neighbourhood search (MAPF-LNS / LNS2): an initial plan, or a collision-tolerant repair when "
            "there is none, refined by replanning groups of robots in space-time (anytime, objective Γ)",
        )
    )
    reg.add(
        MethodInfo(
            "auto",
            LazyPlanner("planner.auto:Portfolio", reg),
            "a portfolio: every method that takes the robots runs within the time limit, the lowest-Γ plan wins",
        )
    )
    reg.add(
        MethodInfo(
            "lacam",
            LazyPlanner("planner.lacam:solve"),
            "LaCAM* with PIBT: complete search over joint configurations, anytime towards optimal (scales to "
            "1000 robots)",
        )
    )
    reg.add(
        MethodInfo(
            "independent",
            LazyPlanner("planner.independent:solve"),
            "each robot drives its own D* Lite path at full speed; solved only if the paths never collide",
        )
    )
    return reg
