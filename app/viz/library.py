"""The scenarios the scene's picker offers: the shipped ones (:class:`app.catalog.MapCatalog`) and the saved ones
(:class:`app.store.ScenarioStore`, the same SQLite store as ``/api/scenarios``, so a scenario saved in the
browser is a saved scenario of the REST API and the other way round).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from app.catalog import MapCatalog, UnknownMap
from app.store import ScenarioStore, UnknownScenario
from planner import InputError, Scenario, load_scenario, scenario_from_dict, scenario_to_dict

__all__ = ["Entry", "ScenarioLibrary"]


@dataclass(frozen=True)
class Entry:
    """One picker entry: ``label`` shown in the dropdown, ``kind`` "shipped" or "saved", ``key`` its name/id."""

    label: str
    kind: str
    key: str


class ScenarioLibrary:
    """Shipped scenarios of a map catalog plus the saved ones of a scenario store."""

    def __init__(self, catalog: MapCatalog, store: ScenarioStore) -> None:
        self.catalog = catalog
        self.store = store

    def entries(self) -> list[Entry]:
        out = [Entry(name, "shipped", name) for name in self.catalog.scenario_names()]
        saved = self.store.list()
        names = [s.name for s in saved]
        for s in saved:  # names need not be unique in the store; labels must be in a dropdown
            label = f"saved: {s.name}" if names.count(s.name) == 1 else f"saved: {s.name} ({s.id})"
            out.append(Entry(label, "saved", s.id))
        return out

    def load(self, entry: Entry) -> Scenario:
        try:
            if entry.kind == "saved":
                doc = self.store.get(entry.key).doc
            else:
                doc = self.catalog.get(entry.key).detail["scenario"]
        except (UnknownScenario, UnknownMap, KeyError):
            raise InputError(f"no {entry.kind} scenario {entry.key!r}", field="scenario") from None
        return scenario_from_dict(doc, map_dirs=self.catalog.dirs)

    def save(self, scenario: Scenario) -> str:
        """Store the scenario; one saved earlier under the same name is replaced. Returns its id."""
        doc = scenario_to_dict(scenario)
        same = [s for s in self.store.list() if s.name == scenario.name]
        if same:
            return self.store.replace(same[-1].id, doc).id
        return self.store.create(doc).id

    def resolve(self, name: str) -> Scenario:
        """A scenario by shipped name, saved id, or path to a scenario JSON file."""
        if name in self.catalog.scenario_names():
            return self.load(Entry(name, "shipped", name))
        if name in {s.id for s in self.store.list()}:
            return self.load(Entry(name, "saved", name))
        if Path(name).is_file():
            return load_scenario(name, map_dirs=self.catalog.dirs)
        shipped = ", ".join(self.catalog.scenario_names())
        raise InputError(
            f"unknown scenario {name!r}: not a shipped scenario ({shipped}), a saved one or a file", field="scenario"
        )
