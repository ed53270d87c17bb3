"""fleetplan simulate: RUN.json, exit codes (0 every robot at its goal and safe, 2 otherwise, 1 bad input)."""

from __future__ import annotations

import json
from pathlib import Path

from app.cli import main
from planner import PlanResult, Robot, Scenario, save_scenario, validate_plan
from planner.mapio import grid_from_rows


def _write(tmp_path: Path, rows, robots, **kw) -> Path:
    p = tmp_path / "s.json"
    save_scenario(Scenario("t", grid_from_rows(list(rows)), tuple(robots), **kw), p)
    return p


def test_simulate_writes_the_run_and_validates_the_executed_plan(tmp_path, capsys):
    s = _write(tmp_path, ["." * 12] * 5, [Robot("a", (0.5, 2.5), (11.5, 2.5), 0.35)], hidden_obstacles=((2, 7),))
    out = tmp_path / "run.json"
    assert main(["simulate", str(s), "--method", "prioritized", "--out", str(out)]) == 0
    run = json.loads(out.read_text())
    assert run["status"] == "solved" and run["reason"] is None and run["replans"] == 1
    assert [e["kind"] for e in run["events"]] == ["plan", "sensed", "repair"]
    executed = PlanResult.from_dict(run["executed"])
    grid = grid_from_rows(["." * 12] * 2 + ["." * 7 + "@" + "." * 4] + ["." * 12] * 2)
    validate_plan(Scenario("true", grid, (Robot("a", (0.5, 2.5), (11.5, 2.5), 0.35),)), executed)
    assert "1 repairs" in capsys.readouterr().out


def test_simulate_exit_2_when_a_robot_is_cut_off(tmp_path, capsys):
    rows = ["..........", "@@@@.@@@@@", ".........."]
    s = _write(tmp_path, rows, [Robot("a", (0.5, 0.5), (9.5, 2.5), 0.35)], hidden_obstacles=((1, 4),))
    assert main(["simulate", str(s), "--method", "prioritized"]) == 2
    captured = capsys.readouterr()
    assert json.loads(captured.out)["status"] == "unsolved" and "did not reach" in captured.err


def test_lifelong_reports_throughput(tmp_path, capsys):
    robots = [Robot("a", (0.5, 0.5), (7.5, 0.5), 0.35), Robot("b", (0.5, 3.5), (7.5, 3.5), 0.35)]
    s = _write(tmp_path, ["." * 8] * 4, robots)
    tasks = tmp_path / "tasks.json"
    tasks.write_text(json.dumps({"tasks": [[0.5, 1.5], [0.5, 2.5]]}))
    assert main(["simulate", str(s), "--method", "prioritized", "--tasks", str(tasks), "--duration", "30"]) == 0
    run = json.loads(capsys.readouterr().out)
    assert run["tasks_completed"] == 4 and run["throughput_per_min"] == 8.0 and run["duration_s"] == 30.0
    assert main(["simulate", str(s), "--random-tasks", "3", "--duration", "20", "--seed", "1"]) == 0


def test_simulate_bad_input_is_exit_1(tmp_path, capsys):
    s = _write(tmp_path, ["...."], [Robot("a", (0.5, 0.5), (3.5, 0.5), 0.35)])
    assert main(["simulate", str(s), "--duration", "5"]) == 1
    assert main(["simulate", str(s), "--random-tasks", "0"]) == 1
    bad = tmp_path / "tasks.json"
    bad.write_text("[1, 2")
    assert main(["simulate", str(s), "--tasks", str(bad)]) == 1
    assert main(["simulate", str(tmp_path / "missing.json")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("fleetplan: error:") for line in err)
