"""Random benchmark instances and lower bounds."""

from __future__ import annotations

import math

import pytest

from planner import InputError, load_scenario
from planner.instances import lower_bounds, random_instance

from .helpers import ascii_grid


def test_random_instances_are_valid_and_seeded():
    grid = load_scenario("static_maps/warehouse.json").grid
    a = random_instance(grid, 12, seed=7)
    assert a.n_robots == 12  # the Scenario constructor checked starts/goals (free, distinct, in the map)
    assert [r.start for r in a.robots] == [r.start for r in random_instance(grid, 12, seed=7).robots]
    assert [r.start for r in a.robots] != [r.start for r in random_instance(grid, 12, seed=8).robots]


def test_goals_are_reachable_in_a_split_map():
    grid = ascii_grid("...@...", "...@...", "...@...")
    s = random_instance(grid, 4, seed=1, radius=0.3, safety_margin=0.0)
    for r in s.robots:  # start and goal on the same side of the wall
        assert (r.start[0] < 3) == (r.goal[0] < 3)


def test_too_many_robots_is_an_input_error():
    with pytest.raises(InputError, match="only"):
        random_instance(ascii_grid("....", "...."), 5, seed=0, radius=0.3, safety_margin=0.0)


def test_lower_bounds_are_the_lone_shortest_paths():
    s = random_instance(ascii_grid(*["......"] * 4), 2, seed=3, radius=0.3, safety_margin=0.0)
    lb = lower_bounds(s)
    direct = [math.dist(r.start, r.goal) for r in s.robots]
    assert lb.soc >= sum(direct) - 1e-9 and lb.makespan >= max(direct) - 1e-9
    assert lb.performance_index == pytest.approx(s.weights.gamma[0] * lb.makespan)


def test_starts_and_goals_are_three_radii_apart():
    s = load_scenario("static_maps/crossing.json")
    inst = random_instance(s.grid, 10, seed=4, radius=0.3)
    for key in ("start", "goal"):
        pts = [getattr(r, key) for r in inst.robots]
        gaps = [math.dist(a, b) for i, a in enumerate(pts) for b in pts[i + 1 :]]
        assert min(gaps) >= 3 * 0.3 - 1e-9
