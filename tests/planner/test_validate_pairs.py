"""The validator's pairwise check (broad phase + exact narrow phase) against a brute-force reference."""

from __future__ import annotations

from types import SimpleNamespace
from unittest import mock

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner import Robot, Scenario, Trajectory, find_violations, grid_from_rows
from planner import validate as V
from planner.geometry import closest_approach


def brute_pairs(robots, trajs, mask=None) -> dict[tuple[int, int], float]:
    """Every overlapping pair (i < j) and its earliest contact time: each pair on every interval of the
    global sample times, one pair at a time."""
    times = np.unique(np.concatenate([t.times for t in trajs] + [np.zeros(1)]))
    if len(times) == 1:
        times = np.array([0.0, 0.0])
    found = {}
    for i in range(len(trajs)):
        for j in range(i + 1, len(trajs)):
            if mask is not None and not (mask[i] or mask[j]):
                continue
            d = trajs[i].position_at(times) - trajs[j].position_at(times)
            dist, _ = closest_approach(d[:-1], d[1:])
            r = robots[i].radius + robots[j].radius
            bad = np.flatnonzero(dist < r - V.DIST_TOL)
            if bad.size:
                k = int(bad[0])
                e = d[k + 1] - d[k]
                a, b, c = e @ e, 2 * d[k] @ e, d[k] @ d[k] - r * r
                u = 0.0 if c <= 0 or a == 0 else (-b - np.sqrt(max(b * b - 4 * a * c, 0.0))) / (2 * a)
                found[(i, j)] = times[k] + min(max(u, 0.0), 1.0) * (times[k + 1] - times[k])
    return found


def checked(robots, trajs, mask=None) -> dict[tuple[int, int], float]:
    ids = {r.id: k for k, r in enumerate(robots)}
    s = SimpleNamespace(robots=tuple(robots))  # the pairwise check reads only the robots (random ones: off any map)
    out = {}
    for v in V._check_pairs(s, trajs, mask):
        assert "discs overlap" in str(v)
        out[tuple(sorted(ids[r] for r in v.robots))] = v.time
    return out


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 60),
    side=st.floats(3.0, 60.0),
    grid_times=st.booleans(),
    use_mask=st.booleans(),
    chunk=st.sampled_from([V._PAIR_CHUNK, 500, 7]),
)
def test_the_broad_phase_finds_what_brute_force_finds(seed, n, side, grid_times, use_mask, chunk):
    rng = np.random.default_rng(seed)
    robots, trajs = [], []
    for k in range(n):
        m = int(rng.integers(1, 30))
        dt = rng.uniform(0.05, 2.0, m - 1)
        if grid_times:  # shared sample times, as in MAPF plans
            dt = np.round(dt * 2) / 2
        t = np.concatenate([[0.0], np.cumsum(dt)])
        assume(np.all(np.diff(t) > 0))
        xy = np.cumsum(rng.normal(0, 1.5, (m, 2)), axis=0) + rng.uniform(0, side, 2)
        radius = float(rng.uniform(0.05, 0.6))
        robots.append(Robot(f"r{k}", tuple(xy[0]), tuple(xy[-1]), radius, 1.0))
        trajs.append(Trajectory(f"r{k}", radius, 1.0, np.column_stack([t, xy])))
    mask = rng.random(n) < 0.3 if use_mask else None
    with mock.patch.object(V, "_PAIR_CHUNK", chunk):
        got = checked(robots, trajs, mask)
    want = brute_pairs(robots, trajs, mask)
    assert got.keys() == want.keys()
    for key, t in want.items():
        assert got[key] == pytest.approx(t, abs=1e-9)


def test_a_single_instant():
    robots = [Robot(f"r{k}", (k * 0.5, 0.0), (k * 0.5, 0.0), 0.3) for k in range(4)]
    trajs = [Trajectory(r.id, 0.3, 1.0, np.array([[0.0, *r.start]])) for r in robots]
    assert checked(robots, trajs) == brute_pairs(robots, trajs) == {(0, 1): 0.0, (1, 2): 0.0, (2, 3): 0.0}


def test_a_fleet_far_apart_but_for_one_near_miss_and_one_overlap():
    # 100 robots resting 6 m apart; two lanes between their rows: in one a robot passes a resting one with
    # 1 µm to spare (their boxes overlap: the narrow phase must clear it), in the other two robots meet.
    grid = grid_from_rows(["." * 60] * 60)
    robots, trajs = [], []
    for a in range(10):
        for b in range(10):
            xy = (5.0 + 6 * a, 5.0 + 6 * b)
            robots.append(Robot(f"s{a}-{b}", xy, xy, 0.4))
            trajs.append(Trajectory(robots[-1].id, 0.4, 1.0, np.array([[0.0, *xy]])))
    t = np.arange(50.0)

    def mover(rid, x0, x1, y):
        robots.append(Robot(rid, (x0, y), (x1, y), 0.4))
        trajs.append(Trajectory(rid, 0.4, 1.0, np.column_stack([t, np.linspace(x0, x1, 50), np.full(50, y)])))

    mover("p", 1.0, 50.0, 8.0)
    robots.append(Robot("q", (25.0, 8.8 + 1e-6), (25.0, 8.8 + 1e-6), 0.4))
    trajs.append(Trajectory("q", 0.4, 1.0, np.array([[0.0, 25.0, 8.8 + 1e-6]])))
    mover("c", 1.0, 50.0, 14.0)
    mover("d", 50.0, 1.0, 14.5)
    s = Scenario("fleet", grid, tuple(robots))
    found = find_violations(s, trajs)
    assert [v.robots for v in found] == [("c", "d")]
    assert found[0].time == pytest.approx(24.5 - np.sqrt(0.8**2 - 0.5**2) / 2)
    assert "closest centre distance 0.5 m < 0.8 m" in str(found[0])
    assert find_violations(s, trajs, only={"p", "q"}) == []
    assert [v.robots for v in find_violations(s, trajs, only={"d"})] == [("c", "d")]
    trajs[-3] = Trajectory("q", 0.4, 1.0, np.array([[0.0, 25.0, 8.8 - 1e-6]]))  # now 1 µm too close
    robots[-3] = Robot("q", (25.0, 8.8 - 1e-6), (25.0, 8.8 - 1e-6), 0.4)
    found = find_violations(Scenario("fleet", grid, tuple(robots)), trajs)
    assert [v.robots for v in found] == [("p", "q"), ("c", "d")]
    assert found[0].time == pytest.approx(24.0, abs=0.01)


def test_the_fleet_wide_map_check_keeps_each_robots_own_radius():
    # One call for all robots uses the largest radius as search radius: the small robot 0.3 m from the wall
    # is clear, the large one as close is not.
    grid = grid_from_rows(["....@", "....."])
    small = Robot("small", (3.7, 0.5), (3.7, 0.5), 0.25)
    large = Robot("large", (0.5, 1.5), (3.7, 1.5), 0.45)
    trajs = [
        Trajectory("small", 0.25, 1.0, np.array([[0.0, 3.7, 0.5]])),
        Trajectory("large", 0.45, 1.0, np.array([[0.0, 0.5, 1.5], [2.0, 2.5, 1.5], [3.5, 3.7, 0.8], [5.0, 3.7, 1.5]])),
    ]
    s = Scenario("static", grid, (small, large), safety_margin=0.0)
    found = V._check_static(s, trajs, None)
    assert [(v.robots, v.time) for v in found] == [(("large",), 2.0)]
    assert "clearance 0.3 m" in str(found[0])
    assert V._check_static(s, trajs, np.array([True, False])) == []
