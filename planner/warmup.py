"""Load every planner's compiled code before real work, so that no time limit is spent compiling or loading.

numba compiles a kernel on its first call (tens of seconds for all of them in a fresh install) and later loads it
from its on-disk cache (``cache=True``: a second or two for all of them). ``make install`` calls
:func:`warm_up` once so that the cache exists (``python -m planner.warmup``); a long-running process (the
service's workers, the benchmark harness) calls it at start-up, and ``fleetplan plan`` warms the method it is
about to run before its clock starts. The tiny scenarios exercise every kernel signature the planners use: the
disc model and MAPF mode, and the terrain- and turn-weighted space-time search.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import FleetplanError
from .executor import ProcessExecutor
from .mapio import grid_from_rows
from .registry import Registry
from .scenario import Robot, Scenario, Weights
from .solver import solve

__all__ = ["drop_stale_kernels", "tiny_cases", "warm_executor", "warm_up"]

log = logging.getLogger(__name__)

_LNS_ITERATIONS = 4  # LNS refinement iterations in the warm-up (it would otherwise refine until its limit)
#: the limit of warm-up work that ends by itself (a few LNS iterations, prioritized planning, a repair): on a
#: cold cache compiling takes most of it, and a 5 s limit cut the repair short before its kernels compiled
_BOUNDED_S = 300.0


def tiny_cases() -> list[Scenario]:
    """The warm-up scenarios (tests check that each makes every method do its real work)."""
    grid = grid_from_rows(["......", "......", "......"])
    # their own paths meet at (1.5, 1.5) at t = 1: coordination has to search (no independent shortcut)
    robots = (Robot("a", (0.5, 1.5), (5.5, 1.5), 0.35), Robot("b", (1.5, 0.5), (1.5, 2.5), 0.35))
    heights = np.zeros(grid.shape)
    heights[1, 2:4] = 1.0  # a ridge: slopes for the terrain-weighted searches
    hill = replace(grid, heightmap=heights)
    return [
        Scenario("warm-up", grid, robots, safety_margin=0.05, connectivity=8),
        Scenario("warm-up-mapf", grid, robots, safety_margin=0.0, connectivity=4),
        Scenario("warm-up-turns", grid, robots, weights=Weights(alpha=(1.0, 1.0, 1.0))),
        Scenario("warm-up-terrain", hill, robots, weights=Weights(alpha=(1.0, 2.0, 0.0))),
    ]


def drop_stale_kernels(package: Path | None = None) -> bool:
    """Delete numba's cached kernels of ``package`` (default: this one) when its compiled sources changed since
    they were cached; returns whether it did.

    A cached kernel holds the machine code of the kernels it calls, inlined across modules
    (``_lacam_core.search`` contains ``_pibt_core``'s PIBT), but numba checks only the timestamp of the
    kernel's own file: after an edit of ``_pibt_core.py`` alone it would load stale code. The digest of every
    ``_*_core.py`` and ``grid.py`` (constants that kernels freeze) is kept beside the cache; a package that
    cannot be written to (numba then caches elsewhere) is left alone."""
    here = package or Path(__file__).resolve().parent
    sources = [*sorted(here.glob("_*_core.py")), here / "grid.py"]
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in sources if f.is_file())).hexdigest()
    cache = here / "__pycache__"
    stamp = cache / "fleetplan-kernels.sha256"
    try:
        if stamp.is_file() and stamp.read_text() == digest:
            return False
        stale = [*cache.glob("*.nbi"), *cache.glob("*.nbc")] if cache.is_dir() else []
        for f in stale:
            f.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError as exc:  # a read-only install: numba caches in the user's cache folder instead
        log.debug("numba's cache in %s left as it is: %s", cache, exc)
        return False
    return bool(stale)


def warm_up(registry: Registry | None = None, *, methods: Sequence[str] | None = None) -> float:
    """Plan tiny scenarios with ``methods`` (default: every method of ``registry``, itself by default the shipped
    planners); returns the seconds it took. ``auto`` warms its members."""
    from . import lns, prioritized, sipp
    from .auto import PORTFOLIO
    from .coordination import search
    from .methods import default_registry

    t0 = time.perf_counter()
    drop_stale_kernels()
    reg = registry or default_registry()
    names = [n for n in (methods or reg.names()) if n in reg]
    if "auto" in names:  # the portfolio has no kernels of its own: its members are what to warm
        names = [n for n in names if n != "auto"]
        names += [m.name for m in PORTFOLIO if m.name in reg and m.name not in names and m.name != "auto"]
    for tiny in tiny_cases():
        for name in names:
            try:
                if name == "lns":  # anytime until its limit: a few iterations reach every kernel
                    lns.solve(tiny, time_limit_s=_BOUNDED_S, seed=0, max_iterations=_LNS_ITERATIONS)
                else:
                    solve(tiny, method=name, time_limit_s=5.0, registry=reg)
            except FleetplanError as exc:  # a method that cannot take the tiny case is still warm
                log.debug("warm-up of %s: %s", name, exc)
    _warm_parallel()
    if registry is None and methods is None:
        prioritized.warm_up()
    if "coordination" in names or "auto" in names:
        search.warm_up()
    if "lns" in names:
        sipp.warm_up()  # LNS's MAPF-mode replanner (a tiny plan may be optimal at once: no replan)
        lns.warm_up()  # and the goal-based neighbourhood's kernel (a few iterations may never draw it)
    if registry is None and methods is None:
        _warm_repair_and_validation()
        _warm_plan_repair()
    return time.perf_counter() - t0


def repair_case() -> Scenario:
    """A corridor with one bay: prioritized planning fails in both orders, so ``lns`` from ``prioritized``
    runs its collision-tolerant repair (the soft space-time search a fleet-scale repair uses)."""
    grid = grid_from_rows(["@@@@@@@", "@@@.@@@", "@.....@", "@@@@@@@"])
    robots = (Robot("a", (1.5, 2.5), (4.5, 2.5), 0.35), Robot("b", (5.5, 2.5), (2.5, 2.5), 0.35))
    return Scenario("warm-up-repair", grid, robots, safety_margin=0.0, connectivity=4)


def _warm_repair_and_validation() -> None:
    """The kernels no tiny plan reaches: LNS2's soft search (a repair) and the validator's compiled broad phase
    (more than ``validate._SMALL_FLEET`` robots)."""
    from . import _validate_core, lns

    lns.solve(repair_case(), time_limit_s=_BOUNDED_S, seed=0, initial="prioritized", max_iterations=_LNS_ITERATIONS)
    lo = np.zeros((1, 2, 2))
    _validate_core.candidate_windows(lo, lo + 1.0, np.ones(2, dtype=np.bool_), np.empty((4, 3), dtype=np.int64))


def _warm_parallel() -> None:
    """The searches spread over the cores (one per robot, for fleets of ``PARALLEL_ROBOTS`` or more, which the
    tiny cases are not): the space-time heuristics and LaCAM's distance tables, on a 3×3 grid."""
    from . import _lacam_core, _spacetime_core
    from .grid import FREE, OUTSIDE, directions

    kind = np.full(25, OUTSIDE, dtype=np.uint8)
    kind.reshape(5, 5)[1:4, 1:4] = FREE
    out = np.empty((1, 27), dtype=np.int64)[:, :25]  # as the planner passes it: a slice of its (n, ncp + 2) block
    one = np.zeros(1, dtype=np.int64)
    _spacetime_core.backward_steps_many(kind, 5, directions(4), np.ones(8, dtype=np.int64), one + 12, one, out)
    nbr = np.zeros((1, 4), dtype=np.int32)
    deg, group = np.zeros(1, dtype=np.int32), np.zeros(1, dtype=np.int32)
    emask, free = np.zeros((1, 1), dtype=np.uint16), np.ones((1, 1), dtype=np.bool_)
    _lacam_core.bfs_all(nbr, deg, emask, free, group, np.zeros(1, dtype=np.int32), np.empty((1, 1), np.int32))


def _warm_plan_repair() -> None:
    """Plan repair's own kernels (:mod:`planner._trajectory_core`: the robots' states at t, the kept robots'
    trajectories from t and their reservations, filed in bulk) and D* Lite's repair of a search built before
    the event (as a fleet's are): a cell blocked on one robot's way, mid-move."""
    from .events import BlockCells
    from .replan import FleetState

    s = tiny_cases()[0]
    plan = solve(s, method="prioritized", time_limit_s=_BOUNDED_S)
    if plan.solved:
        fleet = FleetState(s, plan)
        fleet.prepare()
        fleet.repair(0.5, [BlockCells(((1, 4),))], time_limit_s=_BOUNDED_S)


def _warm_worker(_: int) -> None:
    warm_up()


def warm_executor(executor: ProcessExecutor) -> ProcessExecutor:
    """Start ``executor``'s workers and load the compiled planners in each, then mark it warm (``auto`` may ship
    whole planning runs to a warm executor)."""
    executor.run_in_every_worker(_warm_worker)
    executor.warm = True
    return executor


if __name__ == "__main__":  # make install: compile every kernel once, into numba's on-disk cache
    warm_up()
