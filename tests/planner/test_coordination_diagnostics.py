"""The coordination diagnostics: one typed record, its JSON form both ways, and the checks on reading it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner import Status, solve
from planner.coordination import CandidateReport, CoordinationDiagnostics, DiagnosticsFormatError, RegionReport
from planner.result import to_jsonable

from .helpers import scenario


def _record() -> CoordinationDiagnostics:
    return CoordinationDiagnostics(
        robots=("a", "b"),
        dt=0.5,
        step_length={"a": 0.5, "b": 0.5},
        steps={"a": 2, "b": 1},
        paths={"a": np.array([[0.0, 0.0], [1.0, 0.0]]), "b": np.array([[0.5, -1.0], [0.5, 1.0]])},
        regions=(RegionReport(("a", "b"), (1, 0), np.array([[True, False], [True, True]])),),
        conflict_intervals={"a": ((0.5, 1.0),), "b": ()},
        schedule=np.array([[0, 0], [1, 0], [2, 1]]),
        candidates=(CandidateReport("a", Status.SOLVED, 2.0, 3, 7, 100, 0.01, 1.5, 1.5, True, None),),
        selected="a",
        executor="in-process",
    )


def test_the_json_form():
    assert _record().to_json() == {
        "robots": ["a", "b"],
        "dt": 0.5,
        "step_length": {"a": 0.5, "b": 0.5},
        "steps": {"a": 2, "b": 1},
        "paths": {"a": [[0.0, 0.0], [1.0, 0.0]], "b": [[0.5, -1.0], [0.5, 1.0]]},
        "regions": [{"robots": ["a", "b"], "lo": [1, 0], "mask": ["10", "11"]}],
        "conflict_intervals": {"a": [[0.5, 1.0]], "b": []},
        "candidates": [
            {"owner": "a", "status": "solved", "performance_index": 2.0, "expanded": 3, "generated": 7,
             "memory_bytes": 100, "time_s": 0.01, "cost": 1.5, "lower_bound": 1.5, "optimal_on_lattice": True,
             "reason": None}
        ],
        "executor": "in-process",
        "schedule": [[0, 0], [1, 0], [2, 1]],
        "selected": "a",
        "optimal_on_lattice": False,
        "independent": False,
    }  # fmt: skip


def test_reading_the_json_form_back_gives_the_same_record():
    back = CoordinationDiagnostics.from_json(json.loads(json.dumps(_record().to_json())))
    assert back.to_json() == _record().to_json()
    assert back.regions[0].mask.tolist() == [[True, False], [True, True]] and back.candidates[0].status is Status.SOLVED


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"dt": -1}, "dt must be positive"),
        ({"steps": {"a": 2}}, "steps"),
        ({"regions": [{"robots": ["a", "b"], "lo": [0, 0], "mask": ["1x"]}]}, r"regions\[0\] is malformed"),
        ({"schedule": [[0]]}, r"schedule must have shape \(T \+ 1, 2\)"),
        ({"candidates": [{"status": "maybe"}]}, r"candidates\[0\] is malformed"),
    ],
)
def test_malformed_json_is_refused_naming_the_part(change, match):
    with pytest.raises(DiagnosticsFormatError, match=match):
        CoordinationDiagnostics.from_json({**_record().to_json(), **change})


def test_the_planner_records_it_and_the_plan_json_carries_its_json_form():
    s = scenario(["....."] * 5, [("a", (0, 2), (4, 2)), ("b", (2, 0), (2, 4))])
    r = solve(s, method="coordination")
    diag = r.diagnostics["coordination"]
    assert isinstance(diag, CoordinationDiagnostics) and diag.robots == ("a", "b") and diag.selected in ("a", "b")
    assert not diag.schedule.flags.writeable and diag.schedule[-1].tolist() == [diag.steps["a"], diag.steps["b"]]
    assert to_jsonable(r.to_dict(diagnostics=True))["diagnostics"]["coordination"] == to_jsonable(diag.to_json())
