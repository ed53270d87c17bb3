"""solve(): method lookup, limits, and the validator gate on every solved plan."""

from __future__ import annotations

import numpy as np
import pytest

from planner import InputError, MethodInfo, PlanResult, Registry, Status, Trajectory, default_registry, solve

from .helpers import scenario


def _two_robots():
    return scenario(["....", "....", "...."], [("a", (0, 1), (3, 1)), ("b", (3, 1), (0, 1))])


def test_unknown_method_is_an_input_error_naming_the_choices():
    with pytest.raises(InputError, match="unknown method 'nope'") as err:
        solve(_two_robots(), method="nope")
    assert err.value.field == "method" and "independent" in str(err.value)


def test_an_unsafe_plan_is_never_reported_as_solved():
    def reckless(s, *, time_limit_s, seed, context=None):
        trajs = [Trajectory(r.id, r.radius, r.speed, np.array([[0.0, *r.start], [3.0, *r.goal]])) for r in s.robots]
        return PlanResult.success(s, "reckless", trajs)

    reg = Registry()
    reg.add(MethodInfo("reckless", reckless, "drives through the other robot"))
    result = solve(_two_robots(), method="reckless", registry=reg)
    assert result.status is Status.UNSOLVED  # a bug in the planner proves nothing about the scenario
    assert "failed validation" in result.reason and "discs overlap" in result.reason
    assert result.trajectories == ()


def test_robot_limit_and_time_limit_are_checked():
    """Over a method's robot limit the scenario is still valid: solve() says ``unsolved`` with the limit (the
    CLI's exit 2); the registry's early check (the service's 422) raises with the limit in the message."""
    reg = Registry()
    reg.add(MethodInfo("one", default_registry().get("independent").planner, "one robot only", max_robots=1))
    r = solve(_two_robots(), method="one", registry=reg)
    assert r.status is Status.UNSOLVED
    assert r.reason == "not started: method 'one' takes at most 1 robots, the scenario has 2"
    with pytest.raises(InputError, match="at most 1 robots") as err:
        reg.check(_two_robots(), "one")
    assert err.value.field == "robots"
    with pytest.raises(InputError, match="positive"):
        solve(_two_robots(), method="independent", time_limit_s=0)


def test_independent_reports_the_collision_it_cannot_avoid():
    r = solve(_two_robots(), method="independent")
    assert r.status is Status.UNSOLVED and "a and b" in r.reason
    ok = solve(
        scenario(["....", "....", "...."], [("a", (0, 0), (3, 0)), ("b", (0, 2), (3, 2))]),
        method="independent",
    )
    assert ok.solved and ok.metrics.makespan == pytest.approx(3.0) and ok.metrics.total_idle_time == 0
    assert ok.metrics.planning_time_s > 0


def test_path_hints_replace_planning_for_fixed_path_methods():
    from planner import SolveContext

    s = scenario(["....", "....", "...."], [("a", (0, 0), (3, 0))])
    detour = np.array([[0.5, 0.5], [0.5, 2.5], [3.5, 2.5], [3.5, 0.5]])
    r = solve(s, method="independent", context=SolveContext(paths={"a": detour}))
    assert r.solved and r.metrics.makespan == pytest.approx(7.0)
    np.testing.assert_allclose(r.trajectories[0].xy, detour)
    wrong = np.array([[1.5, 0.5], [3.5, 0.5]])  # does not start at the robot's start: ignored
    r = solve(s, method="independent", context=SolveContext(paths={"a": wrong}))
    assert r.solved and r.metrics.makespan == pytest.approx(3.0)


def test_registered_names_match_the_planners_and_load_lazily():
    import subprocess
    import sys

    from planner import auto, independent, lacam, lns, prioritized, priority_search
    from planner import coordination as co

    modules = {"coordination": co, "prioritized": prioritized, "hill-climbing": priority_search, "lns": lns}
    modules.update({"auto": auto, "lacam": lacam, "independent": independent})
    assert default_registry().names() == list(modules)
    assert all(m.METHOD == name for name, m in modules.items())
    code = (
        "import sys, planner; planner.default_registry().names(); print('numba' in sys.modules, 'scipy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]
