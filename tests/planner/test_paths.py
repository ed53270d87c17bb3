"""plan_paths: D* Lite per robot with exact endpoints, path hints, a shared grid per clearance, NoPathError
naming the robot; and constant-speed trajectories."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from planner import NoPathError, Robot, constant_speed_trajectory, plan_paths
from planner.paths import make_dstar

from .helpers import scenario


def test_paths_run_from_the_exact_start_through_cell_centres_to_the_exact_goal():
    s = scenario(["....."], [("a", (0, 0), (4, 0))])
    (p,) = plan_paths(s)
    assert p.robot.id == "a" and p.grid_path is not None
    assert p.points.tolist() == [[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [3.5, 0.5], [4.5, 0.5]]
    assert p.arclength.tolist() == [0.0, 1.0, 2.0, 3.0, 4.0] and p.length == 4.0
    assert p.point_at([0.25, 10.0]).tolist() == [[0.75, 0.5], [4.5, 0.5]]  # clamped past the end


def test_a_wall_is_a_no_path_error_naming_the_robot():
    s = scenario([".@.", ".@.", ".@."], [("a", (0, 0), (0, 2)), ("b", (0, 1), (2, 1))])
    with pytest.raises(NoPathError, match="robot 'b'") as err:
        plan_paths(s)
    assert err.value.robot == "b"


def test_a_hint_joining_start_and_goal_replaces_planning(caplog):
    s = scenario(["...", "...", "..."], [("a", (0, 0), (2, 0))])
    hint = [[0.5, 0.5], [1.5, 1.5], [2.5, 0.5]]
    (p,) = plan_paths(s, given={"a": hint})
    assert p.grid_path is None and p.points.tolist() == hint and p.length == pytest.approx(2 * np.sqrt(2))
    with caplog.at_level(logging.WARNING, logger="planner.paths"):
        (q,) = plan_paths(s, given={"a": [[0.5, 0.5], [1.5, 1.5]]})  # does not reach the goal: ignored
    assert q.grid_path is not None and q.length == 2.0 and "planning afresh" in caplog.text


def test_make_dstar_starts_and_ends_in_the_robots_cells():
    s = scenario(["....", "...."], [("a", (0, 1), (3, 0))])
    ds = make_dstar(s, s.robots[0])
    assert ds.start == (1, 0) and ds.goal == (0, 3)


def test_constant_speed_trajectory_waits_first_then_drives_at_cruise_speed():
    robot = Robot("a", (0.0, 0.0), (3.0, 4.0), 0.3, speed=2.0)
    t = constant_speed_trajectory(robot, [[0.0, 0.0], [3.0, 0.0], [3.0, 4.0]], t0=1.0)
    assert t.samples.tolist() == [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.5, 3.0, 0.0], [4.5, 3.0, 4.0]]
    assert (t.arrival_time, t.idle_time, t.length) == (4.5, 1.0, 7.0)
