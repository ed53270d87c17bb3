"""Execution against the true map (planner.simulate): sensing, repairs, lifelong tasks."""

from __future__ import annotations

import numpy as np
import pytest

from planner import InputError, Robot, Scenario, Status, validate_plan
from planner.simulate import random_tasks, simulate, simulate_lifelong

from .helpers import ascii_grid, cell_xy


def _hidden_wall():
    rows = ["." * 12] * 5
    robots = (Robot("a", cell_xy(0, 2), cell_xy(11, 2), 0.35),)
    return Scenario("sense", ascii_grid(*rows), robots, hidden_obstacles=((2, 7),), sensor_range=1.5)


def test_a_discovery_is_repaired_and_the_run_is_safe_on_the_true_map():
    s = _hidden_wall()
    run = simulate(s, method="prioritized")
    assert run.status is Status.SOLVED and run.replans == 1
    kinds = [e.kind for e in run.events]
    assert kinds == ["plan", "sensed", "repair"]
    sensed = run.events[1]
    assert sensed.data == {"robot": "a", "cells": [[2, 7]]}
    a = run.executed.trajectories[0]
    # the robot senses the cell 1.5 m away (its square starts at x = 7): at x <= 5.5 + one tick
    assert a.position_at(sensed.t)[0] <= 5.5 + 0.3
    np.testing.assert_allclose(a.samples[-1, 1:], cell_xy(11, 2))
    validate_plan(run.true_scenario, run.executed)
    assert run.true_scenario.grid.occupancy[2, 7]
    doc = run.to_dict()
    assert doc["status"] == "solved" and doc["replans"] == 1 and doc["events"][1]["kind"] == "sensed"


def test_a_robot_cut_off_by_a_hidden_wall_does_not_reach_its_goal():
    grid = ascii_grid("..........", "@@@@.@@@@@", "..........")
    robots = (Robot("a", (0.5, 0.5), (9.5, 2.5), 0.35),)
    run = simulate(Scenario("gap", grid, robots, hidden_obstacles=((1, 4),), sensor_range=1.2), method="prioritized")
    assert run.status is Status.UNSOLVED and "did not reach" in run.reason
    validate_plan(run.true_scenario, run.executed)  # where it waits is safe


def test_lifelong_tasks_are_taken_on_arrival():
    rows = ["." * 8] * 4
    robots = (Robot("a", cell_xy(0, 0), cell_xy(7, 0), 0.35), Robot("b", cell_xy(0, 3), cell_xy(7, 3), 0.35))
    s = Scenario("life", ascii_grid(*rows), robots)
    tasks = [cell_xy(0, 1), cell_xy(0, 2), cell_xy(5, 1), cell_xy(6, 2)]
    run = simulate_lifelong(s, tasks, duration_s=40.0, method="prioritized")
    assert run.status is Status.SOLVED
    assert run.tasks_completed == 6  # the two first goals and the four tasks
    assert run.throughput_per_min == pytest.approx(6 / (40.0 / 60.0))
    taken = [e.data["goal"] for e in run.events if e.kind == "task"]
    assert sorted(map(tuple, taken)) == sorted(tasks)
    validate_plan(run.true_scenario, run.executed)
    assert run.to_dict()["tasks_completed"] == 6


def test_random_tasks_are_seeded_and_bad_input_is_typed():
    s = _hidden_wall()
    assert random_tasks(s, 5, 3) == random_tasks(s, 5, 3) != random_tasks(s, 5, 4)
    with pytest.raises(InputError):
        random_tasks(s, 0, 1)
    with pytest.raises(InputError) as e:
        simulate_lifelong(s, [(99.0, 0.0)], duration_s=10.0)
    assert e.value.field == "tasks[0]"
