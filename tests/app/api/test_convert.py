"""The edge models and the one conversion: defaults agree with the planner's, map files stay inside the
catalog's folders, oversized requests are refused before any work."""

from __future__ import annotations

import pytest

from app.api.convert import scenario_from_request
from app.api.models import ScenarioIn
from app.catalog import catalog_dirs
from app.settings import Settings
from planner import InputError, Robot, Scenario, Weights, scenario_from_dict

from .conftest import tiny

DIRS = catalog_dirs()


def _convert(doc, **limits):
    return scenario_from_request(ScenarioIn.model_validate(doc), Settings(**limits), DIRS)


def test_the_models_document_the_planners_defaults():
    minimal = {"map": {"rows": ["....."]}, "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [4.5, 0.5]}]}
    s = scenario_from_dict(minimal)
    fields = ScenarioIn.model_fields
    for name in ("name", "method", "time_limit_s", "seed", "safety_margin", "connectivity", "sensor_range"):
        assert fields[name].default == getattr(s, name), name
    assert ScenarioIn.model_fields["robots"].annotation.__args__[0].model_fields["speed"].default == Robot.speed
    from app.api.models import WeightsIn

    w = WeightsIn()
    assert (w.rho, tuple(w.alpha), tuple(w.beta), tuple(w.gamma)) == (
        Weights().rho,
        Weights().alpha,
        Weights().beta,
        Weights().gamma,
    )


def test_null_means_the_default():
    doc = tiny(weights=None, hidden_obstacles=None)
    doc["robots"][0]["radius"] = None
    doc["map"]["origin"] = None
    s = _convert(doc)
    assert isinstance(s, Scenario) and s.robots[0].radius == 0.35 and s.weights == Weights()


def test_a_shipped_map_file_is_found():
    s = _convert(tiny(map={"path": "arena.map"}, robots=[{"id": "a", "start": [1.5, 5.5], "goal": [9.5, 9.5]}]))
    assert s.grid.shape == (17, 17)


@pytest.mark.parametrize(
    "name, words",
    [
        ("/etc/hostname", "relative"),
        ("../pyproject.toml", "relative"),
        ("sub/../../x.map", "relative"),
        ("a\\b.map", "relative"),
        ("missing.map", "unknown map file"),
        ("x" * 250, "unknown map file"),  # past MAX_PATH: the model refuses it (test_hardening)
    ],
)
def test_map_files_must_stay_in_the_map_folders(name, words):
    with pytest.raises(InputError) as err:
        _convert(tiny(map={"path": name}))
    assert words in str(err.value) and err.value.field == "map.path" and len(str(err.value)) < 200


def test_a_symlink_out_of_a_map_folder_is_refused(tmp_path):
    (tmp_path / "outside.map").write_text("type octile\nheight 1\nwidth 1\nmap\n.\n")
    inside = tmp_path / "maps"
    inside.mkdir()
    (inside / "link.map").symlink_to(tmp_path / "outside.map")
    doc = ScenarioIn.model_validate(tiny(map={"path": "link.map"}))
    with pytest.raises(InputError, match="unknown map file") as err:
        scenario_from_request(doc, Settings(), (inside,))
    assert err.value.field == "map.path"


def test_heightmap_files_are_checked_like_maps():
    with pytest.raises(InputError) as err:
        _convert(tiny(map={"rows": ["......"] * 3, "heightmap": "/etc/hostname"}))
    assert err.value.field == "map.heightmap"


def test_oversized_requests_are_refused_before_parsing():
    with pytest.raises(InputError, match="16 cells, this service plans on at most 10") as err:
        _convert(tiny(map={"rows": ["@@@@@@@@", "bad row"]}), max_cells=10)  # not even parsed
    assert err.value.field == "map"
    with pytest.raises(InputError, match="2 robots, this service plans for at most 1") as err:
        _convert(tiny(robots=tiny()["robots"] * 2), max_robots=1)  # the duplicate ids are not even looked at
    assert err.value.field == "robots"


def test_the_plan_json_of_a_long_plan_is_the_plans_json_quickly():
    import time

    from app.api.convert import plan_to_dict
    from planner import solve
    from planner.result import to_jsonable

    s = scenario_from_dict(
        {"map": {"rows": ["." * 20_000]}, "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [19_999.5, 0.5]}]}
    )
    plan = solve(s, method="independent", time_limit_s=30)
    assert plan.solved and len(plan.trajectories[0].samples) >= 20_000
    t0 = time.perf_counter()
    got = plan_to_dict(plan, diagnostics=True)
    assert time.perf_counter() - t0 < 1.0  # was seconds: every number through a runtime Protocol check
    assert got == to_jsonable(plan.to_dict(diagnostics=True))
