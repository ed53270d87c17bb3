"""The numbered examples in examples/ run, and show what their docstrings promise."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from planner import Status, load_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _load(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_examples_are_numbered_and_each_has_a_title_and_a_main():
    names = sorted(p.stem for p in EXAMPLES.glob("*.py"))
    assert names == ["01_plan_a_scenario", "02_call_the_rest_api", "03_drive_the_scene"]
    for name in names:
        module = _load(name)
        assert module.__doc__ and module.__doc__.strip().splitlines()[0].endswith(".")
        assert callable(module.main)


def test_01_plans_the_shipped_crossing(capsys):
    result = _load("01_plan_a_scenario").main()
    assert result.status is Status.SOLVED and result.method == "hill-climbing"  # auto: the lowest Γ of its candidates
    out = capsys.readouterr().out
    assert out.startswith("crossing: solved by hill-climbing\n") and f"Γ {result.metrics.performance_index:.2f}" in out
    ids = [r.id for r in load_scenario(EXAMPLES.parent / "static_maps" / "crossing.json").robots]
    assert [t.robot_id for t in result.trajectories] == ids


def test_02_plans_over_http(capsys):
    plan = _load("02_call_the_rest_api").main()
    assert plan["status"] == "solved" and plan["method"] == "coordination"
    assert [r["id"] for r in plan["robots"]] == ["a", "b"]
    out = capsys.readouterr().out
    assert "methods: ['coordination'," in out and ": done, plan solved" in out


@pytest.mark.slow
def test_03_steps_the_scene_from_the_starts_to_the_goals():
    samples = _load("03_drive_the_scene").main()
    assert [t for t, _ in samples][:3] == [0.0, 2.0, 4.0]
    (_, first), (_, last) = samples[0], samples[-1]
    assert first == {"a": (0.5, 2.5), "b": (4.5, 9.5)} and last == {"a": (8.5, 2.5), "b": (4.5, 0.5)}
    # both drive at 1 m/s on straight lines and the crossing is 3 m apart at t = 4 s: nobody waits
    assert samples[1][1] == {"a": (2.5, 2.5), "b": (4.5, 7.5)}
    assert np.hypot(4.5 - 4.5, 2.5 - 5.5) == pytest.approx(3.0)
