"""Scenario JSON: the shipped scenarios, the round trip, defaults, and errors that name robot and field."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from planner import (
    InputError,
    ScenarioError,
    Weights,
    load_movingai_scenario,
    load_scenario,
    save_scenario,
    scenario_from_dict,
    scenario_to_dict,
)

STATIC = Path(__file__).resolve().parents[2] / "static_maps"
SHARED = Path(__file__).resolve().parents[2] / "static_maps" / "movingai"

BASE = {
    "name": "t",
    "map": {"rows": ["......", "..@@..", "......"]},
    "robots": [
        {"id": "r1", "start": [0.5, 0.5], "goal": [5.5, 2.5]},
        {"id": "r2", "start": [5.5, 0.5], "goal": [0.5, 2.5], "radius": 0.3, "speed": 0.5},
    ],
}


@pytest.mark.parametrize("path", sorted(STATIC.glob("*.json")), ids=lambda p: p.stem)
def test_shipped_scenarios_load_and_round_trip(path, tmp_path):
    s = load_scenario(path)
    assert s.n_robots >= 1
    save_scenario(s, tmp_path / path.name)
    again = scenario_from_dict(json.loads((tmp_path / path.name).read_text()), base_dir=STATIC)
    assert scenario_to_dict(again) == scenario_to_dict(s)


def test_the_required_static_maps_are_shipped():
    names = {p.stem for p in STATIC.glob("*.json")}
    assert {"office", "warehouse", "arena", "crossing", "hills"} <= names
    hills = load_scenario(STATIC / "hills.json")
    assert hills.grid.heightmap is not None and hills.weights.alpha[1] > 0
    assert load_scenario(STATIC / "crossing.json").n_robots == 3


def test_defaults_follow_the_interface():
    s = scenario_from_dict(BASE)
    r1, r2 = s.robots
    assert r1.radius == pytest.approx(0.35) and r1.speed == 1.0
    assert (r2.radius, r2.speed) == (0.3, 0.5)
    assert s.weights == Weights() and s.safety_margin == 0.05 and s.method == "auto"
    assert s.time_limit_s == 10.0 and s.seed == 0 and s.connectivity == 8
    half = scenario_from_dict(
        {
            **BASE,
            "map": {"rows": BASE["map"]["rows"], "resolution": 2.0},
            "robots": [{"id": "a", "start": [1, 1], "goal": [11, 5]}],
        }
    )
    assert half.robots[0].radius == pytest.approx(0.7)


def _with(path: str, value):
    d = copy.deepcopy(BASE)
    keys = path.split(".")
    tgt = d
    for k in keys[:-1]:
        tgt = tgt[int(k)] if k.isdigit() else tgt[k]
    last = keys[-1]
    if value is _DELETE:
        del tgt[last]
    else:
        tgt[int(last) if last.isdigit() else last] = value
    return d


_DELETE = object()


@pytest.mark.parametrize(
    "data, field, robot, words",
    [
        (_with("robots.0.start", [9.5, 0.5]), "robots[0].start", "r1", "outside the map"),
        (_with("robots.1.goal", [2.5, 1.5]), "robots[1].goal", "r2", "inside an obstacle"),
        (_with("robots.1.goal", [1.7, 1.5]), "robots[1].goal", "r2", "inflated obstacle"),
        (_with("robots.1.start", [0.9, 0.5]), "robots[1].start", "r2", "share a start"),
        (_with("robots.1.goal", [5.5, 2.5]), "robots[1].goal", "r2", "share a goal"),
        (_with("robots.0.start", [math.nan, 0.5]), "robots[0].start", "r1", "finite"),
        (_with("robots.0.radius", -1), "robots[0].radius", "r1", "positive"),
        (_with("robots.0.speed", math.inf), "robots[0].speed", "r1", "finite"),
        (_with("robots.1.id", "r1"), "robots[1].id", "r1", "duplicate"),
        (_with("robots.0.start", _DELETE), "robots[0].start", "r1", "missing"),
        (_with("robots", []), "robots", None, "at least one robot"),
        (_with("robots", "r1"), "robots", None, "list"),
        (_with("weights", {"alpha": [1, 0]}), "weights.alpha", None, "3 numbers"),
        (_with("weights", {"beta": [1, -1, 0]}), "weights.beta", None, "must be in [0, 1e+09]"),
        (_with("weights", {"gamma": [1e308, 1e308]}), "weights.gamma", None, "must be in [0, 1e+09]"),
        (_with("time_limit_s", 0), "time_limit_s", None, "positive"),
        (_with("connectivity", 6), "connectivity", None, "4 or 8"),
        (_with("seed", 1.5), "seed", None, "integer"),
        (_with("map", _DELETE), "map", None, "missing"),
        (_with("colour", "red"), None, None, "unknown key"),
    ],
)
def test_errors_name_the_robot_and_the_field(data, field, robot, words):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data)
    assert err.value.field == field
    assert err.value.robot == robot
    assert words in str(err.value)


def test_a_robot_too_close_to_a_wall_for_its_radius_is_rejected():
    data = _with("robots.0.radius", 0.6)  # start cell touches the border: 0.5 m < 0.65 m clearance
    with pytest.raises(ScenarioError, match="inflated obstacle"):
        scenario_from_dict(data)


def test_load_scenario_reports_bad_files_in_one_line(tmp_path):
    with pytest.raises(InputError, match="cannot read"):
        load_scenario(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(InputError, match="not valid JSON"):
        load_scenario(tmp_path / "bad.json")


def test_movingai_instances_load_as_mapf_scenarios():
    s = load_movingai_scenario(SHARED / "random-32-32-10.map", SHARED / "random-32-32-10-random-1.scen", 8)
    assert s.n_robots == 8 and s.connectivity == 4 and s.safety_margin == 0.0
    assert s.robots[0].start == (11.5, 6.5) and s.robots[0].goal == (7.5, 18.5)


def test_hidden_obstacles_and_sensor_range_round_trip():
    office = load_scenario(STATIC / "office.json")
    assert len(office.hidden_obstacles) == 2 and office.sensor_range == 2.0
    assert not any(office.grid.occupancy[c] for c in office.hidden_obstacles)  # not on the robots' map
    again = scenario_from_dict(scenario_to_dict(office), base_dir=STATIC)
    assert again.hidden_obstacles == office.hidden_obstacles
    with pytest.raises(ScenarioError, match="holds the start of robot 'r1'") as err:
        scenario_from_dict({**BASE, "hidden_obstacles": [[0.6, 0.4]]})
    assert err.value.field == "hidden_obstacles[0]" and err.value.robot == "r1"
    with pytest.raises(ScenarioError, match="outside the map"):
        scenario_from_dict({**BASE, "hidden_obstacles": [[60.0, 0.4]]})
    with pytest.raises(ScenarioError, match="positive"):
        scenario_from_dict({**BASE, "sensor_range": 0})


def test_numbers_become_plain_floats_so_compiled_planners_see_one_signature():
    from planner import GridMap, Robot, Scenario

    r = Robot("a", (0, 0.5), (np.float32(4.5), 0), 1, speed=2)
    assert all(type(v) is float for v in (*r.start, *r.goal, r.radius, r.speed))
    s = Scenario("t", GridMap(np.zeros((3, 6), dtype=bool)), (Robot("a", (0.5, 1.5), (5.5, 1.5), 0.3),),
                 safety_margin=0, time_limit_s=5)  # fmt: skip
    assert type(s.safety_margin) is float and type(s.time_limit_s) is float
    with pytest.raises(ScenarioError, match="radius must be numbers") as err:
        Robot("b", (0, 0), (1, 1), "wide")
    assert err.value.robot == "b"


def _transform_cells(monkeypatch) -> list[int]:
    """The cells every obstacle-distance transform run while a scenario is checked (a list to sum)."""
    import planner.maps

    sizes: list[int] = []
    real = planner.maps.obstacle_distance

    def counted(occupancy, *args, **kwargs):
        sizes.append(np.asarray(occupancy).size)
        return real(occupancy, *args, **kwargs)

    monkeypatch.setattr(planner.maps, "obstacle_distance", counted)
    return sizes


def test_a_clients_radius_or_margin_costs_at_most_one_map_transform(monkeypatch):
    """Radius and safety margin come from the client: each start and goal once looked at a window of that size
    (512 robots with a 300 m margin on a 1024 x 1024 map: 64 s in the API process; a 1 km radius on a tiny map:
    a 4000 x 4000 transform). Now all of them together cost at most one transform of the map."""
    sizes = _transform_cells(monkeypatch)
    n, margin = 128, 20.0
    rows = ["." * n] * n
    robots = [
        {"id": f"r{i}", "start": [40.5 + i % 8 * 6, 40.5 + i // 8 * 3], "goal": [41.5 + i % 8 * 6, 40.5 + i // 8 * 3]}
        for i in range(16)
    ]
    scenario_from_dict({**BASE, "map": {"rows": rows}, "robots": robots, "safety_margin": margin})
    assert sum(sizes) <= (n + 2) ** 2
    sizes.clear()
    with pytest.raises(ScenarioError, match=r"robots\[0\].start: .* inside an inflated obstacle"):
        scenario_from_dict({**BASE, "robots": [{**BASE["robots"][0], "radius": 1000.0}]})
    assert sum(sizes) <= 10 * 10


def test_tens_of_thousands_of_hidden_obstacles_are_read_at_once():
    import time

    rows = ["." * 200] * 200
    hidden = [[c + 0.5, r + 0.5] for r in range(10, 200) for c in range(200)][:38_000]
    t0 = time.perf_counter()
    s = scenario_from_dict({**BASE, "map": {"rows": rows}, "hidden_obstacles": hidden})
    assert time.perf_counter() - t0 < 1.5  # was 3 s or more: a numpy call per point
    assert (
        len(s.hidden_obstacles) == 38_000 and s.hidden_obstacles[0] == (10, 0) and s.hidden_obstacles[-1] == (199, 199)
    )
    with pytest.raises(ScenarioError, match=r"\[200.5, 10.5\] is outside the map") as err:
        scenario_from_dict({**BASE, "map": {"rows": rows}, "hidden_obstacles": [*hidden[:5], [200.5, 10.5]]})
    assert err.value.field == "hidden_obstacles[5]"


def test_placement_checks_agree_with_the_whole_map_inflation_and_the_exact_segment():
    """The windows, the ring of cells measured for a point off its centre and the whole-map fallback decide as
    the reference does: the centre inflated on the whole map, or the segment point -> centre too near."""
    from planner import GridMap, Robot, Scenario
    from planner.geometry import segment_clearance

    rng = np.random.default_rng(7)
    checked = 0
    for _ in range(150):
        h, w = (int(v) for v in rng.integers(3, 24, 2))
        res = float(rng.choice([0.25, 0.5, 1.0]))
        grid = GridMap(rng.random((h, w)) < rng.random() * 0.3, res)
        margin = float(rng.choice([0.0, 0.05, 0.5, 2.0, 6.0]))
        pts = np.column_stack([rng.uniform(0, w * res, 12), rng.uniform(0, h * res, 12)])
        radii = rng.choice([0.05, 0.2, 0.35, 1.0, 3.0], 12)
        for p, radius in zip(pts, radii, strict=True):
            cell = grid.world_to_cell(p)
            if grid.occupancy[cell[0], cell[1]]:
                continue
            clear = radius + margin
            centre = grid.cell_center(cell)
            expect = not grid.inflated(clear)[cell[0], cell[1]] and (
                segment_clearance(grid, p, centre, search_radius=clear)[0] >= clear
            )
            robot = Robot("a", tuple(p), tuple(p), float(radius))
            try:
                Scenario("t", grid, (robot,), safety_margin=margin)
                got = True
            except ScenarioError:
                got = False
            assert got == expect, (h, w, res, margin, p, radius)
            checked += 1
    assert checked > 1000
