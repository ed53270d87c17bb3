"""PlanResult, Trajectory and Metrics: exact arrival and idle times, the plan JSON both ways, jsonable forms."""

from __future__ import annotations

import enum
import math

import numpy as np
import pytest

from planner import InputError, PlanResult, Status, Trajectory
from planner.result import compute_metrics, to_jsonable
from planner.scenario import Weights

from .helpers import scenario


def _halting():
    # drives 1 m in 1 s, halts 2 s, drives 1 m in 1 s, then rests: arrival 4 s, idle 2 s
    return Trajectory("a", 0.35, 1.0, np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [3.0, 1.0, 0.0], [4.0, 2.0, 0.0]]))


def test_trajectory_times_are_exact():
    t = _halting()
    assert (t.arrival_time, t.idle_time, t.length) == (4.0, 2.0, 2.0)
    assert t.position_at([0.5, 2.0, 9.0]).tolist() == [[0.5, 0.0], [1.0, 0.0], [2.0, 0.0]]
    assert not t.samples.flags.writeable
    rest = Trajectory("b", 0.35, 1.0, np.array([[0.0, 5.0, 5.0]]))
    assert (rest.arrival_time, rest.idle_time, rest.length) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match=r"shape \(K, 3\)"):
        Trajectory("c", 0.35, 1.0, np.zeros((2, 2)))


def test_metrics_are_gamma_makespan_and_sums():
    m = compute_metrics([_halting(), Trajectory("b", 0.35, 1.0, np.array([[0.0, 0.0, 2.0], [3.0, 3.0, 2.0]]))],
                        Weights(gamma=(2.0, 0.5)))  # fmt: skip
    assert (m.makespan, m.sum_of_costs, m.total_idle_time) == (4.0, 7.0, 2.0)
    assert m.performance_index == 2.0 * 4.0 + 0.5 * 2.0


def test_success_failure_and_their_json():
    s = scenario(["...."], [("a", (0, 0), (2, 0))])
    ok = PlanResult.success(s, "x", [_halting()], diagnostics={"n": np.int64(3)})
    d = ok.to_dict(diagnostics=True)
    assert d["status"] == "solved" and d["metrics"]["makespan"] == 4.0 and d["diagnostics"] == {"n": 3}
    assert d["robots"][0]["trajectory"] == [[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [3.0, 1.0, 0.0], [4.0, 2.0, 0.0]]
    back = PlanResult.from_dict(d)
    assert back.status is Status.SOLVED and back.trajectories[0].samples.tolist() == d["robots"][0]["trajectory"]
    assert back.metrics == ok.metrics
    no = PlanResult.failure(Status.TIMEOUT, "x", "out of time")
    assert no.to_dict() == {"status": "timeout", "method": "x", "reason": "out of time"}
    with pytest.raises(ValueError, match="non-solved"):
        PlanResult.failure(Status.SOLVED, "x", "?")
    assert ok.with_planning_time(1.5).metrics.planning_time_s == 1.5
    assert ok.with_diagnostics(more=1).diagnostics == {"n": 3, "more": 1}


def test_malformed_plan_json_names_the_field():
    with pytest.raises(InputError, match="status: unknown status 'done'"):
        PlanResult.from_dict({"status": "done"})
    with pytest.raises(InputError, match=r"robots\[0\]: needs 'id' and 'trajectory'"):
        PlanResult.from_dict({"status": "solved", "robots": [{"id": "a"}]})
    with pytest.raises(InputError, match=r"robots\[0\].trajectory: bad trajectory"):
        PlanResult.from_dict({"status": "solved", "robots": [{"id": "a", "trajectory": [[0, 1]]}]})


def test_to_jsonable_handles_numpy_enums_non_finite_floats_and_typed_forms():
    class Colour(enum.Enum):
        RED = "red"

    class Typed:
        def to_json(self):
            return {"x": np.float64(0.5)}

    got = to_jsonable({"a": np.arange(3), "b": (math.inf, 1.0), "c": Colour.RED, "d": Typed(), 1: np.bool_(True)})
    assert got == {"a": [0, 1, 2], "b": [None, 1.0], "c": "red", "d": {"x": 0.5}, "1": True}


def test_to_jsonable_of_a_long_plan_is_quick():
    """A service answers GET /api/plans/{id} with this: a plan of 1e5 samples took ~20 s of the API process
    (a runtime Protocol check on every number); plain numbers and lists now skip the checks."""
    import time

    samples = np.column_stack([np.arange(100_000.0), np.arange(100_000.0), np.zeros(100_000)])
    doc = {"robots": [{"id": "a", "trajectory": samples.tolist()}], "raw": samples, "bad": np.array([1.0, np.nan])}
    t0 = time.perf_counter()
    got = to_jsonable(doc)
    assert time.perf_counter() - t0 < 2.0
    assert got["robots"][0]["trajectory"][-1] == [99_999.0, 99_999.0, 0.0]
    assert got["raw"][1] == [1.0, 1.0, 0.0] and got["bad"] == [1.0, None]
