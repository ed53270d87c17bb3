"""The scenario picker's library: shipped scenarios, a folder store of saved ones, name resolution."""

from __future__ import annotations

import json

import pytest

from app.viz.library import Entry, FolderStore, ScenarioLibrary
from planner import InputError, load_scenario, scenario_to_dict


def test_shipped_scenarios_are_listed_and_load(tmp_path):
    lib = ScenarioLibrary(FolderStore(tmp_path))
    names = [e.label for e in lib.entries()]
    assert {"crossing", "office", "arena", "hills", "warehouse", "arena-9"} <= set(names)
    office = lib.load(Entry("office", "shipped", "office"))
    assert office.name == "office" and office.hidden_obstacles


def test_saving_lists_and_loads_a_scenario(tmp_path):
    store = FolderStore(tmp_path / "saved")
    lib = ScenarioLibrary(store)
    arena = load_scenario("static_maps/arena.json")
    sid = store.save("my arena / v2", scenario_to_dict(arena.replace(name="my arena / v2")))
    assert sid == "my-arena-v2"
    assert store.list() == [("my-arena-v2", "my arena / v2")]
    saved = [e for e in lib.entries() if e.kind == "saved"]
    assert saved == [Entry("saved: my arena / v2", "saved", "my-arena-v2")]
    again = lib.load(saved[0])
    assert again.name == "my arena / v2" and again.n_robots == 2
    assert not list((tmp_path / "saved").glob(".*.tmp"))  # written atomically
    store.save("my arena / v2", {**json.loads((tmp_path / "saved" / "my-arena-v2.json").read_text()), "seed": 3})
    assert lib.resolve("my-arena-v2").seed == 3  # replaced, by id


def test_resolve_by_name_id_or_path_and_unknown_names(tmp_path):
    lib = ScenarioLibrary(FolderStore(tmp_path))
    assert lib.resolve("crossing").name == "crossing"
    assert lib.resolve("static_maps/arena.json").name == "arena"
    with pytest.raises(InputError, match="unknown scenario 'nope'") as err:
        lib.resolve("nope")
    assert err.value.field == "scenario"
    with pytest.raises(InputError, match="no saved scenario"):
        lib.load(Entry("x", "saved", "x"))
    with pytest.raises(InputError, match="needs a name"):
        FolderStore.slug(" / ")
