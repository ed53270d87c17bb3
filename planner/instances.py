"""Benchmark instances: seeded random robot placements on a map, and lower bounds of plan quality.

Random instances put K robots on distinct free cells (free for the robot's clearance) with goals in the
same connected component of the inflated free space, so every robot has a path; the MovingAI instances come
from ``load_movingai_scenario``. The lower bounds (every robot alone on its shortest path at full speed) are
what a method's Γ and sum of costs are measured against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .errors import InputError
from .maps import GridMap
from .paths import plan_paths
from .scenario import Robot, Scenario, Weights

__all__ = ["LowerBounds", "lower_bounds", "random_instance"]


def random_instance(
    grid: GridMap,
    n_robots: int,
    seed: int,
    *,
    radius: float | None = None,
    speed: float = 1.0,
    safety_margin: float = 0.05,
    connectivity: int = 8,
    weights: Weights | None = None,
    name: str = "random",
    method: str = "auto",
    time_limit_s: float = 10.0,
) -> Scenario:
    """``n_robots`` robots with random starts and goals (cell centres) on ``grid``; deterministic in ``seed``.

    Starts are at least 3 radii apart (centre to centre), goals too, each goal reachable from its start for the
    robot's clearance.
    Raises InputError when the map has too little free space.
    """
    r = 0.35 * grid.resolution if radius is None else float(radius)
    free = ~grid.inflated(r + safety_margin)
    structure = np.ones((3, 3), dtype=bool) if connectivity == 8 else None
    labels, n_labels = ndimage.label(free, structure=structure)
    if n_labels == 0:
        raise InputError("the map has no free cell for a robot of this size", field="map")
    rng = np.random.default_rng(seed)
    sizes = np.bincount(labels.ravel())[1:]
    # Each robot needs its own start and goal cell in one component; fill components by size.
    cap = sizes // 2
    if cap.sum() < n_robots:
        raise InputError(f"only {int(cap.sum())} robots fit on this map with distinct starts and goals", field="robots")
    comp_of = rng.choice(np.repeat(np.arange(1, n_labels + 1), cap), size=n_robots, replace=False)
    # Starts (and goals) at least 3 radii apart, centre to centre: room for every method's safety margins.
    k = int(np.ceil(3 * r / grid.resolution))
    dr, dc = np.mgrid[-k : k + 1, -k : k + 1]
    near = np.hypot(dr, dc) * grid.resolution < 3 * r
    offsets = np.stack([dr[near], dc[near]], axis=1)
    taken = {"start": np.zeros(grid.shape, dtype=bool), "goal": np.zeros(grid.shape, dtype=bool)}
    orders = {c: rng.permutation(np.argwhere(labels == c)) for c in np.unique(comp_of)}
    starts: list[tuple[int, int]] = []
    goals: list[tuple[int, int]] = []
    for comp in comp_of:
        for kind, out in (("start", starts), ("goal", goals)):
            cell = _first_untaken(orders[comp], taken[kind], starts[len(goals)] if kind == "goal" else None)
            if cell is None:
                raise InputError(
                    f"only {len(goals)} robots fit on this map with starts and goals 3 radii apart", field="robots"
                )
            out.append(cell)
            nb = offsets + cell
            inside = (nb[:, 0] >= 0) & (nb[:, 0] < grid.shape[0]) & (nb[:, 1] >= 0) & (nb[:, 1] < grid.shape[1])
            taken[kind][nb[inside, 0], nb[inside, 1]] = True
    order = rng.permutation(n_robots)
    robots = tuple(
        Robot(
            f"r{i + 1}",
            tuple(float(v) for v in grid.cell_center(starts[j])),
            tuple(float(v) for v in grid.cell_center(goals[j])),
            r,
            speed,
        )
        for i, j in enumerate(order)
    )
    return Scenario(
        name=name,
        grid=grid,
        robots=robots,
        weights=weights or Weights(),
        safety_margin=safety_margin,
        method=method,
        time_limit_s=time_limit_s,
        seed=seed,
        connectivity=connectivity,
    )


def _first_untaken(cells: np.ndarray, taken: np.ndarray, other_than: tuple[int, int] | None) -> tuple[int, int] | None:
    for r, c in cells:
        if not taken[r, c] and (int(r), int(c)) != other_than:
            return (int(r), int(c))
    return None


@dataclass(frozen=True)
class LowerBounds:
    """Every robot alone on its shortest path at full speed (s): ``soc`` = Σ T_i, ``makespan`` = max T_i,
    ``performance_index`` = γ1·makespan (no idling)."""

    soc: float
    makespan: float
    performance_index: float


def lower_bounds(scenario: Scenario) -> LowerBounds:
    """Lower bounds of sum of costs, makespan and Γ from each robot's own D* Lite path (with α = (1, 0, 0),
    the metric shortest path)."""
    flat = scenario.replace(weights=Weights(rho=scenario.weights.rho, gamma=scenario.weights.gamma))
    times = [p.length / p.robot.speed for p in plan_paths(flat)]
    makespan = max(times, default=0.0)
    return LowerBounds(float(sum(times)), makespan, scenario.weights.gamma[0] * makespan)
