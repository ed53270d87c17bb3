"""Collision regions: the lattice sampling, the regions against brute force, and their exposed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from planner import plan_paths
from planner.collision import CollisionRegions, Lattice, default_step
from planner.coordination import CoordinationProblem

from .helpers import scenario

OPEN = ["........", "........", "........", "........", "........"]


def _crossing(radius=0.3, **kw):
    # a: along row 2 from x=0.5 to x=7.5 (7 m); b: up column 2 from y=0.5 to y=4.5 (4 m); they cross at (2.5, 2.5)
    return scenario(OPEN, [("a", (0, 2), (7, 2), radius), ("b", (2, 0), (2, 4), radius)], **kw)


def test_lattice_steps_and_arcs():
    s = scenario(OPEN, [("a", (0, 2), (7, 2), 0.3, 1.0), ("b", (2, 0), (2, 4), 0.3, 0.5)])
    lat = Lattice.from_paths(plan_paths(s), step=0.2)
    assert lat.dt == pytest.approx(0.2)  # the fastest robot advances the step per time step
    assert lat.step_length.tolist() == pytest.approx([0.2, 0.1])
    assert lat.steps.tolist() == [35, 40]  # 7 m / 0.2 m and 4 m / 0.1 m: no extra empty step for round-off
    assert lat.arcs[0][-1] == 7.0 and lat.arcs[1][-1] == 4.0
    assert lat.points[0][0].tolist() == [0.5, 2.5] and lat.points[0][-1].tolist() == [7.5, 2.5]
    assert np.allclose(np.diff(lat.arcs[0]), 0.2)


def test_the_last_step_may_be_shorter():
    s = scenario(OPEN, [("a", (0, 2), (7, 2), 0.3)])
    lat = Lattice.from_paths(plan_paths(s), step=0.3)
    assert lat.steps[0] == 24  # ceil(7 / 0.3)
    assert np.diff(lat.arcs[0])[-1] == pytest.approx(7 - 23 * 0.3)


def test_default_step_is_half_the_smallest_radius():
    assert default_step([0.35, 0.2, 0.5]) == 0.1
    s = _crossing()
    assert Lattice.from_paths(plan_paths(s)).step_length.max() == pytest.approx(0.15)


def test_crossing_region_is_the_disc_of_the_threshold():
    s = _crossing(radius=0.2, safety_margin=0.25)
    regions = CollisionRegions.from_scenario(s, plan_paths(s), step=0.2)
    # r_a + r_b + max(margin 0.25, (0.2 + 0.2) / 2) = 0.65 m; both reach the crossing at k = 10, so the region
    # is {(k_a, k_b): (k_a − 10)² + (k_b − 10)² ≤ 10} (0.65 / 0.2 = 3.25, and 3.25² = 10.56)
    assert regions.threshold(0, 1) == pytest.approx(0.65)
    ka, kb = np.meshgrid(np.arange(36), np.arange(21), indexing="ij")
    expected = (ka - 10) ** 2 + (kb - 10) ** 2 <= 10
    lo, mask = regions.region(0, 1)
    got = np.zeros_like(expected)
    got[lo[0] : lo[0] + mask.shape[0], lo[1] : lo[1] + mask.shape[1]] = mask
    assert np.array_equal(got, expected)
    r = regions.pair(0, 1)
    assert r.lo.tolist() == [7, 7] and r.hi.tolist() == [14, 14]
    assert r.contains(10, 10) and r.contains(8, 8) and not r.contains(7, 7) and not r.contains(0, 0)
    assert not regions.is_free([10, 10]) and regions.is_free([0, 0])
    # seen from b, the box and the mask are transposed
    rb = regions.pair(1, 0)
    assert rb.lo.tolist() == [7, 7] and np.array_equal(rb.mask, r.mask.T)


def test_resting_at_the_goal_and_waiting_at_the_start_are_in_the_regions():
    # b waits at (5.5, 1.5) and rests at (2.5, 1.5), both 1 m beside a's path along row 2
    s = scenario(OPEN, [("a", (0, 2), (7, 2), 0.45), ("b", (5, 1), (2, 1), 0.45)])
    regions = CollisionRegions.from_scenario(s, plan_paths(s), step=0.2)
    lat, r = regions.lattice, regions.pair(0, 1)
    assert regions.threshold(0, 1) == pytest.approx(1.1)  # 0.9 + (0.2 + 0.2) / 2
    xs = lat.points[0][:, 0]
    k_a = range(int(lat.steps[0]) + 1)
    want_start = np.flatnonzero(np.hypot(xs - 5.5, 1.0) < 1.1).tolist()
    want_goal = np.flatnonzero(np.hypot(xs - 2.5, 1.0) < 1.1).tolist()
    assert want_start == list(range(23, 28)) and want_goal == list(range(8, 13))  # |dx| < 0.458 m
    assert [k for k in k_a if r.contains(k, 0)] == want_start
    assert [k for k in k_a if r.contains(k, int(lat.steps[1]))] == want_goal


def _regions_json(s, regions):
    """The regions as the coordination diagnostics' JSON form carries them."""
    return CoordinationProblem(regions.lattice, regions, s.weights).diagnostics().to_json()["regions"]


def test_far_apart_paths_have_empty_regions_and_no_conflicts():
    s = scenario(OPEN, [("a", (0, 0), (7, 0)), ("b", (0, 4), (7, 4))])
    regions = CollisionRegions.from_scenario(s, plan_paths(s))
    assert regions.pair(0, 1).is_empty and regions.nonempty() == []
    assert regions.conflict_intervals(0) == [] and _regions_json(s, regions) == []
    assert regions.is_free([0, 0])


def test_conflict_intervals_and_diagnostics_form():
    s = _crossing(radius=0.2, safety_margin=0.25)
    regions = CollisionRegions.from_scenario(s, plan_paths(s), step=0.2)
    # a's samples k = 7..13 lie in the region: arc lengths 1.4 .. 2.6 m
    assert regions.conflict_intervals(0) == [pytest.approx((1.4, 2.6))]
    assert regions.conflict_intervals(1) == [pytest.approx((1.4, 2.6))]
    (d,) = _regions_json(s, regions)
    assert d["robots"] == ["a", "b"] and d["lo"] == [7, 7]
    assert len(d["mask"]) == 7 and {len(row) for row in d["mask"]} == {7}
    assert d["mask"][0] == "0011100" and d["mask"][3] == "1111111"


@given(
    seed=st.integers(0, 10_000),
    n=st.integers(2, 3),
    step=st.sampled_from([0.1, 0.25, 0.5]),
)
def test_regions_equal_brute_force_distances(seed, n, step):
    rng = np.random.default_rng(seed)
    cells = rng.choice(8 * 5, size=2 * n, replace=False)
    robots = [(f"r{i}", divmod(int(cells[2 * i]), 5), divmod(int(cells[2 * i + 1]), 5)) for i in range(n)]
    s = scenario(OPEN, robots)
    regions = CollisionRegions.from_scenario(s, plan_paths(s), step=step)
    lat = regions.lattice
    for i in range(n):
        for j in range(i + 1, n):
            d = np.linalg.norm(lat.points[i][:, None, :] - lat.points[j][None, :, :], axis=-1)
            want = d < regions.threshold(i, j)
            got = np.zeros_like(want)
            lo, mask = regions.region(i, j)
            got[lo[0] : lo[0] + mask.shape[0], lo[1] : lo[1] + mask.shape[1]] = mask
            assert np.array_equal(got, want)
