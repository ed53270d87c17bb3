"""Pruning a priority order that cannot beat a bound: a running lower bound of Γ or the sum of costs while
robots are planned one by one."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from .. import _spacetime_core as core
from ..objective import Objective
from .lattice import LatticePath

if TYPE_CHECKING:
    from .planner import PrioritizedPlanner


class _Bounder:
    """A running lower bound of Γ or the sum of costs while robots are planned one by one (no robot can
    arrive before its shortest time alone, and idle time only grows)."""

    def __init__(self, planner: PrioritizedPlanner, bound: tuple[Objective | str, float]) -> None:
        self.kind, self.value = Objective.parse(bound[0]), bound[1]
        self._p = planner
        tau = planner.time_step
        self.rest = float(planner.lower_bounds.sum()) * tau
        self.soc = 0.0
        self.makespan = float(planner.lower_bounds.max()) * tau
        self.idle = 0.0

    def max_arrival(self, i: int) -> int:
        """The latest arrival step of robot ``i`` that could still beat the bound."""
        p = self._p
        tau = p.time_step
        if self.kind is Objective.SOC:
            slack = self.value - (self.soc + self.rest - float(p.lower_bounds[i]) * tau)
        else:
            g1, g2 = p.scenario.weights.gamma
            if g1 <= 0:
                return int(core.INF_STEPS)
            slack = (self.value - g2 * self.idle) / g1  # it would be the makespan
        steps = slack / tau - 1e-9
        return int(core.INF_STEPS) if steps >= core.INF_STEPS else max(-1, math.ceil(steps) - 1)

    def add(self, i: int, path: LatticePath) -> bool:
        """Account robot ``i``'s path; True when the objective can no longer drop below the bound."""
        p = self._p
        t = path.arrival * p.time_step
        self.rest -= float(p.lower_bounds[i]) * p.time_step
        self.soc += t
        self.makespan = max(self.makespan, t)
        self.idle += max(t - path.length / p.scenario.robots[i].speed, 0.0)
        if self.kind is Objective.SOC:
            return self.soc + self.rest >= self.value - 1e-9
        return p.scenario.weights.performance_index(self.makespan, self.idle) >= self.value - 1e-9
