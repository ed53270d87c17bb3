"""The shipped maps and scenarios (``static_maps/`` plus the ``map_dirs`` setting): ``GET /api/maps``.

A :class:`MapCatalog` scans its folders once, when built: scenario files (``*.json``, named by their stem,
e.g. ``crossing``), grid maps (``*.map``, ROS ``*.yaml``/``*.yml``, named with their suffix, e.g.
``indoor.map``) and terrains (``*.npy`` heightmaps). Files that do not load are skipped with a warning. The
same folders are where a request's ``{"map": {"path": ...}}`` is looked up (``app/api/convert.py``), so every
listed map can be named in a scenario.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from planner import FleetplanError, load_heightmap, load_scenario, map_from_spec
from planner.mapio import default_map_dirs, rows_from_grid

from .errors import NotFound

__all__ = ["CatalogEntry", "MapCatalog", "UnknownMap", "catalog_dirs"]

log = logging.getLogger(__name__)

_MAP_SUFFIXES = {".map": "map", ".yaml": "map", ".yml": "map", ".npy": "terrain"}


class UnknownMap(NotFound):
    what = "shipped map or scenario"

    def __str__(self) -> str:
        return f"{super().__str__()} (GET /api/maps lists them)"


@dataclass(frozen=True)
class CatalogEntry:
    """One listed file. ``size`` is (rows, cols) of its grid; ``robots`` is set for scenarios only."""

    name: str
    kind: str  # "scenario" | "map" | "terrain"
    file: str
    size: tuple[int, int]
    resolution: float
    robots: int | None = None
    description: str = ""
    detail: dict[str, Any] = field(default_factory=dict, repr=False)

    def summary(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "file": self.file,
            "size": list(self.size),
            "resolution": self.resolution,
            "robots": self.robots,
            "description": self.description,
        }


def catalog_dirs(extra: Sequence[Path] = ()) -> tuple[Path, ...]:
    """The shipped ``static_maps/`` first, then the configured extra folders (those that exist)."""
    dirs = [*default_map_dirs(), *(Path(d) for d in extra)]
    return tuple(d for d in dict.fromkeys(p.resolve() for p in dirs) if d.is_dir())


class MapCatalog:
    """The maps and scenarios found in ``dirs`` (first folder wins on equal names)."""

    def __init__(self, dirs: Sequence[Path]) -> None:
        self.dirs = tuple(dirs)
        self._entries: dict[str, CatalogEntry] = {}
        for d in self.dirs:
            for path in sorted(d.iterdir()):
                entry = self._load(path)
                if entry is not None and entry.name not in self._entries:
                    self._entries[entry.name] = entry

    def entries(self) -> list[CatalogEntry]:
        return list(self._entries.values())

    def get(self, name: str) -> CatalogEntry:
        try:
            return self._entries[name]
        except KeyError:
            raise UnknownMap(name) from None

    def scenario_names(self) -> list[str]:
        return [e.name for e in self._entries.values() if e.kind == "scenario"]

    # ------------------------------------------------------------------ loading
    def _load(self, path: Path) -> CatalogEntry | None:
        suffix = path.suffix.lower()
        try:
            if suffix == ".json":
                return self._scenario_entry(path)
            if suffix in _MAP_SUFFIXES:
                return self._map_entry(path, _MAP_SUFFIXES[suffix])
        except (FleetplanError, OSError, ValueError) as exc:
            log.warning("skipping %s: %s", path, exc)
        return None

    def _scenario_entry(self, path: Path) -> CatalogEntry:
        doc = json.loads(path.read_text())
        s = load_scenario(path, map_dirs=self.dirs)
        where = doc.get("map", {}).get("path", "an inline map")
        return CatalogEntry(
            name=path.stem,
            kind="scenario",
            file=path.name,
            size=s.grid.shape,
            resolution=s.grid.resolution,
            robots=s.n_robots,
            description=f"{s.n_robots} robots on {where}",
            detail={"scenario": doc},
        )

    def _map_entry(self, path: Path, kind: str) -> CatalogEntry:
        if kind == "terrain":
            z = load_heightmap(path)
            detail: dict[str, Any] = {
                "map": {"path": path.name},
                "height_range": [float(z.min()), float(z.max())],
            }
            return CatalogEntry(path.name, kind, path.name, z.shape, 1.0, None, "terrain heightmap (m)", detail)
        grid = map_from_spec({"path": path.name}, map_dirs=(path.parent,))
        occ = grid.occupancy
        detail = {
            "map": {"path": path.name},
            "origin": [float(v) for v in grid.origin],
            "obstacle_cells": int(np.count_nonzero(occ)),
            "rows": rows_from_grid(occ),
        }
        h, w = grid.shape
        return CatalogEntry(path.name, kind, path.name, (h, w), grid.resolution, None, f"{h}x{w} grid map", detail)
