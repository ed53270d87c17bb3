"""Terrain and turning weights in the space-time search: with nobody in the way every method's path costs
exactly D* Lite's f_pp (docs/conventions.md), Γ stays the time objective, and the time-only search is
untouched (MAPF mode exactly unit cost)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from planner import CostGrid, Scenario, Weights, default_registry, load_scenario, solve
from planner.paths import plan_paths
from planner.prioritized import PrioritizedPlanner, warm_up

from .helpers import scenario

HILLS = Path(__file__).resolve().parents[2] / "static_maps" / "hills.json"
OPEN = ["........", "........", "........", "........", "........"]


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()


def _fpp(s: Scenario, plan) -> float:
    """f_pp of the (single) robot's driven cell path."""
    robot = s.robots[0]
    cells = s.grid.world_to_cell(plan.trajectories[0].xy)
    return CostGrid.of_scenario(s, s.clearance(robot)).path_cost(cells)


def _dstar_fpp(s: Scenario) -> float:
    return plan_paths(s)[0].grid_path.cost


#: methods whose search does not price f_pp's slope and turn terms yet (each an exact expectation, xfail-strict:
#: it turns into a failure the day the method honours them)
TERRAIN_GAPS: dict[str, str] = {}
METHODS = [
    pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=TERRAIN_GAPS[m])) if m in TERRAIN_GAPS else m
    for m in default_registry().names()
]


@pytest.mark.parametrize("rover", [0, 1])
@pytest.mark.parametrize("name", METHODS)
def test_one_robot_on_the_hills_every_method_drives_the_dstar_cost(rover, name):
    hills = load_scenario(HILLS)
    one = hills.replace(robots=(hills.robots[rover],))
    plan = solve(one, method=name, time_limit_s=30.0)
    assert plan.solved, (name, plan.reason)
    assert _fpp(one, plan) == pytest.approx(_dstar_fpp(one), rel=1e-9), name


def test_the_hills_detour_is_dearer_in_time_but_cheaper_in_fpp():
    """The space-time path goes round the hill: longer than the straight line, and f_pp lower than the
    straight line's; Γ is still the arrival time of the robot."""
    hills = load_scenario(HILLS)
    one = hills.replace(robots=(hills.robots[0],))
    plan = solve(one, method="prioritized", time_limit_s=30.0)
    flat = one.replace(weights=Weights(alpha=(1.0, 0.0, 0.0)))
    straight = solve(flat, method="prioritized", time_limit_s=30.0)
    assert plan.trajectories[0].length > straight.trajectories[0].length + 1.0
    assert _fpp(one, plan) < _fpp(one, straight)
    t = plan.trajectories[0]
    assert plan.metrics.performance_index == pytest.approx(t.arrival_time + t.idle_time)  # Γ: time, not f_pp


def test_turn_weight_one_robot_matches_dstar_with_headings():
    # a wall with a gap: turns cost 3 each, so the path keeps to as few turns as D* Lite's
    rows = ["........", "...@@...", "...@@...", "........", "........"]
    s = scenario(rows, [("a", (0, 0), (7, 4))], weights=Weights(alpha=(1.0, 0.0, 3.0)))
    want = _dstar_fpp(s)
    for name in ("prioritized", "hill-climbing"):
        plan = solve(s, method=name, time_limit_s=10.0)
        assert plan.solved
        assert _fpp(s, plan) == pytest.approx(want, rel=1e-9), name


def test_weighted_search_plans_two_robots_safely_around_each_other():
    s = scenario(OPEN, [("a", (0, 2), (7, 2)), ("b", (7, 2), (0, 2))], weights=Weights(alpha=(1.0, 0.0, 2.0)))
    plan = solve(s, method="prioritized", time_limit_s=10.0)  # solve() validates it
    assert plan.solved
    assert PrioritizedPlanner(s).terrain_weighted


def test_without_slope_or_turn_weights_the_search_is_the_time_search():
    s = scenario(OPEN, [("a", (0, 0), (7, 4))], weights=Weights(alpha=(1.0, 5.0, 0.0)))  # flat: no slope
    assert not PrioritizedPlanner(s).terrain_weighted
    mapf = scenario(OPEN, [("a", (0, 0), (7, 4)), ("b", (7, 4), (0, 0))], connectivity=4, safety_margin=0.0)
    p = PrioritizedPlanner(mapf)
    assert not p.terrain_weighted
    res = p.plan_order(p.longest_first())
    # unit cost: each robot's arrival is its 4-connected distance (11) in whole steps, plus waits
    assert np.all(p.arrival_times(res) >= 11.0) and p.time_step == 1.0
