"""The SQLite store of saved scenarios: CRUD, persistence across instances, WAL, transactions, threads."""

from __future__ import annotations

import sqlite3
import threading

import pytest

from app.store import ScenarioStore, UnknownScenario

DOC = {"name": "s", "map": {"rows": ["...."]}, "robots": [{"id": "a", "start": [0.5, 0.5], "goal": [3.5, 0.5]}]}


def test_create_get_list_replace_delete(tmp_path):
    with ScenarioStore(tmp_path / "db.sqlite3") as store:
        a = store.create(DOC)
        assert (a.name, a.robots, a.doc) == ("s", 1, DOC) and a.created == a.updated
        assert store.get(a.id) == a
        b = store.create({**DOC, "name": "t"})
        assert [(s.id, s.name, s.doc) for s in store.list()] == [(a.id, "s", None), (b.id, "t", None)]
        two = {**DOC, "name": "u", "robots": DOC["robots"] * 2}
        r = store.replace(a.id, two)
        assert (r.name, r.robots, r.created, r.doc) == ("u", 2, a.created, two) and r.updated >= a.updated
        assert store.get(a.id).doc == two
        store.delete(a.id)
        assert [s.id for s in store.list()] == [b.id]
        for call in (store.get, store.delete, lambda sid: store.replace(sid, DOC)):
            with pytest.raises(UnknownScenario, match="no saved scenario 'nope'"):
                call("nope")


def test_scenarios_survive_reopening_and_the_file_is_in_wal_mode(tmp_path):
    path = tmp_path / "sub" / "db.sqlite3"  # the folder is created
    with ScenarioStore(path) as store:
        sid = store.create(DOC).id
    with ScenarioStore(path) as store:
        assert store.get(sid).doc == DOC
    with sqlite3.connect(path) as db:
        assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        assert db.execute("PRAGMA user_version").fetchone()[0] == 1


def test_a_failed_write_changes_nothing(tmp_path):
    with ScenarioStore(tmp_path / "db.sqlite3") as store:
        sid = store.create(DOC).id
        with pytest.raises(KeyError):
            store.replace(sid, {"name": "no robots"})  # fails inside the transaction
        assert store.get(sid).doc == DOC and store.create(DOC).id != sid  # and the store still works


def test_writers_in_many_threads(tmp_path):
    store = ScenarioStore(tmp_path / "db.sqlite3")
    ids: list[str] = []

    def write(k):
        for i in range(20):
            ids.append(store.create({**DOC, "name": f"{k}-{i}"}).id)

    threads = [threading.Thread(target=write, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(set(ids)) == 160 and {s.id for s in store.list()} == set(ids)
    store.close()


def test_a_newer_schema_is_refused(tmp_path):
    path = tmp_path / "db.sqlite3"
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA user_version=99")
    with pytest.raises(RuntimeError, match="newer"):
        ScenarioStore(path)


def test_an_in_memory_store():
    with ScenarioStore(":memory:") as store:
        assert store.get(store.create(DOC).id).doc == DOC


def test_the_store_keeps_a_bounded_count_and_size(tmp_path):
    """Issue 22: 40 saves of 1 MiB grew an unbounded store by 39 MB in 2.5 s."""
    from app.store import StoreFull, TooManyScenarios

    doc = {"name": "n", "robots": [], "blob": "x" * 1000}
    with ScenarioStore(tmp_path / "s.sqlite3", max_count=3, max_bytes=2500) as store:
        a = store.create(doc)
        store.create(doc)
        with pytest.raises(StoreFull, match="max_saved_bytes"):
            store.create(doc)  # a third of 1 kB would pass 2500 bytes
        store.replace(a.id, {**doc, "blob": "y" * 10})  # smaller: room again
        small = store.create({**doc, "blob": ""})
        with pytest.raises(TooManyScenarios, match="max_saved_scenarios"):
            store.create({**doc, "blob": ""})
        with pytest.raises(StoreFull):
            store.replace(small.id, {**doc, "blob": "z" * 2000})
        store.delete(small.id)
        count, size = store.usage
        assert count == 2 and size < 2500
    with ScenarioStore(tmp_path / "s.sqlite3", max_count=3, max_bytes=2500) as store:
        assert store.usage == (count, size)  # counted again when reopened
