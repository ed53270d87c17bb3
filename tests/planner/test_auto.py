"""Method auto: coordination where the fixed paths admit a schedule, hill climbing where they deadlock or the
robots are too many; the result names the method that ran and says why. And the corridor swap with one side
bay across all methods (issue 4)."""

from __future__ import annotations

import pytest

from planner import Status, load_scenario, solve, validate_plan
from planner.coordination import MAX_ROBOTS
from planner.instances import random_instance

from .helpers import scenario


@pytest.fixture(scope="module")
def corridor_bay():
    return load_scenario("static_maps/corridor-bay.json")


def test_the_corridor_swap_with_a_side_bay(corridor_bay):
    assert solve(corridor_bay, method="independent").status is Status.UNSOLVED
    coord = solve(corridor_bay, method="coordination")
    assert coord.status is Status.UNSOLVED and "deadlock" in coord.reason
    for method in ("prioritized", "hill-climbing", "auto", "lacam"):
        r = solve(corridor_bay, method=method, time_limit_s=10)
        assert r.solved, (method, r.reason)
        validate_plan(corridor_bay, r)
        # one robot ducks into the bay (row 2, col 2: centre (2.5, 2.5)) to let the other pass
        ducked = [
            t.robot_id for t in r.trajectories if any(abs(x - 2.5) < 1e-9 and abs(y - 2.5) < 1e-9 for x, y in t.xy)
        ]
        assert len(ducked) == 1, method
    r = solve(corridor_bay, method="auto", time_limit_s=10)
    assert r.method == "hill-climbing"
    assert r.diagnostics["auto"]["ran"] == "hill-climbing" and "deadlock" in r.diagnostics["auto"]["coordination"]
    assert r.note.startswith("auto chose hill-climbing: coordination found no schedule")
    assert r.to_dict()["note"] == r.note


def test_auto_keeps_the_fixed_paths_when_they_admit_a_schedule():
    s = scenario(["......", "......", "......"], [("a", (0, 1), (5, 1)), ("b", (2, 0), (2, 2))])
    r = solve(s, method="auto")
    assert r.solved and r.method == "coordination"
    assert r.diagnostics["auto"] == {
        "ran": "coordination",
        "why": "2 robots (coordination takes up to 10) and their fixed paths admit a schedule",
    }
    same = solve(s, method="coordination")
    assert r.metrics.performance_index == pytest.approx(same.metrics.performance_index)


def test_auto_goes_to_hill_climbing_beyond_the_coordination_limit():
    s = random_instance(load_scenario("static_maps/warehouse.json").grid, MAX_ROBOTS + 2, seed=1, method="auto")
    r = solve(s, time_limit_s=10)
    assert r.solved and r.method == "hill-climbing"
    assert f"{MAX_ROBOTS + 2} robots is more than coordination takes ({MAX_ROBOTS})" in r.note
    validate_plan(s, r)


def test_auto_reports_progress_over_the_whole_run(corridor_bay):
    from planner import SolveContext

    seen = []
    r = solve(corridor_bay, method="auto", time_limit_s=5, context=SolveContext(progress=lambda f, b: seen.append(f)))
    assert r.solved and seen and seen == sorted(seen) and 0.0 <= seen[0] and seen[-1] <= 1.0
