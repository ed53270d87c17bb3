"""The scenario picker's library: shipped scenarios (the map catalog), saved ones (the SQLite store)."""

from __future__ import annotations

import pytest

from app.catalog import MapCatalog, catalog_dirs
from app.store import ScenarioStore
from app.viz.library import Entry, ScenarioLibrary
from planner import InputError, load_scenario


@pytest.fixture
def lib(tmp_path):
    store = ScenarioStore(tmp_path / "s.sqlite3")
    yield ScenarioLibrary(MapCatalog(catalog_dirs()), store)
    store.close()


def test_shipped_scenarios_are_listed_and_load(lib):
    names = [e.label for e in lib.entries()]
    assert {"crossing", "office", "arena", "hills", "warehouse", "arena-9"} <= set(names)
    office = lib.load(Entry("office", "shipped", "office"))
    assert office.name == "office" and office.hidden_obstacles


def test_saving_lists_loads_and_replaces_by_name(lib):
    arena = load_scenario("static_maps/arena.json")
    sid = lib.save(arena.replace(name="my arena"))
    saved = [e for e in lib.entries() if e.kind == "saved"]
    assert saved == [Entry("saved: my arena", "saved", sid)]
    again = lib.load(saved[0])
    assert again.name == "my arena" and again.n_robots == 2
    assert lib.save(arena.replace(name="my arena", seed=3)) == sid  # the same name replaces it
    assert lib.resolve(sid).seed == 3
    assert lib.store.get(sid).doc["seed"] == 3  # the REST API's store: GET /api/scenarios/{id} sees it


def test_equal_names_of_other_clients_get_distinct_labels(lib):
    from planner import scenario_to_dict

    doc = scenario_to_dict(load_scenario("static_maps/arena.json"))
    a, b = lib.store.create(doc), lib.store.create(doc)  # e.g. two POSTs to /api/scenarios
    labels = [e.label for e in lib.entries() if e.kind == "saved"]
    assert labels == [f"saved: arena ({a.id})", f"saved: arena ({b.id})"]


def test_resolve_by_name_id_or_path_and_unknown_names(lib):
    assert lib.resolve("crossing").name == "crossing"
    assert lib.resolve("static_maps/arena.json").name == "arena"
    with pytest.raises(InputError, match="unknown scenario 'nope'") as err:
        lib.resolve("nope")
    assert err.value.field == "scenario"
    with pytest.raises(InputError, match="no saved scenario"):
        lib.load(Entry("x", "saved", "x"))
    with pytest.raises(InputError, match="no shipped scenario"):
        lib.load(Entry("x", "shipped", "x"))
