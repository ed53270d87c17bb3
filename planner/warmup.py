"""Load every planner's compiled code before real work, so that no time limit is spent compiling.

numba compiles a kernel on its first call (seconds in a fresh install) and later loads it from its on-disk
cache (``cache=True``, fractions of a second); a long-running process (the service's workers, the benchmark
harness) calls :func:`warm_up` once at start-up.
"""

from __future__ import annotations

import logging

from .errors import FleetplanError
from .mapio import grid_from_rows
from .methods import default_registry
from .registry import Registry
from .scenario import Robot, Scenario
from .solver import solve

__all__ = ["warm_up"]

log = logging.getLogger(__name__)


def warm_up(registry: Registry | None = None) -> None:
    """Plan a tiny scenario with every method of ``registry`` (default: the shipped planners), in the disc
    model and in MAPF mode."""
    from . import prioritized

    reg = registry or default_registry()
    grid = grid_from_rows(["......", "......", "......"])
    robots = (Robot("a", (0.5, 0.5), (5.5, 2.5), 0.35), Robot("b", (5.5, 0.5), (0.5, 2.5), 0.35))
    for connectivity, margin in ((8, 0.05), (4, 0.0)):
        tiny = Scenario("warm-up", grid, robots, safety_margin=margin, connectivity=connectivity)
        for name in reg.names():
            try:
                solve(tiny, method=name, time_limit_s=5.0, registry=reg)
            except FleetplanError as exc:  # a method that cannot take the tiny case is still warm
                log.debug("warm-up of %s: %s", name, exc)
    prioritized.warm_up()
