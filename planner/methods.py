"""The list of shipped planners, registered explicitly (see :func:`planner.registry.default_registry`)."""

from __future__ import annotations

from . import independent, prioritized, priority_search
from .registry import MethodInfo, Registry


def register_all(reg: Registry) -> None:
    reg.add(
        MethodInfo(
            "independent",
            independent.solve,
            "each robot drives its own D* Lite path at full speed; solved only if the paths never collide",
        )
    )
    reg.add(
        MethodInfo(
            "prioritized",
            prioritized.solve,
            "robots plan one by one in space-time (longest path first), avoiding the higher-priority robots",
        )
    )
    reg.add(
        MethodInfo(
            "hill-climbing",
            priority_search.solve,
            "prioritized planning with a seeded hill-climbing search over priority orders (anytime, objective Γ)",
        )
    )
