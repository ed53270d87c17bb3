"""The entry points of plan repair: a one-shot :func:`repair`, the scenario a repaired plan solves, and a
picklable :class:`RepairJob` for a planning service's worker processes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base import SolveContext
from ..events import BlockCells, Event, FreeCells, Sensed
from ..result import PlanResult
from ..scenario import Robot, Scenario
from .fleet import FleetState
from .states import _unchecked


def repair(
    scenario: Scenario,
    plan: PlanResult,
    t: float,
    events: Sequence[Event] = (),
    **options: Any,
) -> PlanResult:
    """One-shot :meth:`FleetState.repair` (``options``: ``time_limit_s``, ``seed``, ``context``,
    ``strategies``, ``park_unreachable``)."""
    kw = {k: options.pop(k) for k in ("strategies", "park_unreachable") if k in options}
    return FleetState(scenario, plan, **kw).repair(t, events, **options)


def scenario_after(scenario: Scenario, events: Sequence[Event], plan: PlanResult) -> Scenario:
    """The scenario a repaired ``plan`` solves (for a caller that only has the plan, e.g. from a worker
    process): the map with the events' cells applied, each robot from its trajectory's first to its last
    sample. A record, not re-checked (see :func:`_unchecked`)."""
    g = scenario.grid
    occ = np.array(g.occupancy, copy=True)
    for ev in events:
        if isinstance(ev, BlockCells | FreeCells | Sensed):
            cells = np.array(ev.cells, dtype=np.int64).reshape(-1, 2)
            occ[cells[:, 0], cells[:, 1]] = not isinstance(ev, FreeCells)
    robots = tuple(
        Robot(tr.robot_id, tuple(tr.xy[0]), tuple(tr.xy[-1]), tr.radius, tr.speed) for tr in plan.trajectories
    )
    return _unchecked(scenario.replace(hidden_obstacles=()), grid=g.with_occupancy(occ), robots=robots)


@dataclass(frozen=True, eq=False)
class RepairJob:
    """A repair to run elsewhere (a planning service's worker process): picklable, one call."""

    scenario: Scenario
    plan: PlanResult
    t: float
    events: tuple[Event, ...]

    def run(self, *, time_limit_s: float, seed: int | None = None, context: SolveContext | None = None) -> PlanResult:
        ctx = context or SolveContext()
        result = FleetState(self.scenario, self.plan).repair(
            self.t, self.events, time_limit_s=time_limit_s, seed=seed, context=ctx
        )
        ctx.report(1.0, result.metrics.performance_index if result.metrics else None)
        return result
