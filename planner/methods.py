"""The shipped planners, registered explicitly: :func:`default_registry` (nothing registers itself at import)."""

from __future__ import annotations

from . import auto, coordination, independent, lacam, lns, prioritized, priority_search
from .registry import MethodInfo, Registry

__all__ = ["default_registry"]


def default_registry() -> Registry:
    """The shipped planners, in the order the CLI lists them."""
    reg = Registry()
    reg.add(
        MethodInfo(
            coordination.METHOD,
            coordination.solve,
            "D* Lite paths + coordination-diagram velocity planning (move or halt), distributed selection of "
            "the lowest-Γ candidate (Guo & Parker 2002)",
            max_robots=coordination.MAX_ROBOTS,
        )
    )
    reg.add(
        MethodInfo(
            prioritized.METHOD,
            prioritized.solve,
            "robots plan one by one in space-time (longest path first), avoiding the higher-priority robots",
        )
    )
    reg.add(
        MethodInfo(
            priority_search.METHOD,
            priority_search.solve,
            "prioritized planning with a seeded hill-climbing search over priority orders (anytime, objective Γ)",
        )
    )
    reg.add(
        MethodInfo(
            lns.METHOD,
            lns.solve,
            "large neighbourhood search (MAPF-LNS / LNS2): an initial plan, or a collision-tolerant repair when "
            "there is none, refined by replanning groups of robots in space-time (anytime, objective Γ)",
        )
    )
    reg.add(
        MethodInfo(
            auto.METHOD,
            auto.solve,
            "coordination when the robots fit its limit and their fixed paths admit a schedule, else hill climbing",
        )
    )
    reg.add(
        MethodInfo(
            lacam.METHOD,
            lacam.solve,
            "LaCAM* with PIBT: complete search over joint configurations, anytime towards optimal (scales to "
            "1000 robots)",
        )
    )
    reg.add(
        MethodInfo(
            independent.METHOD,
            independent.solve,
            "each robot drives its own D* Lite path at full speed; solved only if the paths never collide",
        )
    )
    return reg
