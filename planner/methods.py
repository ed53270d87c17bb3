"""The list of shipped planners, registered explicitly (see :func:`planner.registry.default_registry`)."""

from __future__ import annotations

from . import coordination, independent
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
            coordination.METHOD,
            coordination.solve,
            "D* Lite paths + coordination-diagram velocity planning (move or halt), distributed selection of "
            "the lowest-Γ candidate (Guo & Parker 2002)",
            max_robots=coordination.MAX_ROBOTS,
        )
    )
