"""Every registered method on seeded random scenarios: a solved plan passes the validator, anything else says
why; never an unsafe plan, never an exception."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from planner import GridMap, InputError, Status, default_registry, find_violations, solve
from planner.instances import lower_bounds, random_instance

METHODS = default_registry().names()


@pytest.mark.parametrize("method", METHODS)
@settings(max_examples=20)
@given(
    seed=st.integers(0, 2**31 - 1),
    size=st.tuples(st.integers(5, 14), st.integers(5, 14)),
    density=st.floats(0.0, 0.25),
    robots=st.integers(1, 4),
    connectivity=st.sampled_from([4, 8]),
)
def test_every_plan_is_safe_or_explained(method, seed, size, density, robots, connectivity):
    rng = np.random.default_rng(seed)
    grid = GridMap(rng.random(size) < density, float(rng.choice([0.5, 1.0])))
    try:
        s = random_instance(
            grid, robots, seed, connectivity=connectivity, safety_margin=0.0 if connectivity == 4 else 0.05
        )
    except InputError:
        s = None
    assume(s is not None)  # the random map has room for these robots
    r = solve(s, method=method, time_limit_s=2.0)
    assert "validation_error" not in r.diagnostics, r.diagnostics.get("validation_error")
    if r.status is Status.SOLVED:
        assert find_violations(s, r) == []
        lb = lower_bounds(s)
        assert r.metrics.sum_of_costs >= lb.soc - 1e-6 and r.metrics.makespan >= lb.makespan - 1e-6
        assert r.metrics.performance_index == pytest.approx(
            s.weights.gamma[0] * r.metrics.makespan + s.weights.gamma[1] * r.metrics.total_idle_time
        )
    else:
        assert r.reason and not r.trajectories
