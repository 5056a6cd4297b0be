"""Tests of agent/store.py: the SQLite concept store, its hierarchy and its VoxML export."""

from __future__ import annotations

import json
import os
import selectors
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from agent.core.concepts import Concept, Pattern
from agent.store import (STORE_SCHEMA, ConceptStore, StoreError, concept_from_voxml, concept_to_voxml)

REPO = Path(__file__).resolve().parents[1]

GREEN_STATIC = Pattern("always", "mos", ("landmark",), "=", "s")
RED_MOVING = Pattern("always", "mos", ("theme",), "=", "m")
SAME_DISTANCE = Pattern("step", "qdc", ("theme", "landmark"), "=")
CLOCKWISE = Pattern("always", "qtc_c3", ("theme", "landmark"), "=", "-")
STARTS_CLOSE = Pattern("initial", "qdc", ("theme", "landmark"), "<=", "close")
BACK_WHERE_STARTED = Pattern("start_end", "cardir", ("theme", "landmark"), "=")
ENDS_ADJACENT = Pattern("final", "qdc", ("theme", "landmark"), "=", "adjacent")


def concept(name, confirmed=(GREEN_STATIC, RED_MOVING), **kw):
    return Concept(name=name, roles=("theme", "landmark"), confirmed=tuple(confirmed), **kw)


AROUND = concept("around", (GREEN_STATIC, RED_MOVING, SAME_DISTANCE),
                 rejected=(ENDS_ADJACENT,), params={"qdc": {"bounds": [1.2, 3, 6]}},
                 extent={"qdc": {"changes": 0}}, provenance={"session": "s1", "text": "move the red block around the green block"},
                 demos=({"objects": ["red", "green"], "binding": {"theme": "red", "landmark": "green"}, "block_size": 0.05,
                         "source": "synthetic", "t": [0.0, 1.0], "pos": [[[0.1, 0.0], [0.0, 0.0]], [[0.0, 0.1], [0.0, 0.0]]],
                         "yaw": None},))
AROUND_CW = concept("around clockwise", (GREEN_STATIC, RED_MOVING, SAME_DISTANCE, CLOCKWISE))
MOVING = concept("move", (RED_MOVING,))


def subset_implies(child: Concept, parent: Concept) -> bool:
    """A sound implication for tests: the child confirms everything the parent does."""
    return set(parent.confirmed) <= set(child.confirmed)


@pytest.mark.parametrize("c", [AROUND, AROUND_CW, MOVING])
def test_store_put_get_round_trip(store, c):
    store.put(c)
    assert store.get(c.name).to_json() == c.to_json()
    assert store.names() == [c.name]
    assert c.name in store and len(store) == 1


@pytest.mark.parametrize("name", ["around"])
def test_store_put_is_upsert_and_keeps_created(tmp_path, name):
    ticks = iter([1000.0, 2000.0])
    with ConceptStore(tmp_path / "c.db", clock=lambda: next(ticks)) as s:
        s.put(concept(name))
        s.put(concept(name, (GREEN_STATIC,)))
        assert s.get(name).confirmed == (GREEN_STATIC,)
        assert s.timestamps(name) == (1_000_000, 2_000_000)
        assert s.names() == [name]


@pytest.mark.parametrize("missing", ["zigzag"])
def test_store_get_missing_is_none(store, missing):
    assert store.get(missing) is None
    assert store.forget(missing) is False


@pytest.mark.parametrize("names", [["around", "around clockwise", "move"]])
def test_store_all_and_names_sorted(store, names):
    for n in reversed(names):
        store.put(concept(n))
    assert store.names() == names
    assert [c.name for c in store.all()] == names


@pytest.mark.parametrize("n", [3])
def test_store_persists_across_reopen(tmp_path, n):
    path = tmp_path / "c.db"
    with ConceptStore(path) as s:
        for i in range(n):
            s.put(concept(f"c{i}"))
    with ConceptStore(path) as s:
        assert s.names() == [f"c{i}" for i in range(n)]
        assert s.integrity_check() == "ok"
        assert s._db().execute("PRAGMA journal_mode").fetchone()[0] == "wal"


@pytest.mark.parametrize("parent", ["around"])
def test_store_forget_moves_children_up(store, parent):
    store.put(MOVING)
    store.put(concept(parent, AROUND.confirmed, parent="move"))
    store.put(concept("around clockwise", AROUND_CW.confirmed, parent=parent))
    assert store.children(parent) == ["around clockwise"]
    assert store.forget(parent) is True
    assert store.get(parent) is None
    assert store.get("around clockwise").parent == "move"
    assert store.children("move") == ["around clockwise"]


