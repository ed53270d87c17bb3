"""Pruning priority orders that cannot beat a bound: a running lower bound of the objective."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .. import _spacetime_core as core
from ..scenario import Scenario
from .lattice import LatticePath, Objective

__all__ = ["Bounder"]


class Bounder:
    """A running lower bound of Γ or the sum of costs while robots are planned one by one (no robot can
    arrive before its shortest time alone, and idle time only grows).

    Args:
        scenario: the problem (weights and speeds).
        time_step: τ (s).
        lower_bounds: ``(N,)`` each robot's shortest arrival alone, in steps.
        bound: ``(objective, value)`` to beat.
    """

    def __init__(
        self,
        scenario: Scenario,
        time_step: float,
        lower_bounds: npt.NDArray[np.int64],
        bound: tuple[Objective | str, float],
    ) -> None:
        self.kind, self.value = Objective.parse(bound[0]), bound[1]
        self.scenario, self.time_step, self.lower_bounds = scenario, time_step, lower_bounds
        tau = time_step
        self.rest = float(lower_bounds.sum()) * tau
        self.soc = 0.0
        self.makespan = float(lower_bounds.max()) * tau
        self.idle = 0.0

    def max_arrival(self, i: int) -> int:
        """The latest arrival step of robot ``i`` that could still beat the bound."""
        p = self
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
        p = self
        t = path.arrival * p.time_step
        self.rest -= float(p.lower_bounds[i]) * p.time_step
        self.soc += t
        self.makespan = max(self.makespan, t)
        self.idle += max(t - path.length / p.scenario.robots[i].speed, 0.0)
        if self.kind is Objective.SOC:
            return self.soc + self.rest >= self.value - 1e-9
        return p.scenario.weights.performance_index(self.makespan, self.idle) >= self.value - 1e-9
