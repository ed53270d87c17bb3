"""The physical bounds of every scenario and the planners' memory budgets (planner/limits.py, issue 22): a bad
number is a ScenarioError naming the field and the robot before any planner sees it, and a table over its
budget is an ``unsolved`` result naming the budget, never a MemoryError."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner import BudgetError, ScenarioError, scenario_from_dict, solve, validate_plan
from planner.events import EventError, event_from_dict
from planner.limits import MAX_SPEED_RATIO, MAX_TIME_LIMIT_S, MIN_RADIUS_FRACTION


def _doc(**robot) -> dict:
    return {
        "map": {"rows": ["......", "......", "......"]},
        "robots": [
            {"id": "a", "start": [0.5, 0.5], "goal": [5.5, 0.5], **robot},
            {"id": "b", "start": [5.5, 2.5], "goal": [0.5, 2.5]},
        ],
    }


@pytest.mark.parametrize(
    ("change", "field", "robot"),
    [
        ({"speed": 1e7}, "robots[0].speed", "a"),  # 250 bytes that asked for 273 GiB
        ({"speed": 1e-300}, "robots[0].speed", "a"),  # a numba TypingError on an internal file
        ({"speed": 1e300}, "robots[0].speed", "a"),
        ({"speed": 0.5 / MAX_SPEED_RATIO}, "robots[0].speed", "a"),  # within [1e-3, 1e3] m/s, but 200x slower
        ({"radius": 5e-324}, "robots[0].radius", "a"),
        ({"radius": 0.5 * MIN_RADIUS_FRACTION}, "robots[0].radius", "a"),
    ],
)
def test_a_robot_out_of_the_physical_bounds_is_named(change, field, robot):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(_doc(**change))
    assert (err.value.field, err.value.robot) == (field, robot)


def test_the_bounds_themselves_are_allowed():
    s = scenario_from_dict(_doc(speed=1.0 / MAX_SPEED_RATIO, radius=MIN_RADIUS_FRACTION))
    plan = solve(s, method="prioritized", time_limit_s=10)
    assert plan.solved
    validate_plan(s, plan)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"time_limit_s": math.nextafter(MAX_TIME_LIMIT_S, math.inf)}, "time_limit_s"),
        ({"safety_margin": 1e300}, "safety_margin"),
        ({"sensor_range": 1e300}, "sensor_range"),
        ({"map": {"rows": ["......"] * 3, "resolution": 1e-300}}, "map.resolution"),
        ({"map": {"rows": ["......"] * 3, "origin": [1e300, 0]}}, "map.origin"),
    ],
)
def test_scenario_numbers_out_of_the_physical_bounds_are_named(change, field):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict({**_doc(), **change})
    assert err.value.field == field


@pytest.mark.parametrize(
    ("event", "field"),
    [
        ({"kind": "block_cells", "cells": [[2**63, 0]]}, "e.cells[0]"),
        ({"kind": "free_cells", "cells": [[0, -1]]}, "e.cells[0]"),
        ({"kind": "delay", "robot": "a", "duration": 1e308}, "e.duration"),
        ({"kind": "add_robot", "robot": {"id": "c", "start": [1, 1], "goal": [2, 2], "speed": 1e300}}, "e.robot.speed"),
    ],
)
def test_events_out_of_bounds_are_named(event, field):
    with pytest.raises(EventError) as err:
        event_from_dict(event, where="e")
    assert err.value.field == field


def test_an_event_time_past_the_bound_is_refused():
    from planner.replan import FleetState

    s = scenario_from_dict(_doc())
    plan = solve(s, method="prioritized", time_limit_s=10)
    for t in (1e308, 2e6):
        with pytest.raises(Exception, match="must be a time in") as err:
            FleetState(s, plan).check(t, ())
        assert err.value.field == "t"


# ---------------------------------------------------------------------------------------------- budgets
def _corridor(n: int, slow: float) -> dict:
    return {
        "map": {"rows": ["." * n, "." * n]},
        "robots": [
            {"id": "a", "start": [0.5, 0.5], "goal": [n - 0.5, 0.5], "radius": 0.45},
            {"id": "b", "start": [n - 0.5, 1.5], "goal": [0.5, 1.5], "speed": slow, "radius": 0.45},
        ],
    }


@pytest.mark.parametrize(
    ("method", "module", "name"),
    [
        ("prioritized", "planner.prioritized.reservations", "MAX_LATTICE_STEPS"),
        ("hill-climbing", "planner.prioritized.reservations", "MAX_LATTICE_STEPS"),
        ("prioritized", "planner.prioritized.planner", "MAX_TABLE_CELLS"),
        ("lacam", "planner.lacam", "MAX_TABLE_CELLS"),
        ("lacam", "planner.lacam", "MAX_GRAPH_VERTICES"),
        ("coordination", "planner.collision", "MAX_DIAGRAM_SAMPLES"),
        ("coordination", "planner.collision", "MAX_REGION_CELLS"),
    ],
)
def test_a_table_over_its_budget_is_an_unsolved_result_naming_it(monkeypatch, method, module, name):
    import importlib

    s = scenario_from_dict({**_corridor(40, 0.05), "method": method})
    monkeypatch.setattr(importlib.import_module(module), name, 64)
    plan = solve(s, time_limit_s=10)
    assert plan.status.value == "unsolved" and "too large for this method" in plan.reason, plan.reason
    assert "planner/limits.py" in plan.reason


def test_auto_goes_on_without_the_members_over_their_budget(monkeypatch):
    import planner.prioritized.reservations as resv

    s = scenario_from_dict({**_corridor(40, 0.05), "method": "auto"})
    monkeypatch.setattr(resv, "MAX_LATTICE_STEPS", 64)
    plan = solve(s, time_limit_s=20)
    assert plan.solved and plan.method not in ("prioritized", "hill-climbing", "lns")
    validate_plan(s, plan)


def test_budget_error_says_what_how_much_and_where():
    e = BudgetError("a table", 1000, 10, hint="smaller")
    want = "a table would need 1,000 entries, more than this planner's budget of 10 (planner/limits.py); smaller"
    assert str(e) == want


def test_the_validators_time_blocks_find_the_same_first_violations(monkeypatch):
    """The pair check holds at most _POS_BUDGET positions at once (512 robots with their own sample times made
    4 GiB); in blocks it finds the same violations, first ones first."""
    import planner.validate as v
    from planner import Trajectory, find_violations

    rng = np.random.default_rng(3)
    doc = {"map": {"rows": ["." * 12] * 12}, "robots": []}
    trajs = []
    for i in range(12):
        start, goal = [0.5 + i, 0.5], [0.5 + (i * 7) % 12, 11.5]
        doc["robots"].append({"id": f"r{i}", "start": start, "goal": goal, "radius": 0.3})
        t = np.sort(rng.uniform(0, 20, 30))
        t[0] = 0.0
        xy = np.linspace(start, goal, 30)
        trajs.append(Trajectory(f"r{i}", 0.3, 10.0, np.column_stack([t, xy])))
    s = scenario_from_dict(doc)
    whole = [str(e) for e in find_violations(s, trajs)]
    monkeypatch.setattr(v, "_POS_BUDGET", 12 * v._WINDOW)  # a block of one window
    blocked = [str(e) for e in find_violations(s, trajs)]
    assert whole and blocked == whole
