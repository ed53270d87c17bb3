"""The map catalog: shipped files by kind, extra folders after static_maps/, unreadable files skipped."""

from __future__ import annotations

import json

import pytest

from app.catalog import MapCatalog, UnknownMap, catalog_dirs


def test_the_shipped_folder_comes_first_and_missing_folders_are_dropped(tmp_path):
    dirs = catalog_dirs([tmp_path, tmp_path / "missing"])
    assert dirs[0].name == "static_maps" and dirs[1:] == (tmp_path.resolve(),)


def test_extra_folders_add_maps_and_scenarios_and_bad_files_are_skipped(tmp_path, caplog):
    (tmp_path / "mine.map").write_text("type octile\nheight 2\nwidth 3\nmap\n.@.\n...\n")
    doc = {
        "name": "mine",
        "map": {"path": "mine.map"},
        "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [2.5, 1.5]}],
    }
    (tmp_path / "mine.json").write_text(json.dumps(doc))
    (tmp_path / "broken.json").write_text("{not json")
    (tmp_path / "broken.map").write_text("type octile\n")
    (tmp_path / "crossing.json").write_text(json.dumps(doc))  # shadowed by the shipped one
    catalog = MapCatalog(catalog_dirs([tmp_path]))
    mine = catalog.get("mine")
    assert (mine.kind, mine.size, mine.robots, mine.detail["scenario"]) == ("scenario", (2, 3), 1, doc)
    grid = catalog.get("mine.map")
    assert grid.detail["rows"] == [".@.", "..."] and grid.detail["obstacle_cells"] == 1
    assert catalog.get("crossing").robots == 3
    assert "broken" not in catalog.scenario_names() and "mine" in catalog.scenario_names()
    warned = " ".join(r.getMessage() for r in caplog.records)
    assert "broken.json" in warned and "broken.map" in warned
    with pytest.raises(UnknownMap, match=r"broken\.map"):
        catalog.get("broken.map")
