"""Saved scenarios in SQLite: the ``/api/scenarios`` resource, surviving restarts of the service.

One table, ``scenarios(id, name, robots, doc, created, updated)``, where ``doc`` is the scenario JSON (the
canonical form of :func:`planner.scenario_to_dict`, checked before it is stored). The database runs in WAL mode
(readers never block the writer, and a crash loses at most the last transaction); every write is one
transaction. Ids are chosen by the store (random, URL-safe): scenario names are for people and need not be
unique.

The store has a budget: at most ``max_count`` scenarios (:class:`TooManyScenarios`, the API's 429) holding at
most ``max_bytes`` of documents together (:class:`StoreFull`, the API's 413); 40 saves of 1 MiB each grew an
unbounded store by 39 MB in 2.5 s. Replacing a scenario counts its new size instead of its old one.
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

from planner import FleetplanError

from .errors import NotFound

__all__ = ["SavedScenario", "ScenarioStore", "StoreFull", "TooManyScenarios", "UnknownScenario"]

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


class TooManyScenarios(FleetplanError):
    """The store holds its most scenarios already (``max_saved_scenarios``): delete some first."""


class StoreFull(FleetplanError):
    """The scenario would take the store's documents past ``max_saved_bytes``: delete or shrink some first."""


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

    def __init__(self, path: str | Path, *, max_count: int | None = None, max_bytes: int | None = None) -> None:
        self.path = str(path)
        self.max_count, self.max_bytes = max_count, max_bytes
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
            row = db.execute("SELECT COUNT(*), COALESCE(SUM(LENGTH(CAST(doc AS BLOB))), 0) FROM scenarios").fetchone()
        self._count, self._bytes = int(row[0]), int(row[1])  # kept up to date by every write (one connection)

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
        text = json.dumps(doc)
        size = len(text.encode("utf-8"))
        with self._transaction() as db:
            if self.max_count is not None and self._count >= self.max_count:
                raise TooManyScenarios(
                    f"the server keeps at most {self.max_count} saved scenarios (max_saved_scenarios); delete some"
                )
            self._check_room(size)
            db.execute(
                "INSERT INTO scenarios (id, name, robots, doc, created, updated) VALUES (?, ?, ?, ?, ?, ?)",
                (sid, _name(doc), len(doc["robots"]), text, now, now),
            )
            self._count += 1
            self._bytes += size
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
        text = json.dumps(doc)
        size = len(text.encode("utf-8"))
        with self._transaction() as db:
            row = db.execute(
                "SELECT created, LENGTH(CAST(doc AS BLOB)) AS size FROM scenarios WHERE id = ?", (sid,)
            ).fetchone()
            if row is None:
                raise UnknownScenario(sid)
            self._check_room(size - int(row["size"]))
            db.execute(
                "UPDATE scenarios SET name = ?, robots = ?, doc = ?, updated = ? WHERE id = ?",
                (_name(doc), len(doc["robots"]), text, now, sid),
            )
            self._bytes += size - int(row["size"])
        return SavedScenario(sid, _name(doc), len(doc["robots"]), row["created"], now, doc)

    def delete(self, sid: str) -> None:
        with self._transaction() as db:
            row = db.execute("SELECT LENGTH(CAST(doc AS BLOB)) FROM scenarios WHERE id = ?", (sid,)).fetchone()
            if row is None or db.execute("DELETE FROM scenarios WHERE id = ?", (sid,)).rowcount == 0:
                raise UnknownScenario(sid)
            self._count -= 1
            self._bytes -= int(row[0])

    def _check_room(self, extra: int) -> None:
        if self.max_bytes is not None and extra > 0 and self._bytes + extra > self.max_bytes:
            raise StoreFull(
                f"the saved scenarios would hold {self._bytes + extra} bytes, the server keeps at most "
                f"{self.max_bytes} (max_saved_bytes); delete some"
            )

    @property
    def usage(self) -> tuple[int, int]:
        """(scenarios, bytes of their documents) stored now."""
        with self._lock:
            return self._count, self._bytes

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
