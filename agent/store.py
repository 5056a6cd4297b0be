"""The concept store: learned concepts as JSON documents in SQLite, and their VoxML export.

One file, stdlib `sqlite3`, WAL journal with synchronous=FULL, so a `put` that returned
survives a crash of the process (SIGKILL) and of the machine. Each concept is one row: its
name (primary key), its document (Concept.to_json(), which carries its own `schema`, with
the demonstrations inside), its parent name (mirrored from the document for queries) and
created/updated times in milliseconds. A `meta` table holds the store's schema version; a
store written by a newer showme is refused with a clear error, never rewritten.

Beside the concepts, the store keeps the agent's dialogue sessions (Session.snapshot documents,
written after every turn on a second connection with synchronous=NORMAL: they survive a crash
of the process, a power cut may lose the last turns) and the names of forgotten concepts with
the time they were forgotten, so that agents replicating concepts to each other agree on which
change came last. An agent opens its store `exclusive`: a lock file next to it
(`<store>.lock`, fcntl.flock, released by the kernel when the process dies, even by SIGKILL)
keeps a second agent from writing the same store.

The format is described in docs/concepts.md.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import logging
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from agent.core.concepts import CONCEPT_SCHEMA, Concept, Pattern, PatternError

_LOGGER = logging.getLogger(__name__)

STORE_SCHEMA = 1
"""Version of the store's tables (not of the concept documents, which carry their own)."""

VOXML_SCHEMA = 1
"""Version of the VoxML-like export document."""

ROLE_TYPES: Mapping[str, str] = {"theme": "physobj", "landmark": "physobj", "landmark2": "physobj", "set": "physobj[]",
                                 "last_moved": "physobj", "next_moved": "physobj"}
"""VoxML argument type of each concept role; unknown roles export as 'physobj'."""

BODY_SECTIONS: Mapping[str, tuple[str, ...]] = {
    "guards": ("initial",),
    "invariants": ("always", "step"),
    "goals": ("final", "start_end"),
}
"""Which pattern templates go in which part of the VoxML program body."""


class StoreError(Exception):
    """A store that cannot be used, with a code: not_a_store, schema_too_new, bad_document,
    unknown_concept, cycle, bad_voxml, closed, locked."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code
        self.message = message

    def __str__(self) -> str:
        return f"{self.code}: {self.message}"


_TABLES = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS concepts (
    name TEXT PRIMARY KEY,
    doc TEXT NOT NULL,
    parent TEXT,
    created_ms INTEGER NOT NULL,
    updated_ms INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS concepts_parent ON concepts(parent);
"""

_SERVICE_TABLES = """
CREATE TABLE IF NOT EXISTS forgotten (name TEXT PRIMARY KEY, deleted_ms INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS sessions (
    sid TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    seq INTEGER NOT NULL,
    doc TEXT,
    updated_ms INTEGER NOT NULL
);
"""
"""Tables added after schema 1 was published; older showme versions ignore them."""


