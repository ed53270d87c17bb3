"""The coordination problem (Guo & Parker 2002): the diagram's lattice, its collision regions, the f_vp weights,
and the pairwise deadlock proof.

A pair whose 2-D diagram admits no monotone path from (0, 0) to (K_i, K_j) (e.g. two robots swapping the ends
of a corridor) proves that no schedule exists: :meth:`CoordinationProblem.deadlock` runs that test before any
search and names the pair and the place.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .. import _coordination_core as core
from ..collision import CollisionRegions, Lattice, PairRegion
from ..paths import RobotPath, plan_paths
from ..scenario import Scenario, Weights
from .diagnostics import CoordinationDiagnostics, RegionReport

__all__ = ["CoordinationOptions", "CoordinationProblem"]


@dataclass(frozen=True)
class CoordinationOptions:
    """Knobs of the coordination planner (the registered method uses the defaults).

    Attributes:
        step: sampling step Δs (m) of the fastest robot; None: half the smallest radius.
        max_nodes: node limit of one candidate's search (memory ≈ 44 + 2·N bytes a node).
        workers: worker processes when the planner picks its own executor; None: the cores (≤ 8).
        process_startup_s: start-up of fresh local worker processes until their first candidate runs (spawn,
            imports, loading the numba cache): measured 2.5-3.5 s on a busy 2-core machine.
        process_reserve_s: time kept before the deadline for collecting the candidates of worker processes.
    """

    step: float | None = None
    max_nodes: int = 10_000_000
    workers: int | None = None
    process_startup_s: float = 3.0
    process_reserve_s: float = 0.3


@dataclass(frozen=True, eq=False)
class CoordinationProblem:
    """The precomputed coordination diagram: lattice, collision regions and the f_vp weights.

    Build it with :meth:`from_scenario`; it is picklable (the candidates' worker processes receive it).
    """

    lattice: Lattice
    regions: CollisionRegions
    weights: Weights

    @classmethod
    def from_scenario(
        cls, scenario: Scenario, paths: Sequence[RobotPath] | None = None, *, step: float | None = None
    ) -> CoordinationProblem:
        """Regions of ``paths`` (default: ``plan_paths(scenario)``, which may raise NoPathError)."""
        paths = plan_paths(scenario) if paths is None else paths
        regions = CollisionRegions.from_scenario(scenario, paths, step=step)
        return cls(regions.lattice, regions, scenario.weights)

    @property
    def n_robots(self) -> int:
        return self.lattice.n_robots

    def idle_weights(self, owner: int) -> npt.NDArray[np.float64]:
        """``(N,)`` cost of one halted step of each robot short of its goal: (β2 + β3·[owner])·Δt."""
        _, b2, b3 = self.weights.beta
        w = np.full(self.n_robots, b2 * self.lattice.dt)
        if 0 <= owner < self.n_robots:
            w[owner] += b3 * self.lattice.dt
        return w

    def pair_costs(self, owner: int) -> list[tuple[PairRegion, npt.NDArray[np.float64]]]:
        """Every non-empty region with its exact 2-D idle cost-to-go table (see
        :func:`planner._coordination_core.pair_cost_to_go`) under ``owner``'s weights."""
        w = self.idle_weights(owner)
        k = self.lattice.steps
        out = []
        for r in self.regions.nonempty():
            c = core.pair_cost_to_go(
                int(k[r.i]), int(k[r.j]), int(r.lo[0]), int(r.lo[1]), r.mask, float(w[r.i]), float(w[r.j])
            )
            out.append((r, c))
        return out

    def step_cost(self, k: Sequence[int], moving: Sequence[bool], owner: int) -> float:
        """f_vp of one step from lattice point ``k`` with the robots ``moving`` (not the hot loop: for
        tests and baselines)."""
        b1 = self.weights.beta[0]
        w = self.idle_weights(owner)
        d2, idle = 0.0, 0.0
        for r, (kr, m) in enumerate(zip(k, moving, strict=True)):
            if kr >= self.lattice.steps[r]:
                continue
            if m:
                d2 += float(self.lattice.arcs[r][kr + 1] - self.lattice.arcs[r][kr]) ** 2
            else:
                idle += float(w[r])
        return b1 * math.sqrt(d2) + idle

    def deadlock(self) -> str | None:
        """A reason naming the pair and the place when some pair's 2-D diagram has no monotone path from
        (0, 0) to (K_i, K_j), which proves that no schedule exists; None otherwise."""
        for r, c in self.pair_costs(-1):
            if math.isinf(c[0, 0]):
                return _deadlock_reason(self, r)
        return None

    def diagnostics(self) -> CoordinationDiagnostics:
        """The problem's part of the diagnostics (everything but the search's candidates and schedule)."""
        lat, ids = self.lattice, self.lattice.robot_ids
        return CoordinationDiagnostics(
            robots=ids,
            dt=lat.dt,
            step_length={rid: float(lat.step_length[i]) for i, rid in enumerate(ids)},
            steps={rid: int(lat.steps[i]) for i, rid in enumerate(ids)},
            paths={rid: lat.paths[i] for i, rid in enumerate(ids)},
            regions=tuple(
                RegionReport((ids[r.i], ids[r.j]), (int(r.lo[0]), int(r.lo[1])), r.mask)
                for r in self.regions.nonempty()
            ),
            conflict_intervals={rid: tuple(self.regions.conflict_intervals(i)) for i, rid in enumerate(ids)},
        )


def _deadlock_reason(problem: CoordinationProblem, r: PairRegion) -> str:
    lat = problem.lattice
    a, b = lat.robot_ids[r.i], lat.robot_ids[r.j]
    ki, kj = int(lat.steps[r.i]), int(lat.steps[r.j])
    p_i, p_j = lat.points[r.i], lat.points[r.j]
    need = f"{r.threshold:.3g} m (radii + max(safety margin, step))"
    if r.contains(0, 0):
        d = float(np.hypot(*(p_i[0] - p_j[0])))
        return f"robots {a!r} and {b!r} start {d:.3g} m apart; the coordination diagram needs {need}"
    if r.contains(ki, kj):
        d = float(np.hypot(*(p_i[-1] - p_j[-1])))
        return f"robots {a!r} and {b!r} have goals {d:.3g} m apart; the coordination diagram needs {need}"
    wa, wb = _blocking_cells(r, ki, kj)
    where = 0.5 * (p_i[wa] + p_j[wb]).mean(axis=0)
    si, sj = lat.arcs[r.i][wa], lat.arcs[r.j][wb]
    rest = []
    if np.any(wb == kj):
        rest.append(f"{b!r} rests at its goal there")
    if np.any(wa == ki):
        rest.append(f"{a!r} rests at its goal there")
    tail = f"; {' and '.join(rest)}" if rest else ""
    return (
        f"deadlock: robots {a!r} and {b!r} cannot pass each other on their fixed paths near "
        f"({where[0]:.2f}, {where[1]:.2f}) ({a!r} at {si.min():.2f}-{si.max():.2f} m of its path, {b!r} at "
        f"{sj.min():.2f}-{sj.max():.2f} m): every order of passing collides{tail}"
    )


def _blocking_cells(r: PairRegion, ki: int, kj: int) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """The region cells next to the part of the pair's diagram reachable from (0, 0): the wall that
    cuts the origin off from the goal."""
    ca, cb = np.nonzero(core.forward_reach(int(r.lo[0]), int(r.lo[1]), r.mask))
    a = np.concatenate([ca + 1, ca, ca + 1])
    b = np.concatenate([cb, cb + 1, cb + 1])
    h, w = r.mask.shape
    ra, rb = a - r.lo[0], b - r.lo[1]
    ok = (a <= ki) & (b <= kj) & (ra >= 0) & (ra < h) & (rb >= 0) & (rb < w)
    ok[ok] = r.mask[ra[ok], rb[ok]]
    cells = np.unique(np.stack([a[ok], b[ok]], axis=1), axis=0)
    return cells[:, 0], cells[:, 1]
