"""The CLI with the prioritized methods: scenario files, the shipped corridor-bay demo, MovingAI instances."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import pytest

from app.cli import main
from planner.prioritized import warm_up

ROOT = Path(__file__).resolve().parents[2]
SHARED = ROOT / "static_maps" / "movingai"
MAP, SCEN = SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen"


@pytest.fixture(autouse=True, scope="module")
def _compiled():
    warm_up()  # compile once, so that no time-limited plan below spends its limit compiling


def test_methods_lists_prioritized_and_hill_climbing(capsys):
    assert main(["methods"]) == 0
    names = capsys.readouterr().out.split()
    assert {"prioritized", "hill-climbing"} <= set(names)


@pytest.mark.parametrize("method", ["prioritized", "hill-climbing"])
def test_the_corridor_bay_demo_is_solved_and_validates(method, tmp_path, capsys):
    scen = ROOT / "static_maps" / "corridor-bay.json"
    out = tmp_path / "plan.json"
    assert main(["plan", str(scen), "--method", method, "--out", str(out)]) == 0
    plan = json.loads(out.read_text())
    assert plan["status"] == "solved" and plan["method"] == method
    ducked = [r["id"] for r in plan["robots"] if any(y == 2.5 for _, _, y in r["trajectory"])]
    assert ducked == ["west"]  # the one whose way is shorter lets the other pass
    capsys.readouterr()
    assert main(["validate", str(scen), str(out)]) == 0
    assert main(["plan", str(scen), "--method", "independent"]) == 2


def test_movingai_instance_in_mapf_mode(tmp_path):
    out = tmp_path / "p.json"
    argv = ["plan", "--map", str(MAP), "--scen", str(SCEN), "--agents", "16", "--method", "prioritized"]
    assert main([*argv, "--out", str(out), "--diagnostics"]) == 0
    plan = json.loads(out.read_text())
    assert len(plan["robots"]) == 16 and plan["diagnostics"]["collision_model"] == "mapf"
    lower = plan["diagnostics"]["lower_bound_sum_of_costs"]
    assert lower <= plan["metrics"]["sum_of_costs"] == sum(r["arrival_time"] for r in plan["robots"])
    # unit moves on the 4-connected grid, one per second
    for r in plan["robots"]:
        steps = [(b[1] - a[1], b[2] - a[2], b[0] - a[0]) for a, b in itertools.pairwise(r["trajectory"])]
        assert all(abs(dx) + abs(dy) <= 1 and float(dt).is_integer() for dx, dy, dt in steps)


def test_movingai_instance_with_the_disc_model_on_eight_connectivity(tmp_path):
    out = tmp_path / "p.json"
    argv = ["plan", "--map", str(MAP), "--scen", str(SCEN), "--agents", "6", "--connectivity", "8"]
    assert main([*argv, "--method", "hill-climbing", "--time-limit", "20", "--out", str(out), "--diagnostics"]) == 0
    plan = json.loads(out.read_text())
    assert plan["status"] == "solved" and plan["diagnostics"]["collision_model"] == "disc"
