"""The animation's time axis: batched trajectory evaluation, motion states, splicing, the clock."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from app.viz.timeline import MotionState, Playback, Segment, Timeline, TrajectoryBundle
from planner import Trajectory


def _trajs():
    a = Trajectory("a", 0.3, 1.0, np.array([[0, 0, 0], [2, 2, 0], [3, 2, 0], [4, 3, 0]], dtype=float))  # halts 2..3
    b = Trajectory("b", 0.3, 1.0, np.array([[0, 5, 5]], dtype=float))  # never moves
    return [a, b]


def test_bundle_positions_match_each_trajectory():
    bundle = TrajectoryBundle.from_trajectories(_trajs())
    np.testing.assert_allclose(bundle.positions(1.0), [[1, 0], [5, 5]])
    np.testing.assert_allclose(bundle.positions(2.5), [[2, 0], [5, 5]])
    np.testing.assert_allclose(bundle.positions(3.5), [[2.5, 0], [5, 5]])
    np.testing.assert_allclose(bundle.positions(99.0), [[3, 0], [5, 5]])
    np.testing.assert_allclose(bundle.positions(-1.0), [[0, 0], [5, 5]])
    assert bundle.end_time == 4.0


def test_motion_states():
    bundle = TrajectoryBundle.from_trajectories(_trajs())
    assert list(bundle.states(1.0)) == [MotionState.MOVING, MotionState.ARRIVED]
    assert list(bundle.states(2.5)) == [MotionState.HALTED, MotionState.ARRIVED]
    assert list(bundle.states(4.0)) == [MotionState.ARRIVED, MotionState.ARRIVED]


def test_a_static_bundle_holds_the_robots_and_knows_who_is_home():
    bundle = TrajectoryBundle.static([[1, 1], [2, 2]], goals=[[1, 1], [9, 9]])
    np.testing.assert_allclose(bundle.positions(7.0), [[1, 1], [2, 2]])
    assert list(bundle.states(7.0)) == [MotionState.ARRIVED, MotionState.HALTED]
    assert bundle.end_time == 0.0


def test_splicing_replaces_the_future_and_keeps_the_past():
    first = Segment(0.0, TrajectoryBundle.from_trajectories(_trajs()))
    tl = Timeline(first)
    later = Segment(1.5, TrajectoryBundle.static([[7, 7], [8, 8]]))
    tl.splice(later)
    assert tl.at(1.0) is first and tl.at(1.5) is later and tl.current is later
    np.testing.assert_allclose(tl.positions(1.0), [[1, 0], [5, 5]])
    np.testing.assert_allclose(tl.positions(2.0), [[7, 7], [8, 8]])
    again = Segment(1.0, TrajectoryBundle.static([[0, 1], [0, 2]]))
    tl.splice(again)
    assert tl.segments == [first, again]
    assert tl.end == 1.0


def test_playback_speed_hold_and_loop():
    c = Playback(speed=2.0)
    assert c.advance(0.5, end=10.0) == 1.0
    c.hold = 1.5
    assert c.advance(1.0, end=10.0) == 1.5  # waits at the splice time
    c.hold = None
    assert c.advance(10.0, end=10.0) == 10.0  # stops at the end
    c.loop = True
    assert c.advance(0.1, end=10.0) == 0.0
    c.playing = False
    assert c.advance(5.0, end=10.0) == 0.0


@given(
    steps=st.lists(st.tuples(st.floats(0.01, 3.0), st.floats(-2, 2), st.floats(-2, 2)), min_size=0, max_size=8),
    t=st.floats(-1.0, 30.0),
)
def test_bundle_evaluation_equals_trajectory_interpolation(steps, t):
    rows = [[0.0, 0.0, 0.0]]
    for dt, dx, dy in steps:
        rows.append([rows[-1][0] + dt, rows[-1][1] + dx, rows[-1][2] + dy])
    trajs = [Trajectory("x", 0.3, 10.0, np.array(rows)), *_trajs()]
    bundle = TrajectoryBundle.from_trajectories(trajs)
    expected = np.array([tr.position_at(t) for tr in trajs])
    np.testing.assert_allclose(bundle.positions(t), expected, atol=1e-9)


def test_an_empty_bundle():
    b = TrajectoryBundle.static(np.zeros((0, 2)))
    assert b.positions(1.0).shape == (0, 2) and b.states(1.0).shape == (0,)
    assert b.end_time == pytest.approx(0.0)


def test_trails_are_the_routes_driven_before_the_current_plan():
    first = Segment(0.0, TrajectoryBundle.from_trajectories(_trajs()))
    tl = Timeline(first)
    assert [len(t) for t in tl.trails(first)] == [0, 0]
    second = Segment(2.5, TrajectoryBundle.static([[2, 0], [5, 5]]))
    tl.splice(second)
    third = Segment(4.0, TrajectoryBundle.static([[2, 0], [5, 5]]))
    tl.splice(third)
    a, b = tl.trails(third)
    np.testing.assert_allclose(a, [[0, 0], [2, 0], [2, 0], [2, 0], [2, 0]])  # drove to (2, 0), then waited
    np.testing.assert_allclose(b[[0, -1]], [[5, 5], [5, 5]])
    np.testing.assert_allclose(tl.trails(second)[0], [[0, 0], [2, 0], [2, 0]])
