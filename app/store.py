"""Saved scenarios in SQLite: the ``/api/scenarios`` resource, surviving restarts of the service.

One table, ``scenarios(id, name, robots, doc, created, updated)``, where ``doc`` is the scenario JSON (the
canonical form of :func:`planner.scenario_to_dict`, checked before it is stored). The database runs in WAL mode
(readers never block the writer, and a crash loses at most the last transaction); every write is one
transaction. Ids are chosen by the store (random, URL-safe): scenario names are for people and need not be
unique.
"""

from __future__ import annotations

import json
import logging
import secrets
import sqlite3
import threading
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import NotFound

__all__ = ["SavedScenario", "ScenarioStore", "UnknownScenario"]

log = logging.getLogger(__name__)

SCHEMA_VERSION = 1
_SCHEMA = (
    """CREATE TABLE IF NOT EXISTS scenarios (
        id      TEXT PRIMARY KEY,
        name    TEXT NOT NULL,
        robots  INTEGER NOT NULL,
        doc     TEXT NOT NULL,
        created REAL NOT NULL,
        updated REAL NOT NULL
    )""",
    "CREATE INDEX IF NOT EXISTS scenarios_created ON scenarios (created)",
)


class UnknownScenario(NotFound):
    what = "saved scenario"


@dataclass(frozen=True)
class SavedScenario:
    """A stored scenario: its id, name, robot count, times (Unix seconds) and JSON document (None in listings)."""

    id: str
    name: str
    robots: int
    created: float
    updated: float
    doc: Mapping[str, Any] | None = None


class ScenarioStore:
    """A SQLite file of scenarios (``":memory:"`` for a throw-away store).

    One connection, shared by the API's threads under a lock: the service writes rarely and small, and a
    single writer is what SQLite wants anyway.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        if self.path != ":memory:":
            Path(self.path).parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None, timeout=10.0)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        with self._transaction() as db:
            version = db.execute("PRAGMA user_version").fetchone()[0]
            if version > SCHEMA_VERSION:
                raise RuntimeError(f"{self.path}: database schema {version} is newer than this fleetplan's")
            for statement in _SCHEMA:
                db.execute(statement)
            db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")

    @contextmanager
    def _transaction(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")

    # ------------------------------------------------------------------ queries
    def create(self, doc: Mapping[str, Any]) -> SavedScenario:
        now = time.time()
        sid = secrets.token_urlsafe(9)
        with self._transaction() as db:
            db.execute(
                "INSERT INTO scenarios (id, name, robots, doc, created, updated) VALUES (?, ?, ?, ?, ?, ?)",
                (sid, _name(doc), len(doc["robots"]), json.dumps(doc), now, now),
            )
        return SavedScenario(sid, _name(doc), len(doc["robots"]), now, now, doc)

    def get(self, sid: str) -> SavedScenario:
        with self._lock:
            row = self._db.execute("SELECT * FROM scenarios WHERE id = ?", (sid,)).fetchone()
        if row is None:
            raise UnknownScenario(sid)
        return _saved(row, with_doc=True)

    def list(self) -> list[SavedScenario]:
        """Every saved scenario, oldest first, without documents."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, name, robots, created, updated FROM scenarios ORDER BY created, id"
            ).fetchall()
        return [_saved(r, with_doc=False) for r in rows]

    def replace(self, sid: str, doc: Mapping[str, Any]) -> SavedScenario:
        now = time.time()
        with self._transaction() as db:
            row = db.execute("SELECT created FROM scenarios WHERE id = ?", (sid,)).fetchone()
            if row is None:
                raise UnknownScenario(sid)
            db.execute(
                "UPDATE scenarios SET name = ?, robots = ?, doc = ?, updated = ? WHERE id = ?",
                (_name(doc), len(doc["robots"]), json.dumps(doc), now, sid),
            )
        return SavedScenario(sid, _name(doc), len(doc["robots"]), row["created"], now, doc)

    def delete(self, sid: str) -> None:
        with self._transaction() as db:
            if db.execute("DELETE FROM scenarios WHERE id = ?", (sid,)).rowcount == 0:
                raise UnknownScenario(sid)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> ScenarioStore:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def _name(doc: Mapping[str, Any]) -> str:
    return str(doc.get("name", "scenario"))


def _saved(row: sqlite3.Row, *, with_doc: bool) -> SavedScenario:
    doc = json.loads(row["doc"]) if with_doc else None
    return SavedScenario(row["id"], row["name"], row["robots"], row["created"], row["updated"], doc)
