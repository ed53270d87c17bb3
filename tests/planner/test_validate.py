"""The independent validator: one test per failure mode, plus its exact geometry against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner import PlanResult, PlanViolation, Status, Trajectory, find_violations, validate_plan
from planner.geometry import closest_approach, segment_box_distance, segment_clearance

from .helpers import ascii_grid, scenario


def traj(rid, *samples, radius=0.35, speed=1.0):
    return Trajectory(rid, radius, speed, np.array(samples, dtype=float))


OPEN = ["....", "....", "....", "...."]


def test_a_safe_plan_passes():
    s = scenario(OPEN, [("a", (0, 0), (3, 0)), ("b", (0, 3), (3, 3))])
    validate_plan(s, [traj("a", [0, 0.5, 0.5], [3, 3.5, 0.5]), traj("b", [0, 0.5, 3.5], [3, 3.5, 3.5])])


def test_overlap_of_two_discs():
    s = scenario(OPEN, [("a", (0, 1), (3, 1)), ("b", (3, 1), (0, 1))])
    bad = [traj("a", [0, 0.5, 1.5], [3, 3.5, 1.5]), traj("b", [0, 3.5, 1.5], [3, 0.5, 1.5])]
    with pytest.raises(PlanViolation, match="discs overlap") as err:
        validate_plan(s, bad)
    assert set(err.value.robots) == {"a", "b"}
    assert err.value.time == pytest.approx(1.5 - 0.35)  # they first touch 0.7 m apart


def test_a_swap_that_discrete_checks_miss():
    # Diagonal crossing: at the samples (t = 0, 1) the robots are √2 m apart, in between they meet.
    s = scenario(OPEN, [("a", (0, 0), (1, 1)), ("b", (1, 0), (0, 1))])
    plan = [traj("a", [0, 0.5, 0.5], [1.5, 1.5, 1.5]), traj("b", [0, 1.5, 0.5], [1.5, 0.5, 1.5])]
    assert np.all(np.hypot(*(plan[0].xy - plan[1].xy).T) > 0.7)  # no sample is in collision
    with pytest.raises(PlanViolation, match="discs overlap") as err:
        validate_plan(s, plan)
    # x-gap 1 − 2t/1.5 reaches 0.7 m at t = 0.225 s: the first instant of contact
    assert err.value.time == pytest.approx(0.225)


def test_corner_cut_into_an_obstacle():
    rows = ["....", ".@..", "....", "...."]
    s = scenario(rows, [("a", (0, 1), (1, 0), 0.2)])
    # (0.5, 1.5) -> (1.5, 0.5) passes the corner of the obstacle cell (1, 1) at distance 0
    cut = [traj("a", [0, 0.5, 1.5], [2, 1.5, 0.5], radius=0.2)]
    with pytest.raises(PlanViolation, match="overlaps an occupied cell"):
        validate_plan(s, cut)
    around = [traj("a", [0, 0.5, 1.5], [1, 0.5, 0.5], [2, 1.5, 0.5], radius=0.2)]
    validate_plan(s, around)


def test_leaving_the_map():
    s = scenario(OPEN, [("a", (0, 0), (3, 0))])
    with pytest.raises(PlanViolation, match="leaves the map"):
        validate_plan(s, [traj("a", [0, 0.5, 0.5], [1, 0.3, 0.3], [5, 3.5, 0.5])])


def test_too_fast():
    s = scenario(OPEN, [("a", (0, 0), (3, 0))])
    with pytest.raises(PlanViolation, match="too fast") as err:
        validate_plan(s, [traj("a", [0, 0.5, 0.5], [2.9, 3.5, 0.5])])
    assert err.value.robots == ("a",)
    validate_plan(s, [traj("a", [0, 0.5, 0.5], [3 * (1 - 1e-7), 3.5, 0.5])])  # within the 1e-6 tolerance


def test_wrong_end_and_wrong_start():
    s = scenario(OPEN, [("a", (0, 0), (3, 0))])
    with pytest.raises(PlanViolation, match="not at its goal"):
        validate_plan(s, [traj("a", [0, 0.5, 0.5], [3, 2.5, 0.5])])
    with pytest.raises(PlanViolation, match="not at its start"):
        validate_plan(s, [traj("a", [0, 1.5, 0.5], [3, 3.5, 0.5])])
    with pytest.raises(PlanViolation, match="starts at t=1"):
        validate_plan(s, [traj("a", [1, 0.5, 0.5], [4, 3.5, 0.5])])


def test_time_not_increasing():
    s = scenario(OPEN, [("a", (0, 0), (3, 0))])
    with pytest.raises(PlanViolation, match="not strictly increasing"):
        validate_plan(s, [traj("a", [0, 0.5, 0.5], [2, 1.5, 0.5], [2, 2.5, 0.5], [4, 3.5, 0.5])])


def test_missing_extra_and_duplicate_robots():
    s = scenario(OPEN, [("a", (0, 0), (3, 0)), ("b", (0, 3), (3, 3))])
    a = traj("a", [0, 0.5, 0.5], [3, 3.5, 0.5])
    with pytest.raises(PlanViolation, match="b: has no trajectory"):
        validate_plan(s, [a])
    with pytest.raises(PlanViolation, match="not a robot of the scenario"):
        validate_plan(s, [a, traj("b", [0, 0.5, 3.5], [3, 3.5, 3.5]), traj("c", [0, 0, 0])])
    with pytest.raises(PlanViolation, match="more than one"):
        validate_plan(s, PlanResult(Status.SOLVED, "x", None, (a, a)))


def test_resting_at_the_goal_counts():
    # b arrives at its goal (1.5, 0.5) at t=2 and stays; a waits, then drives through it from t=2.5
    s = scenario(OPEN, [("a", (0, 0), (3, 0)), ("b", (1, 2), (1, 0))])
    plan = [
        traj("a", [0, 0.5, 0.5], [2.5, 0.5, 0.5], [5.5, 3.5, 0.5]),
        traj("b", [0, 1.5, 2.5], [2, 1.5, 0.5]),
    ]
    found = find_violations(s, plan)
    assert len(found) == 1 and found[0].time == pytest.approx(2.8)  # 0.7 m apart when a is at x = 0.8


# ------------------------------------------------------------------------------------------------ geometry
@given(st.integers(0, 2**32 - 1))
def test_segment_box_distance_matches_dense_sampling(seed):
    rng = np.random.default_rng(seed)
    p0, p1 = rng.uniform(-3, 3, (2, 50, 2))
    lo = rng.uniform(-2, 2, (50, 2))
    hi = lo + rng.uniform(0.01, 2, (50, 2))
    exact = segment_box_distance(p0, p1, lo, hi)
    u = np.linspace(0, 1, 2001)[:, None, None]
    pts = p0 + u * (p1 - p0)
    d = np.maximum(np.maximum(lo - pts, pts - hi), 0)
    sampled = np.hypot(d[..., 0], d[..., 1]).min(axis=0)
    assert np.all(exact <= sampled + 1e-12)
    np.testing.assert_allclose(exact, sampled, atol=5e-3)


def test_segment_clearance_sees_obstacles_and_border():
    g = ascii_grid("...", ".@.", "...")
    c = segment_clearance(g, [[0.5, 0.5], [0.5, 0.5]], [[2.5, 0.5], [0.5, 2.5]], search_radius=1.0)
    np.testing.assert_allclose(c, [0.5, 0.5])
    c = segment_clearance(g, [[0.5, 0.5]], [[2.5, 2.5]], search_radius=1.0)
    np.testing.assert_allclose(c, [0.0])


def test_closest_approach_of_linear_motions():
    d, u = closest_approach(np.array([[-1.0, 1.0]]), np.array([[1.0, 1.0]]))
    assert d[0] == pytest.approx(1.0) and u[0] == pytest.approx(0.5)