@pytest.mark.parametrize("child, parent", [("around clockwise", "around")])
def test_store_set_parent(store, child, parent):
    store.put(AROUND)
    store.put(AROUND_CW)
    store.set_parent(child, parent)
    assert store.get(child).parent == parent and store.children(parent) == [child]
    with pytest.raises(StoreError, match="cycle") as err:
        store.set_parent(parent, child)
    assert err.value.code == "cycle"
    with pytest.raises(StoreError) as err:
        store.set_parent(child, "nowhere")
    assert err.value.code == "unknown_concept"
    store.set_parent(child, None)
    assert store.children(parent) == []


@pytest.mark.parametrize("implies", [subset_implies])
def test_store_update_hierarchy_most_specific_parent(store, implies):
    store.put(MOVING)
    store.put(AROUND)
    store.put(AROUND_CW)
    store.put(concept("equal to around", AROUND.confirmed))
    store.put(Concept("row", ("set",)))  # no confirmed patterns: never a parent
    result = store.update_hierarchy(implies)
    assert result["around clockwise"] == "around"  # not "move": "around" is more specific
    assert result["around"] == "move" and result["equal to around"] == "move"
    assert result["move"] is None and result["row"] is None
    assert store.get("around clockwise").parent == "around"
    assert store.children("move") == ["around", "equal to around"]
    assert store.children("row") == []


@pytest.mark.parametrize("c", [AROUND, AROUND_CW])
def test_store_voxml_round_trip(store, c):
    store.put(c)
    doc = json.loads(json.dumps(store.export_voxml(c.name)))
    assert doc["pred"] == c.name and doc["type"] == "program"
    assert doc["args"] == [{"role": "theme", "type": "physobj"}, {"role": "landmark", "type": "physobj"}]
    invariants = {p["key"] for p in doc["body"]["invariants"]}
    assert "always mos(landmark) = s" in invariants
    assert all("key" in p for p in doc["patterns"])
    assert concept_from_voxml(doc).to_json() == c.to_json()
    store.forget(c.name)
    assert store.import_voxml(doc).to_json() == c.to_json()
    assert store.get(c.name).to_json() == c.to_json()


@pytest.mark.parametrize("c", [concept("sections", (STARTS_CLOSE, GREEN_STATIC, SAME_DISTANCE, BACK_WHERE_STARTED, ENDS_ADJACENT))])
def test_store_voxml_body_sections(c):
    body = concept_to_voxml(c)["body"]
    assert [p["template"] for p in body["guards"]] == ["initial"]
    assert [p["template"] for p in body["invariants"]] == ["always", "step"]
    assert [p["template"] for p in body["goals"]] == ["start_end", "final"]
    doc = concept_to_voxml(c)
    del doc["patterns"]
    assert set(concept_from_voxml(doc).confirmed) == set(c.confirmed)


@pytest.mark.parametrize("mutate, message", [
    (lambda d: d.update(schema=99), "VoxML schema 99"),
    (lambda d: d.update(type="object"), "type"),
    (lambda d: d["patterns"][0].update(key="always mos(theme) = s"), "does not match"),
    (lambda d: d["patterns"][0].update(template="sometimes"), "unknown template"),
    (lambda d: d.update(args="theme"), "args"),
])
def test_store_voxml_import_rejects(mutate, message):
    doc = concept_to_voxml(AROUND)
    mutate(doc)
    with pytest.raises(StoreError, match=message) as err:
        concept_from_voxml(doc)
    assert err.value.code == "bad_voxml"


@pytest.mark.parametrize("content", [b"this is not a database, just some text\n" * 100, os.urandom(8192)])
def test_store_rejects_non_sqlite_file(tmp_path, content):
    path = tmp_path / "junk.db"
    path.write_bytes(content)
    with pytest.raises(StoreError, match="not a showme concept store") as err:
        ConceptStore(path).open()
    assert err.value.code == "not_a_store"
    assert path.read_bytes() == content  # never overwritten


@pytest.mark.parametrize("table", ["CREATE TABLE users (id INTEGER)"])
def test_store_rejects_other_sqlite_database(tmp_path, table):
    path = tmp_path / "other.db"
    with sqlite3.connect(path) as db:
        db.execute(table)
    with pytest.raises(StoreError, match="no meta table") as err:
        ConceptStore(path).open()
    assert err.value.code == "not_a_store"


