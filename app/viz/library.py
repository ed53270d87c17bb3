"""The scenarios the scene's picker offers: the shipped ``static_maps/*.json`` and the user's saved ones.

Saved scenarios go through a :class:`ScenarioStore` (three methods), so the scene can share the REST API's
store; :class:`FolderStore`, one scenario JSON file per saved scenario, is the stand-alone default.
"""

from __future__ import annotations

import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from planner import InputError, Scenario, load_scenario, scenario_from_dict
from planner.mapio import default_map_dirs

__all__ = ["Entry", "FolderStore", "ScenarioLibrary", "ScenarioStore"]


class ScenarioStore(Protocol):
    """Where saved scenarios live (scenario JSON objects, ../shared/interfaces.md)."""

    def list(self) -> list[tuple[str, str]]:
        """``(id, name)`` of every saved scenario."""
        ...

    def get(self, scenario_id: str) -> Mapping[str, Any]:
        """The scenario JSON object; KeyError for an unknown id."""
        ...

    def save(self, name: str, data: Mapping[str, Any]) -> str:
        """Store (or replace) a scenario under ``name``; returns its id."""
        ...


class FolderStore:
    """Saved scenarios as ``<id>.json`` files in one folder (id = the name made file-safe)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)

    @staticmethod
    def slug(name: str) -> str:
        s = re.sub(r"[^A-Za-z0-9_.-]+", "-", name.strip()).strip("-.")
        if not s:
            raise InputError("a saved scenario needs a name with letters or digits", field="name")
        return s[:80]

    def list(self) -> list[tuple[str, str]]:
        out = []
        for p in sorted(self.folder.glob("*.json")):
            try:
                name = json.loads(p.read_text()).get("name", p.stem)
            except (OSError, ValueError, AttributeError):
                continue
            out.append((p.stem, str(name)))
        return out

    def get(self, scenario_id: str) -> Mapping[str, Any]:
        p = self.folder / f"{self.slug(scenario_id)}.json"
        if not p.is_file():
            raise KeyError(scenario_id)
        return json.loads(p.read_text())

    def save(self, name: str, data: Mapping[str, Any]) -> str:
        sid = self.slug(name)
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / f".{sid}.json.tmp"
        tmp.write_text(json.dumps(dict(data), indent=2) + "\n")
        tmp.replace(self.folder / f"{sid}.json")  # atomic: a reader never sees half a file
        return sid


@dataclass(frozen=True)
class Entry:
    """One picker entry: ``label`` shown in the dropdown, ``kind`` "shipped" or "saved", ``key`` its name/id."""

    label: str
    kind: str
    key: str


class ScenarioLibrary:
    """Shipped scenarios (JSON files in the map folders) plus a store of saved ones."""

    def __init__(self, store: ScenarioStore, map_dirs: Sequence[Path] = ()) -> None:
        self.store = store
        self.map_dirs = tuple(Path(d) for d in map_dirs) + default_map_dirs()

    def shipped(self) -> dict[str, Path]:
        """Shipped scenario name → file (the first folder holding a name wins)."""
        out: dict[str, Path] = {}
        for d in self.map_dirs:
            for p in sorted(d.glob("*.json")):
                out.setdefault(p.stem, p)
        return out

    def entries(self) -> list[Entry]:
        out = [Entry(name, "shipped", name) for name in self.shipped()]
        out += [Entry(f"saved: {name}", "saved", sid) for sid, name in self.store.list()]
        return out

    def load(self, entry: Entry) -> Scenario:
        if entry.kind == "saved":
            try:
                data = self.store.get(entry.key)
            except KeyError:
                raise InputError(f"no saved scenario {entry.key!r}", field="scenario") from None
            return scenario_from_dict(data, map_dirs=self.map_dirs)
        path = self.shipped().get(entry.key)
        if path is None:
            raise InputError(f"no shipped scenario {entry.key!r}", field="scenario")
        return load_scenario(path, map_dirs=self.map_dirs)

    def resolve(self, name: str) -> Scenario:
        """A scenario by shipped name, saved id, or path to a scenario JSON file."""
        if name in self.shipped():
            return self.load(Entry(name, "shipped", name))
        if name in {sid for sid, _ in self.store.list()}:
            return self.load(Entry(name, "saved", name))
        if Path(name).is_file():
            return load_scenario(name, map_dirs=self.map_dirs)
        raise InputError(
            f"unknown scenario {name!r}: not a shipped scenario ({', '.join(self.shipped())}), a saved one or a file",
            field="scenario",
        )