class ConceptStore:
    """The concept store (one SQLite file); a context manager, safe to share between threads.

    All access goes through one connection guarded by a lock: SQLite serialises writers
    anyway, and one connection keeps every put in one well-defined order.
    """

    def __init__(self, path: str | os.PathLike[str], clock: Callable[[], float] = time.time, *,
                 exclusive: bool = False) -> None:
        self.path = os.fspath(path)
        self._clock = clock
        self._lock = threading.RLock()
        self._conn: sqlite3.Connection | None = None
        self.exclusive = exclusive
        """Hold the store's lock file while open: one writing agent per store."""
        self._lockfile: Any = None
        self._sessions_lock = threading.Lock()
        self._sessions_conn: sqlite3.Connection | None = None

    # lifecycle ---------------------------------------------------------------

    def __enter__(self) -> "ConceptStore":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _take_lock(self) -> None:
        lockfile = open(self.path + ".lock", "a+")
        try:
            fcntl.flock(lockfile.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lockfile.seek(0)
            holder = lockfile.read().strip() or "another process"
            lockfile.close()
            raise StoreError("locked", f"{self.path} is in use by another showme agent ({holder}); "
                             f"two agents must not write one store: give each its own --store "
                             f"(agents on one bus share their concepts over zenoh)") from None
        lockfile.seek(0)
        lockfile.truncate()
        lockfile.write(f"pid {os.getpid()}\n")
        lockfile.flush()
        self._lockfile = lockfile

    def open(self) -> None:
        with self._lock:
            if self._conn is not None:
                return
            if self.exclusive:
                self._take_lock()
            try:
                self._open()
            except BaseException:
                self._release_lock()
                raise

    def _release_lock(self) -> None:
        if self._lockfile is not None:
            self._lockfile.close()  # closing the file releases the flock
            self._lockfile = None

    def _open(self) -> None:
        conn = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False, timeout=30.0)
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=FULL")
            self._init_schema(conn)
        except sqlite3.DatabaseError as err:
            conn.close()
            raise StoreError("not_a_store", f"{self.path} is not a showme concept store (not an SQLite database: {err})") from None
        except StoreError:
            conn.close()
            raise
        self._conn = conn
        sessions = sqlite3.connect(self.path, isolation_level=None, check_same_thread=False, timeout=30.0)
        sessions.execute("PRAGMA synchronous=NORMAL")
        self._sessions_conn = sessions

    def close(self) -> None:
        with self._lock:
            if self._conn is not None:
                self._conn.close()
                self._conn = None
            with self._sessions_lock:
                if self._sessions_conn is not None:
                    self._sessions_conn.close()
                    self._sessions_conn = None
            self._release_lock()

    def _init_schema(self, conn: sqlite3.Connection) -> None:
        tables = {row[0] for row in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
        if "meta" not in tables:
            if tables - {"concepts"}:
                raise StoreError("not_a_store", f"{self.path} is an SQLite database but not a showme concept store "
                                 f"(it has tables {', '.join(sorted(tables))} and no meta table)")
            conn.execute("BEGIN IMMEDIATE")
            try:
                for statement in _TABLES.strip().split(";"):
                    if statement.strip():
                        conn.execute(statement)
                conn.execute("INSERT OR IGNORE INTO meta(key, value) VALUES ('schema', ?)", (str(STORE_SCHEMA),))
                conn.execute("COMMIT")
            except BaseException:
                conn.execute("ROLLBACK")
                raise
        row = conn.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
        try:
            version = int(row[0]) if row is not None else None
        except ValueError:
            version = None
        if version is None:
            raise StoreError("not_a_store", f"{self.path} has a meta table without a schema version")
        if version > STORE_SCHEMA:
            raise StoreError("schema_too_new", f"{self.path} was written by a newer showme (store schema {version}); "
                             f"this version reads store schema {STORE_SCHEMA}. Upgrade showme to open it.")
        conn.executescript(_SERVICE_TABLES)

    def _db(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError("closed", "the concept store is closed: use it inside `with ConceptStore(path) as store:`")
        return self._conn

    def _transaction(self) -> "_Tx":
        return _Tx(self._db(), self._lock)

    # reading -----------------------------------------------------------------

    def _decode(self, name: str, doc: str) -> Concept:
        try:
            return Concept.from_json(json.loads(doc))
        except (ValueError, PatternError) as err:
            raise StoreError("bad_document", f"concept {name!r} in {self.path} cannot be read: {err}") from None

    def get(self, name: str) -> Concept | None:
        """The concept called `name`, or None."""
        with self._lock:
            row = self._db().execute("SELECT doc FROM concepts WHERE name=?", (name,)).fetchone()
        return None if row is None else self._decode(name, row[0])

    def names(self) -> list[str]:
        """All concept names, sorted."""
        with self._lock:
            return [r[0] for r in self._db().execute("SELECT name FROM concepts ORDER BY name")]

    def all(self) -> list[Concept]:
        """All concepts, sorted by name."""
        with self._lock:
            rows = self._db().execute("SELECT name, doc FROM concepts ORDER BY name").fetchall()
        return [self._decode(n, d) for n, d in rows]

    def __iter__(self) -> Iterator[Concept]:
        return iter(self.all())

    def __contains__(self, name: object) -> bool:
        with self._lock:
            return self._db().execute("SELECT 1 FROM concepts WHERE name=?", (name,)).fetchone() is not None

    def __len__(self) -> int:
        with self._lock:
            return int(self._db().execute("SELECT COUNT(*) FROM concepts").fetchone()[0])

    def children(self, name: str) -> list[str]:
        """Names of the concepts whose parent is `name`, sorted."""
        with self._lock:
            return [r[0] for r in self._db().execute("SELECT name FROM concepts WHERE parent=? ORDER BY name", (name,))]

    def timestamps(self, name: str) -> tuple[int, int] | None:
        """(created_ms, updated_ms) of a concept, or None."""
        with self._lock:
            row = self._db().execute("SELECT created_ms, updated_ms FROM concepts WHERE name=?", (name,)).fetchone()
        return None if row is None else (int(row[0]), int(row[1]))

    # writing -----------------------------------------------------------------

    def put(self, concept: Concept, updated_ms: int | None = None) -> None:
        """Insert or replace a concept, atomically and durably (returns after the commit);
        `updated_ms` (default now) is when it was learned, for replicas that arrive later."""
        doc = json.dumps(concept.to_json(), sort_keys=True, allow_nan=False)
        now = int(self._clock() * 1000) if updated_ms is None else int(updated_ms)
        with self._transaction() as db:
            db.execute("DELETE FROM forgotten WHERE name=?", (concept.name,))
            db.execute(
                "INSERT INTO concepts(name, doc, parent, created_ms, updated_ms) VALUES (?, ?, ?, ?, ?) "
                "ON CONFLICT(name) DO UPDATE SET doc=excluded.doc, parent=excluded.parent, updated_ms=excluded.updated_ms",
                (concept.name, doc, concept.parent, now, now),
            )

    def forget(self, name: str) -> bool:
        """Delete a concept; its children move up to its parent. Whether it existed."""
        with self._transaction() as db:
            row = db.execute("SELECT doc FROM concepts WHERE name=?", (name,)).fetchone()
            if row is None:
                return False
            grandparent = self._decode(name, row[0]).parent
            for child_name, child_doc in db.execute("SELECT name, doc FROM concepts WHERE parent=?", (name,)).fetchall():
                child = dataclasses.replace(self._decode(child_name, child_doc), parent=grandparent)
                self._write(db, child)
            db.execute("DELETE FROM concepts WHERE name=?", (name,))
            db.execute("INSERT OR REPLACE INTO forgotten(name, deleted_ms) VALUES (?, ?)",
                       (name, int(self._clock() * 1000)))
            return True

    def changed_ms(self, name: str) -> int | None:
        """When `name` was last learned or forgotten (ms), or None if this store never had it."""
        with self._lock:
            db = self._db()
            row = db.execute("SELECT updated_ms FROM concepts WHERE name=?", (name,)).fetchone()
            gone = db.execute("SELECT deleted_ms FROM forgotten WHERE name=?", (name,)).fetchone()
        times = [int(r[0]) for r in (row, gone) if r is not None]
        return max(times) if times else None

    def merge(self, name: str, concept: Concept | None, updated_ms: int) -> bool:
        """Apply another agent's change to `name` (a concept learned, or None: forgotten at
        `updated_ms`) when it is newer than what this store has; whether it was applied."""
        with self._lock:
            known = self.changed_ms(name)
            if known is not None and known >= updated_ms:
                return False
            if concept is not None:
                self.put(concept, updated_ms=updated_ms)
            else:
                with self._transaction() as db:
                    db.execute("DELETE FROM concepts WHERE name=?", (name,))
                    db.execute("INSERT OR REPLACE INTO forgotten(name, deleted_ms) VALUES (?, ?)", (name, int(updated_ms)))
            return True

    def forgotten(self) -> dict[str, int]:
        """Forgotten concept names and when they were forgotten (ms)."""
        with self._lock:
            return {r[0]: int(r[1]) for r in self._db().execute("SELECT name, deleted_ms FROM forgotten")}

    # sessions ----------------------------------------------------------------

    def _sessions_db(self) -> sqlite3.Connection:
        if self._sessions_conn is None:
            raise StoreError("closed", "the concept store is closed: use it inside `with ConceptStore(path) as store:`")
        return self._sessions_conn

    def put_session(self, sid: str, owner: str, seq: int, doc: Mapping[str, Any] | None) -> bool:
        """Keep a session's snapshot (None: the session ended) unless a newer one (a larger seq) is
        kept already; whether it was written."""
        text = None if doc is None else json.dumps(doc, sort_keys=True, allow_nan=False)
        with self._sessions_lock:
            db = self._sessions_db()
            db.execute("BEGIN IMMEDIATE")
            try:
                row = db.execute("SELECT seq, doc FROM sessions WHERE sid=?", (sid,)).fetchone()
                if row is not None and (int(row[0]) > seq or (int(row[0]) == seq and (row[1] is None or doc is not None))):
                    db.execute("COMMIT")
                    return False
                db.execute("INSERT OR REPLACE INTO sessions(sid, owner, seq, doc, updated_ms) VALUES (?, ?, ?, ?, ?)",
                           (sid, owner, int(seq), text, int(self._clock() * 1000)))
                db.execute("COMMIT")
                return True
            except BaseException:
                db.execute("ROLLBACK")
                raise

    def session(self, sid: str) -> tuple[str, int, dict[str, Any] | None] | None:
        """(owner, seq, snapshot or None once ended) of a kept session, or None."""
        with self._sessions_lock:
            row = self._sessions_db().execute("SELECT owner, seq, doc FROM sessions WHERE sid=?", (sid,)).fetchone()
        if row is None:
            return None
        return row[0], int(row[1]), None if row[2] is None else json.loads(row[2])

    def sessions(self) -> dict[str, tuple[str, int, dict[str, Any] | None]]:
        """Every kept session: sid -> (owner, seq, snapshot or None once ended)."""
        with self._sessions_lock:
            rows = self._sessions_db().execute("SELECT sid, owner, seq, doc FROM sessions").fetchall()
        return {r[0]: (r[1], int(r[2]), None if r[3] is None else json.loads(r[3])) for r in rows}

    def _write(self, db: sqlite3.Connection, concept: Concept) -> None:
        db.execute("UPDATE concepts SET doc=?, parent=?, updated_ms=? WHERE name=?",
                   (json.dumps(concept.to_json(), sort_keys=True, allow_nan=False), concept.parent,
                    int(self._clock() * 1000), concept.name))

    def set_parent(self, name: str, parent: str | None) -> None:
        """Make `parent` the parent of `name` (None: a root). Refuses unknown names and cycles."""
        with self._transaction() as db:
            docs = dict(db.execute("SELECT name, doc FROM concepts").fetchall())
            if name not in docs:
                raise StoreError("unknown_concept", f"no concept {name!r}; known: {', '.join(sorted(docs)) or 'none'}")
            if parent is not None:
                if parent not in docs:
                    raise StoreError("unknown_concept", f"no concept {parent!r} to be the parent of {name!r}")
                parents = dict(db.execute("SELECT name, parent FROM concepts").fetchall())
                seen, at = set(), parent
                while at is not None and at not in seen:
                    if at == name:
                        raise StoreError("cycle", f"making {parent!r} the parent of {name!r} would make a cycle")
                    seen.add(at)
                    at = parents.get(at)
            self._write(db, dataclasses.replace(self._decode(name, docs[name]), parent=parent))

    def update_hierarchy(self, implies: Callable[[Concept, Concept], bool]) -> dict[str, str | None]:
        """Set each concept's parent to the most specific other concept it strictly implies.

        `implies(a, b)` says whether a's confirmed patterns imply b's (agent.core.scoring
        provides it). A concept is a candidate parent of c when implies(c, p) and not
        implies(p, c) (equivalent concepts do not parent each other) and p has confirmed
        patterns (an empty concept is implied by everything and says nothing). The most
        specific candidate is the one that implies the most other candidates (ties: by name).
        Returns name -> parent for every concept; writes all changes in one transaction.
        """
        with self._transaction() as db:
            rows = db.execute("SELECT name, doc FROM concepts ORDER BY name").fetchall()
            concepts = {n: self._decode(n, d) for n, d in rows}
            names = sorted(concepts)
            imp = {(a, b): a != b and bool(implies(concepts[a], concepts[b])) for a in names for b in names}
            result: dict[str, str | None] = {}
            for c in names:
                cands = [p for p in names if p != c and concepts[p].confirmed and imp[(c, p)] and not imp[(p, c)]]
                best = None
                if cands:
                    best = max(cands, key=lambda p: (sum(imp[(p, q)] for q in cands if q != p), [-ord(ch) for ch in p]))
                result[c] = best
                if concepts[c].parent != best:
                    self._write(db, dataclasses.replace(concepts[c], parent=best))
            return result

    # VoxML -------------------------------------------------------------------

    def export_voxml(self, name: str) -> dict[str, Any]:
        """The concept as a VoxML-like program document (see `concept_to_voxml`)."""
        concept = self.get(name)
        if concept is None:
            raise StoreError("unknown_concept", f"no concept {name!r}; known: {', '.join(self.names()) or 'none'}")
        return concept_to_voxml(concept)

    def import_voxml(self, doc: Mapping[str, Any]) -> Concept:
        """Recreate a concept from its VoxML export and put it in the store."""
        concept = concept_from_voxml(doc)
        self.put(concept)
        return concept

    def integrity_check(self) -> str:
        """SQLite's PRAGMA integrity_check ('ok' when sound)."""
        with self._lock:
            return str(self._db().execute("PRAGMA integrity_check").fetchone()[0])


class _Tx:
    """BEGIN IMMEDIATE ... COMMIT under the store's lock; ROLLBACK on any exception."""

    def __init__(self, conn: sqlite3.Connection, lock: threading.RLock) -> None:
        self._conn, self._lock = conn, lock

    def __enter__(self) -> sqlite3.Connection:
        self._lock.acquire()
        try:
            self._conn.execute("BEGIN IMMEDIATE")
        except BaseException:
            self._lock.release()
            raise
        return self._conn

    def __exit__(self, exc_type: object, *exc: object) -> None:
        try:
            self._conn.execute("COMMIT" if exc_type is None else "ROLLBACK")
        finally:
            self._lock.release()


def _pattern_entry(p: Pattern) -> dict[str, Any]:
    return {**p.to_json(), "key": p.key}


def concept_to_voxml(concept: Concept) -> dict[str, Any]:
    """{"pred", "type": "program", "args", "body": {guards, invariants, goals}, "patterns", ...}.

    Each pattern is Pattern.to_json() plus its `key`. Everything else of the concept
    (rejected patterns, params, extent, demos, parent) rides along, so the import is exact.
    """
    body = {section: [_pattern_entry(p) for p in concept.confirmed if p.template in templates]
            for section, templates in BODY_SECTIONS.items()}
    return {
        "schema": VOXML_SCHEMA,
        "pred": concept.name,
        "type": "program",
        "args": [{"role": role, "type": ROLE_TYPES.get(role, "physobj")} for role in concept.roles],
        "body": body,
        "patterns": [_pattern_entry(p) for p in concept.confirmed],
        "rejected": [_pattern_entry(p) for p in concept.rejected],
        "preferred": [_pattern_entry(p) for p in concept.preferred],
        "params": dict(concept.params),
        "extent": dict(concept.extent),
        "parent": concept.parent,
        "provenance": dict(concept.provenance),
        "demos": list(concept.demos),
        "concept_schema": CONCEPT_SCHEMA,
    }


def _patterns(entries: Any, where: str) -> tuple[Pattern, ...]:
    if not isinstance(entries, list):
        raise StoreError("bad_voxml", f"{where} must be a list of patterns")
    out = []
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise StoreError("bad_voxml", f"{where}[{i}] is not a pattern object")
        try:
            pattern = Pattern.from_json(entry)
        except (PatternError, TypeError) as err:
            raise StoreError("bad_voxml", f"{where}[{i}]: {err}") from None
        if "key" in entry and entry["key"] != pattern.key:
            raise StoreError("bad_voxml", f"{where}[{i}]: key {entry['key']!r} does not match the pattern ({pattern.key!r})")
        out.append(pattern)
    return tuple(out)


def concept_from_voxml(doc: Mapping[str, Any]) -> Concept:
    """The Concept a `concept_to_voxml` document describes (StoreError bad_voxml if malformed)."""
    if not isinstance(doc, Mapping):
        raise StoreError("bad_voxml", "a VoxML concept document is a JSON object")
    if doc.get("schema") != VOXML_SCHEMA:
        raise StoreError("bad_voxml", f"VoxML schema {doc.get('schema')!r} is not supported; this version reads {VOXML_SCHEMA}")
    if doc.get("type") != "program" or not isinstance(doc.get("pred"), str):
        raise StoreError("bad_voxml", "a VoxML concept needs \"pred\" (its name) and \"type\": \"program\"")
    args = doc.get("args", [])
    if not isinstance(args, list) or not all(isinstance(a, Mapping) and "role" in a for a in args):
        raise StoreError("bad_voxml", "\"args\" must be a list of {\"role\", \"type\"} objects")
    if "patterns" in doc:
        confirmed = _patterns(doc["patterns"], "patterns")
    else:
        body = doc.get("body") or {}
        confirmed = tuple(p for section in BODY_SECTIONS for p in _patterns(body.get(section, []), f"body.{section}"))
    try:
        return Concept(
            name=doc["pred"],
            roles=tuple(str(a["role"]) for a in args),
            confirmed=confirmed,
            rejected=_patterns(doc.get("rejected", []), "rejected"),
            preferred=_patterns(doc.get("preferred", []), "preferred"),
            params=dict(doc.get("params") or {}),
            demos=tuple(doc.get("demos") or ()),
            extent=dict(doc.get("extent") or {}),
            parent=doc.get("parent"),
            provenance=dict(doc.get("provenance") or {}),
        )
    except (TypeError, ValueError) as err:
        raise StoreError("bad_voxml", f"cannot build the concept: {err}") from None