@pytest.mark.parametrize("version", [STORE_SCHEMA + 1, 99])
def test_store_refuses_newer_schema(tmp_path, version):
    path = tmp_path / "c.db"
    with ConceptStore(path) as s:
        s.put(AROUND)
    with sqlite3.connect(path) as db:
        db.execute("UPDATE meta SET value=? WHERE key='schema'", (str(version),))
    with pytest.raises(StoreError, match=f"newer showme \\(store schema {version}\\)") as err:
        ConceptStore(path).open()
    assert err.value.code == "schema_too_new"


@pytest.mark.parametrize("doc", ['{"schema": 7, "name": "x", "roles": []}', "not json"])
def test_store_bad_document_is_coded(store, doc):
    store.put(AROUND)
    with store._transaction() as db:
        db.execute("UPDATE concepts SET doc=? WHERE name='around'", (doc,))
    with pytest.raises(StoreError, match="concept 'around'") as err:
        store.get("around")
    assert err.value.code == "bad_document"


@pytest.mark.parametrize("op", ["get", "put"])
def test_store_closed_raises(tmp_path, op):
    s = ConceptStore(tmp_path / "c.db")
    with pytest.raises(StoreError) as err:
        s.get("x") if op == "get" else s.put(AROUND)
    assert err.value.code == "closed"


@pytest.mark.parametrize("n_threads, n_each", [(4, 25)])
def test_store_threads_put_concurrently(store, n_threads, n_each):
    errors: list[BaseException] = []

    def work(k: int) -> None:
        try:
            for i in range(n_each):
                store.put(concept(f"t{k}-{i}"))
                assert store.get(f"t{k}-{i}") is not None
        except BaseException as err:  # collected and re-raised in the test thread
            errors.append(err)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert errors == []
    assert len(store.names()) == n_threads * n_each
    assert store.integrity_check() == "ok"


_WRITER = """
import sys
from agent.core.concepts import Concept, Pattern
from agent.store import ConceptStore
p = Pattern("always", "mos", ("theme",), "=", "m")
demo = {"objects": ["a"], "binding": {}, "block_size": 0.05, "source": "synthetic",
        "t": list(range(200)), "pos": [[[0.01 * i, 0.0]] for i in range(200)], "yaw": None}
with ConceptStore(sys.argv[1]) as store:
    i = 0
    while True:
        store.put(Concept(name=f"c{i:06d}", roles=("theme",), confirmed=(p,), demos=(demo,)))
        sys.stdout.write(f"{i}\\n")
        sys.stdout.flush()
        i += 1
"""


@pytest.mark.parametrize("n_acked", [60])
def test_store_survives_sigkill(tmp_path, n_acked):
    path = tmp_path / "c.db"
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    child = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, env=env, cwd=REPO)
    acked: list[int] = []
    try:
        sel = selectors.DefaultSelector()
        sel.register(child.stdout, selectors.EVENT_READ)
        buf = b""
        deadline = time.monotonic() + 60
        while len(acked) < n_acked:
            remaining = deadline - time.monotonic()
            assert remaining > 0, "the writer did not acknowledge puts in time"
            if not sel.select(timeout=remaining):
                continue
            chunk = os.read(child.stdout.fileno(), 65536)
            assert chunk, f"the writer died: {child.stderr.read().decode()}"
            buf += chunk
            *lines, buf = buf.split(b"\n")
            acked += [int(line) for line in lines]
        os.kill(child.pid, signal.SIGKILL)  # mid-write: it keeps putting until killed
    finally:
        if child.poll() is None:
            child.kill()
        child.wait(timeout=30)
        child.stdout.close()
        child.stderr.close()
    assert child.returncode == -signal.SIGKILL
    with ConceptStore(path) as s:
        assert s.integrity_check() == "ok"
        names = set(s.names())
        assert {f"c{i:06d}" for i in acked} <= names
        assert all(s.get(f"c{i:06d}").demos for i in acked[-3:])


def test_preferred_patterns_round_trip_through_json_and_voxml():
    from agent.store import concept_from_voxml, concept_to_voxml
    pref = Pattern("step", "move_dir", ("theme",), "=")
    c = Concept(name="c", roles=("theme", "landmark"), confirmed=(Pattern("always", "mos", ("landmark",), "=", "s"),),
                preferred=(pref,))
    assert Concept.from_json(c.to_json()).preferred == (pref,)
    assert concept_from_voxml(concept_to_voxml(c)).preferred == (pref,)
    old = c.to_json()
    del old["preferred"]
    assert Concept.from_json(old).preferred == ()
