"""The agent's zenoh adapter (DESIGN.md section 5): a registry of sessions, serving the dialogue keys.

Queryables dialogue/start, dialogue/start/<owner>, dialogue/teach/<owner>, dialogue/end,
dialogue/end/<owner>, concepts, concepts/<name>, replica/sync and agent/<instance>/info; subscribers on dialogue/input/*, demo/*
and the replica keys; publications on dialogue/turn/<sid>, dialogue/state/<sid>,
dialogue/progress/<sid>, error/agent/<sid> and replica/*; the liveliness token alive/agent/<instance>.

Concurrency: zenoh callbacks only hand work over. Each session has a lane: its inputs are
handled in arrival order, one at a time, on a shared thread pool, so different sessions run in
parallel and one session's planning or physics never holds up another's text turns. Queries
(start, end, concepts) run on the bus Server's worker. Performances share one table: they take
turns (a lock), while everything else goes on. What a session says before a performance is
published before the performance starts; progress comes on dialogue/progress/<sid> while it runs.

Ownership: several agents may serve one bus (behind a router, on several machines). Exactly one
owns each session: the agent that created it, while it is alive; then the live agent that ranks
first for the session id (rendezvous hashing over the alive/agent/* tokens). dialogue/start is
declared incomplete, so zenoh hands it to every agent; only the one that ranks first for the
request answers, with a session id that it ranks first for itself. Every agent keeps its own
store (one writer per store); sessions (after every turn) and concepts (when learned or
forgotten) are copied to the other agents on replica/*, so a concept learned through one agent
is known to all, and the sessions of an agent that dies continue on another.

Durability: a session's snapshot (agent.session.Session.snapshot) is written to the store after
every input, before the reply is published; after a restart the session continues where it
was. One catch point per inbound message: a query gets an error reply, a publication an
error/agent/<sid> message and, in a session, a polite turn; the service goes on.
"""

from __future__ import annotations

import collections
import hashlib
import json
import logging
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import zenoh

from agent.bus.keys import ANY, BadId, Keys, check_id, check_owner, default_instance, owner_of, slug
from agent.bus.messages import (
    DEMO_MAX_BYTES,
    MAX_BYTES,
    Act,
    ConceptDoc,
    ConceptList,
    ConceptSummary,
    DemoMessage,
    DialogueEnd,
    DialogueEnded,
    DialogueInput,
    DialogueStarted,
    DialogueStartRequest,
    DialogueState,
    DialogueTurn,
    Expects,
    MessageError,
    Question,
    ReplicaConcept,
    ReplicaSession,
    SimProgress,
    decode,
    encode,
    encoding_of,
    error_body,
    from_json,
)
from agent.bus.node import Node, Request
from agent.client import NO_TURN_CODES
from agent.core.concepts import Concept, Demonstration, DemoError
from agent.core.scoring import concept_implies
from agent.records import record_key, record_message
from agent.session import Performer, Reply, Session
from nlg import replies
from sim.scene import Scene

_LOGGER = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 300.0
"""A session waiting for the user this long without a turn goes back to idle."""

SESSION_TTL_S = 24 * 3600.0
"""A session without any input this long is ended (it no longer counts against the limits)."""

MAX_SESSIONS = 1000
"""Sessions open at once on one agent; dialogue/start beyond this is refused (too_many_sessions)."""

MAX_SESSIONS_PER_CLIENT = 50
"""Sessions one client (the owner in dialogue/start/<owner>, else the request's `source`) may have open at
once (too_many_sessions); requests that name neither count only against MAX_SESSIONS."""

MAX_UTTERANCE_CHARS = 2000
"""Longest dialogue.input text (characters) the agent reads; longer is too_long."""

MAX_DEMO_FRAMES = 5000
"""Most frames in one demonstration (sim.capture records at most 5,000: 120 s at 30 Hz and more); too_many_frames."""

MAX_DEMO_OBJECTS = 20
"""Most objects in one demonstration; too_many_objects."""

MAX_PENDING_INPUTS = 64
"""Inputs of one session waiting to be handled; more are refused with busy until it catches up."""

WORKERS = 32
"""Threads that handle sessions' inputs (each session uses one at a time)."""

REPLICA_SYNC_TIMEOUT_S = 5.0
"""How long a starting agent waits for the other agents' replicas."""

AGENT_ERROR_CODES = ("unknown_session", "too_many_sessions", "not_found", "bad_demo", "too_long", "too_many_frames",
                     "too_many_objects", "session_mismatch", "not_owner", "busy", "internal")
"""Codes of the agent beyond the decoding ones (docs/api.md)."""



def rank(instance: str, sid: str) -> int:
    """Rendezvous weight of an agent for a session id: the live agent with the largest owns it."""
    return int.from_bytes(hashlib.blake2b(f"{instance}\0{sid}".encode(), digest_size=8).digest(), "big")


def first_agent(sid: str, agents: Iterable[str]) -> str:
    """The agent (instance) that ranks first for `sid` among `agents`."""
    return max(agents, key=lambda inst: (rank(inst, sid), inst))


class _Lane:
    """One session's inputs: handled in order, one at a time, on the shared pool."""

    def __init__(self, pool: ThreadPoolExecutor) -> None:
        self.pool = pool
        self.items: collections.deque[Callable[[], None]] = collections.deque()
        self.lock = threading.Lock()
        self.running = False

    def submit(self, fn: Callable[[], None], limit: int | None = None) -> bool:
        """Queue fn; False when `limit` inputs wait already."""
        with self.lock:
            if limit is not None and len(self.items) >= limit:
                return False
            self.items.append(fn)
            if self.running:
                return True
            self.running = True
        self.pool.submit(self._drain)
        return True

    def _drain(self) -> None:
        while True:
            with self.lock:
                if not self.items:
                    self.running = False
                    return
                fn = self.items.popleft()
            try:
                fn()
            except Exception:
                _LOGGER.exception("a session's input failed")


class Membership:
    """The live agents on the bus (their alive/agent/<instance> tokens), this one included."""

    def __init__(self, session: zenoh.Session, keys: Keys, me: str, on_change: Callable[[set[str], set[str]], None]):
        self.me = me
        self.on_change = on_change
        self._lock = threading.Lock()
        self._live = {me}
        self._keys = keys
        self._subscriber = session.liveliness().declare_subscriber(keys.alive("agent", ANY), self._on_token,
                                                                   history=True)

    @property
    def live(self) -> frozenset[str]:
        with self._lock:
            return frozenset(self._live)

    def _on_token(self, sample: zenoh.Sample) -> None:
        try:
            _name, ids = self._keys.parse(str(sample.key_expr))
        except BadId:
            return
        inst = ids.get("instance")
        if inst is None or inst == self.me:
            return
        with self._lock:
            before = set(self._live)
            if sample.kind == zenoh.SampleKind.DELETE:
                self._live.discard(inst)
            else:
                self._live.add(inst)
            after = set(self._live)
        if after != before:
            self.on_change(before, after)

    def close(self) -> None:
        try:
            self._subscriber.undeclare()
        except zenoh.ZError:
            pass


class _ReplicatingStore:
    """The store as sessions see it: every concept learned or forgotten is also sent to the other agents."""

    def __init__(self, store: Any, changed: Callable[[str], None]) -> None:
        self._store = store
        self._changed = changed

    def __getattr__(self, name: str) -> Any:
        return getattr(self._store, name)

    def put(self, concept: Concept, *args: Any, **kwargs: Any) -> None:
        self._store.put(concept, *args, **kwargs)
        self._changed(concept.name)

    def forget(self, name: str) -> bool:
        gone = self._store.forget(name)
        if gone:
            self._changed(name)
        return gone


class AgentNode:
    """The dialogue service on one zenoh session; use as a context manager."""

    def __init__(self, session: zenoh.Session, keys: Keys, *, store: Any, parse: Callable[..., Any],
                 scene_factory: Callable[[], Scene], performer: Performer | None = None,
                 instance: str | None = None, timeout_s: float = DEFAULT_TIMEOUT_S,
                 max_sessions: int = MAX_SESSIONS, max_sessions_per_client: int = MAX_SESSIONS_PER_CLIENT,
                 clock: Callable[[], float] = time.monotonic, models: dict[str, str] | None = None,
                 on_stop: Callable[[], None] | None = None,
                 may_teach: Callable[[str | None, bool], bool] | None = None,
                 workers: int = WORKERS, session_ttl_s: float = SESSION_TTL_S) -> None:
        self.session = session
        self.keys = keys
        self.store = store
        self.parse = parse
        self.scene_factory = scene_factory
        self.performer = performer
        self.instance = instance or default_instance()
        self.timeout_s = timeout_s
        self.session_ttl_s = session_ttl_s
        self.max_sessions = max_sessions
        self.max_sessions_per_client = max_sessions_per_client
        self.clock = clock
        self.may_teach = may_teach or (lambda owner, teaching: True)
        """Whether a session of this owner (None: no owner), opened as a teaching session
        (dialogue/teach/<owner>) or not, may add or forget concepts."""
        self.sessions: dict[str, Session] = {}
        """Sessions this agent serves now, by id (guarded by _lock)."""
        self.clients: dict[str, str | None] = {}
        """The client (owner or envelope source) of each session in `sessions`."""
        self.owners: dict[str, str] = {}
        """The agent instance that owns each session known on the bus (ours and the replicas')."""
        self._last_input: dict[str, float] = {}
        self._touched: dict[str, float] = {}
        self._lock = threading.RLock()
        self._lanes: dict[str, _Lane] = {}
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=f"agent-{self.instance}")
        self._parse_lock = threading.Lock()
        self._perform_lock = threading.Lock()
        self.node = Node(session, keys, "agent", self.instance,
                         capabilities=("dialogue_start", "dialogue_start_as", "dialogue_input", "dialogue_turn",
                                       "dialogue_state", "dialogue_progress", "dialogue_end", "dialogue_end_as", "dialogue_teach_as", "demo",
                                       "concepts", "concept", "error", "replica_session", "replica_concept",
                                       "replica_sync"),
                         models=models or {}, idle_s=0.2, on_idle=self._check_timeouts, on_stop=on_stop)
        self.sessions_store = _ReplicatingStore(store, self._concept_changed)
        self.membership: Membership | None = None
        self._subscribers: list[Any] = []
        self._concept_queryable: Any = None
        self.n_inputs = 0
        """Publications handled (inputs and demos, good or bad)."""
        self._answering: dict[str, str | None] = {}
        """Per session, the id of the input (dialogue.input, demo) whose reply is being published: its
        turns, states, records and errors carry it as `reply_to`, so that a client tells the replies to
        its own inputs from those to another client's in the same session (docs/api.md)."""

    # --- lifetime -----------------------------------------------------------------------------

    def __enter__(self) -> "AgentNode":
        self.node.__enter__()
        server = self.node.server
        for sid, (owner, _seq, doc) in self.store.sessions().items():
            if doc is not None:
                self.owners[sid] = _instance(owner)
        self.membership = Membership(self.session, self.keys, self.instance, self._on_membership)
        self._sync_replicas()
        server.add(self.keys.dialogue_start(), lambda r: self._handle_start(r, None), complete=False)
        server.add(self.keys.dialogue_end(), lambda r: self._handle_end(r, None), complete=False)
        server.add(self.keys.concepts(), self._handle_concepts)
        server.add(self.keys.replica_sync(), self._handle_sync, complete=False)
        # Queryables whose handler needs the concrete key (the bus Server does not pass it on).
        self._concept_queryable = [
            self.session.declare_queryable(self.keys.concept(ANY), lambda q: server.call(lambda: self._serve_concept(q))),
            self.session.declare_queryable(self.keys.dialogue_start_as(ANY),
                                           lambda q: server.call(lambda: self._serve_owned(q, self._handle_start)),
                                           complete=False),
            self.session.declare_queryable(self.keys.dialogue_teach_as(ANY),
                                           lambda q: server.call(lambda: self._serve_owned(q, self._handle_teach)),
                                           complete=False),
            self.session.declare_queryable(self.keys.dialogue_end_as(ANY),
                                           lambda q: server.call(lambda: self._serve_owned(q, self._handle_end)),
                                           complete=False),
        ]
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.dialogue_input(ANY), lambda s: self._route(s, self._on_input)))
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.demo(ANY), lambda s: self._route(s, self._on_demo)))
        self._subscribers.append(self.session.declare_subscriber(self.keys.replica_session(ANY), self._on_replica))
        self._subscribers.append(self.session.declare_subscriber(self.keys.replica_concept(ANY), self._on_replica))
        self.node.declare_alive()
        _LOGGER.info("agent %s serving under %s", self.node.source, self.keys.prefix)
        return self

    def __exit__(self, *exc: object) -> None:
        for sub in self._subscribers:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subscribers.clear()
        for q in self._concept_queryable or ():
            try:
                q.undeclare()
            except zenoh.ZError:
                pass
        self._concept_queryable = None
        if self.membership is not None:
            self.membership.close()
        self._pool.shutdown(wait=True, cancel_futures=False)
        self.node.__exit__(*exc)

    def _route(self, sample: zenoh.Sample, handle: Callable[[str, str, bytes], None]) -> None:
        # A zenoh callback: copy out the bytes, hand over to the session's lane, nothing else.
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        try:
            name, ids = self.keys.parse(key)
            sid = ids["sid"]
        except (BadId, KeyError):
            self.node.server.call(lambda: self.node.publish_error(None, "bad_envelope", f"not a session key: {key}",
                                                                  {"key": key}))
            return
        if not self._serves(sid):
            return  # another agent owns it
        lane = self._lane(sid)
        if not lane.submit(lambda: handle(sid, key, payload), limit=MAX_PENDING_INPUTS):  # (at most 64 x 8 MiB)
            self.node.server.call(lambda: self._refuse(sid, "busy", f"{MAX_PENDING_INPUTS} inputs of session {sid} "
                                                       "wait already; wait for the agent's turns", key,
                                                       replies.busy(), Expects.UTTERANCE))

    def _lane(self, sid: str) -> _Lane:
        with self._lock:
            lane = self._lanes.get(sid)
            if lane is None:
                lane = self._lanes[sid] = _Lane(self._pool)
            return lane

    # --- ownership ----------------------------------------------------------------------------

    def owner(self, sid: str) -> str:
        """The agent instance that serves session `sid` now."""
        live = self.membership.live if self.membership is not None else frozenset({self.instance})
        with self._lock:
            recorded = self.owners.get(sid)
        if recorded is not None and recorded in live:
            return recorded
        return first_agent(sid, live)

    def _serves(self, sid: str) -> bool:
        return self.owner(sid) == self.instance

    def _new_sid(self, owner: str | None) -> str:
        live = self.membership.live if self.membership is not None else frozenset({self.instance})
        while True:
            sid = uuid.uuid4().hex[:12]
            if owner is not None:
                sid = f"{owner}-{sid}"
            if first_agent(sid, live) == self.instance:
                return sid

    def _on_membership(self, before: set[str], after: set[str]) -> None:
        gone = before - after
        if not gone:
            return
        with self._lock:
            orphans = [sid for sid, inst in self.owners.items() if inst in gone]
        for sid in orphans:
            if first_agent(sid, after) == self.instance:
                self._lane(sid).submit(lambda sid=sid: self._take_over(sid))

    def _take_over(self, sid: str) -> None:
        """A session whose agent died: continue it here and say again what it waits for."""
        session = self._session(sid, restore_only=True)
        if session is not None:
            _LOGGER.info("agent %s took over session %s", self.instance, sid)
            self._save(sid, session)
            self._publish_prompt(sid, session)

    # --- replicas -----------------------------------------------------------------------------

    def _concept_changed(self, name: str) -> None:
        concept = self.store.get(name)
        msg = ReplicaConcept(name=name, updated_ms=self.store.changed_ms(name) or int(time.time() * 1000),
                             concept=concept.to_json() if concept is not None else None)
        self.node.publish(self.keys.replica_concept(slug(name)), msg)

    def _on_replica(self, sample: zenoh.Sample) -> None:
        payload = sample.payload.to_bytes()
        self.node.server.call(lambda: self._apply_replica(payload))

    def _apply_replica(self, payload: bytes) -> None:
        try:
            env = decode(payload, max_bytes=DEMO_MAX_BYTES, expect=(ReplicaSession, ReplicaConcept))
        except MessageError as err:
            _LOGGER.warning("a replica that cannot be read: %s", err)
            return
        if env.source == self.node.source:
            return
        self._apply(env.data)

    def _apply(self, msg: ReplicaSession | ReplicaConcept) -> None:
        if isinstance(msg, ReplicaConcept):
            concept = Concept.from_json(msg.concept) if msg.concept is not None else None
            if self.store.merge(msg.name, concept, msg.updated_ms):
                self.store.update_hierarchy(concept_implies)
            return
        inst = _instance(msg.owner)
        self.store.put_session(msg.session_id, msg.owner, msg.seq, msg.snapshot)
        with self._lock:
            if msg.snapshot is None:
                self.owners.pop(msg.session_id, None)
            else:
                self.owners[msg.session_id] = inst
            if inst != self.instance and msg.session_id in self.sessions:
                # another agent serves it now (it took over while we could not be reached)
                self.sessions.pop(msg.session_id, None)

    def _sync_replicas(self) -> None:
        """Before serving: the other agents' sessions and concepts (replica/sync)."""
        from agent.bus.node import Caller, RemoteError

        try:
            with Caller(self.session, self.keys.replica_sync(), timeout_s=REPLICA_SYNC_TIMEOUT_S, match_timeout_s=0.5,
                        source=self.node.source, max_bytes=DEMO_MAX_BYTES) as caller:
                for env in caller.stream():
                    if isinstance(env.data, (ReplicaSession, ReplicaConcept)) and env.source != self.node.source:
                        self._apply(env.data)
        except TimeoutError:
            return  # no other agent on the bus
        except (RemoteError, zenoh.ZError, MessageError) as err:
            _LOGGER.warning("could not read the other agents' replicas: %s", err)

    def _handle_sync(self, request: Request) -> list[Any]:
        out: list[Any] = []
        for concept in self.store.all():
            out.append(ReplicaConcept(name=concept.name, updated_ms=self.store.changed_ms(concept.name) or 0,
                                      concept=concept.to_json()))
        for name, ms in self.store.forgotten().items():
            out.append(ReplicaConcept(name=name, updated_ms=ms, concept=None))
        for sid, (owner, seq, doc) in self.store.sessions().items():
            out.append(ReplicaSession(session_id=sid, owner=owner, seq=seq, snapshot=doc))
        return out

    # --- publishing ---------------------------------------------------------------------------

    def _publish(self, sid: str, reply: Reply, turn: int) -> None:
        reply_to = self._answering.get(sid)
        for tr in reply.transitions:
            self.node.publish(self.keys.dialogue_state(sid), DialogueState(state=tr.state.value, previous=tr.previous.value),
                              session_id=sid, turn=turn, reply_to=reply_to)
        for act in reply.acts:
            if act.record is not None:  # what the agent understood or did goes out just before its turn
                self.node.publish(record_key(self.keys, sid, act.record), record_message(act.record),
                                  session_id=sid, turn=turn, reply_to=reply_to)
            self.node.publish(self.keys.dialogue_turn(sid),
                              DialogueTurn(text=act.text, act=act.act, expects=act.expects,
                                           question=None if act.question is None else from_json(Question, act.question)),
                              session_id=sid, turn=turn, reply_to=reply_to)

    @staticmethod
    def _prompt_turn(session: Session) -> DialogueTurn | None:
        """What the session waits for, as a turn; None when idle (nothing to continue)."""
        if session.state.value == "idle":
            return None
        act = session.prompt()
        return DialogueTurn(text=act.text, act=act.act, expects=act.expects,
                            question=None if act.question is None else from_json(Question, act.question))

    def _publish_prompt(self, sid: str, session: Session) -> None:
        """Say again what a taken-over session waits for (its client may be waiting for a turn)."""
        turn = self._prompt_turn(session)
        if turn is None:
            return
        self.node.publish(self.keys.dialogue_state(sid), DialogueState(state=session.state.value), session_id=sid,
                          turn=session.turn)
        self.node.publish(self.keys.dialogue_turn(sid), turn, session_id=sid, turn=session.turn)

    def _error_turn(self, sid: str, text: str, expects: Expects) -> None:
        self.node.publish(self.keys.dialogue_turn(sid), DialogueTurn(text=text, act=Act.ERROR, expects=expects),
                          session_id=sid, reply_to=self._answering.get(sid))

    def _refuse(self, sid: str, code: str, message: str, key: str, text: str, expects: Expects,
                context: dict[str, Any] | None = None) -> None:
        """A limit or a bad input: the code for programs on error/agent/<sid>, a plain sentence for the person."""
        self.node.publish_error(sid, code, message, {"key": key, **(context or {})}, reply_to=self._answering.get(sid))
        self._error_turn(sid, text, expects)

    # --- sessions -----------------------------------------------------------------------------

    def _make_session(self, sid: str, teaching: bool = False) -> Session:
        session = Session(sid, parse=self._parse, store=self.sessions_store, scene=self.scene_factory(),
                          performer=self._performer_for(sid) if self.performer is not None else None)
        session.may_teach = bool(self.may_teach(owner_of(sid), teaching))
        session.emit = lambda reply: self._publish(sid, reply, session.turn)
        return session

    def _parse(self, *args: Any, **kwargs: Any) -> Any:
        with self._parse_lock:
            return self.parse(*args, **kwargs)

    def _performer_for(self, sid: str) -> Performer:
        def perform(concept: Concept, scene: Scene, binding: Any) -> Any:
            def progress(p: SimProgress) -> None:
                self.node.publish(self.keys.dialogue_progress(sid), p, session_id=sid)

            with self._perform_lock:  # one table: performances take turns
                if getattr(self.performer, "reports_progress", False):
                    return self.performer(concept, scene, binding, on_progress=progress)
                return self.performer(concept, scene, binding)
        return perform

    def _session(self, sid: str, restore_only: bool = False) -> Session | None:
        """The live session `sid`, restored from the store when it was saved (after a restart, or by
        an agent that died); None when there is none."""
        with self._lock:
            session = self.sessions.get(sid)
        if session is not None:
            return session
        kept = self.store.session(sid)
        if kept is None or kept[2] is None:
            return None
        session = self._make_session(sid)
        try:
            session.restore(kept[2])
        except (ValueError, KeyError, TypeError, DemoError) as err:
            _LOGGER.warning("session %s cannot be restored (%s): it starts again", sid, err)
            session = self._make_session(sid)
        with self._lock:
            self.sessions[sid] = session
            self.clients.setdefault(sid, kept[2].get("client") or owner_of(sid))
            self.owners[sid] = self.instance
            self._last_input[sid] = self.clock()
            self._touched[sid] = self.clock()
        return session

    def _save(self, sid: str, session: Session) -> None:
        """Write the session's snapshot to the store and send it to the other agents (after every input)."""
        doc = session.snapshot()
        with self._lock:
            doc["client"] = self.clients.get(sid)
        doc["saved_ms"] = int(time.time() * 1000)
        self.store.put_session(sid, self.node.source, session.turn, doc)
        try:
            self.node.publish(self.keys.replica_session(sid),
                              ReplicaSession(session_id=sid, owner=self.node.source, seq=session.turn, snapshot=doc))
        except MessageError as err:  # past 8 MiB (a huge demonstration): kept here, not copied to the others
            _LOGGER.warning("session %s is not copied to the other agents: %s", sid, err)

    def _end(self, sid: str, session: Session) -> None:
        with self._lock:
            self.sessions.pop(sid, None)
            self.clients.pop(sid, None)
            self.owners.pop(sid, None)
            self._last_input.pop(sid, None)
            self._touched.pop(sid, None)
            self._lanes.pop(sid, None)
        seq = session.turn + 1
        self.store.put_session(sid, self.node.source, seq, None)
        self.node.publish(self.keys.replica_session(sid),
                          ReplicaSession(session_id=sid, owner=self.node.source, seq=seq, snapshot=None))

    # --- queryables ---------------------------------------------------------------------------

    def _serve_owned(self, query: zenoh.Query, handle: Callable[[Request, str], Any]) -> None:
        """dialogue/start/<owner> and dialogue/end/<owner>: the owner is taken from the key (which the
        secure profile's ACL lets only that user query)."""
        with query:
            key = str(query.key_expr)
            request = Request(key=key, payload=b"" if query.payload is None else query.payload.to_bytes())
            try:
                _name, ids = self.keys.parse(key)
                owner = check_owner(ids.get("owner"), "the owner in the key")
                result = handle(request, owner)
                for msg in result if isinstance(result, list) else [result]:
                    env = request.envelope
                    query.reply(key, encode(msg, reply_to=env.id if env else None, source=self.node.source,
                                            session_id=getattr(msg, "session_id", None)),
                                encoding=encoding_of(msg.TYPE))
            except (MessageError, BadId) as err:
                self._reply_err(query, getattr(err, "code", "bad_payload"), getattr(err, "message", str(err)), key,
                                getattr(err, "context", None))
            except Exception as err:  # our bug: answer and keep serving
                _LOGGER.exception("while handling %s", key)
                self._reply_err(query, "internal", f"{type(err).__name__}: {err}", key)

    def _handle_teach(self, request: Request, owner: str) -> DialogueStarted | list[Any]:
        """dialogue/teach/<owner>: a teaching session (the secure profile's ACL lets only teachers ask)."""
        return self._handle_start(request, owner, teaching=True)

    def _handle_start(self, request: Request, owner: str | None,
                      teaching: bool = False) -> DialogueStarted | list[Any]:
        env = request.message(DialogueStartRequest) if request.payload else None
        sid = env.data.session_id if env is not None else None
        client = owner or (env.source if env is not None and env.source else None)
        if sid is not None:
            try:
                check_id(sid, "session_id")
            except BadId as err:
                raise MessageError("bad_payload", str(err), {"field": "session_id"}) from None
            if owner is not None and owner_of(sid) != owner:
                raise MessageError("not_owner", f"sessions started through dialogue/start/{owner} have ids "
                                   f"'{owner}-...', got {sid!r}", {"field": "session_id", "owner": owner})
            if not self._serves(sid):
                return []  # another agent owns it and answers
            session = self._session(sid)
            if session is not None:
                self._touch(sid)
                if teaching and not session.may_teach and self.may_teach(owner, True):
                    session.may_teach = True  # a plain session resumed as a teaching one
                    self._save(sid, session)
                return DialogueStarted(session_id=sid, agent=self.node.source, resumed=True,
                                       prompt=self._prompt_turn(session), teaching=session.may_teach)
        else:
            live = self.membership.live if self.membership is not None else frozenset({self.instance})
            if first_agent(env.id if env is not None else "", live) != self.instance:
                return []  # another agent answers this request
            sid = self._new_sid(owner)
        with self._lock:
            mine = [s for s, c in self.clients.items() if c == client]
            if len(self.sessions) >= self.max_sessions:
                raise MessageError("too_many_sessions", f"the agent holds {len(self.sessions)} sessions already; "
                                   f"end one with dialogue/end", {"limit": self.max_sessions})
            if client is not None and len(mine) >= self.max_sessions_per_client:
                raise MessageError("too_many_sessions", f"client {client!r} has {len(mine)} sessions open already; "
                                   f"end one with dialogue/end", {"limit": self.max_sessions_per_client,
                                                                  "client": client})
            session = self._make_session(sid, teaching)
            self.sessions[sid] = session
            self.clients[sid] = client
            self.owners[sid] = self.instance
            self._touch(sid)
        self._save(sid, session)
        self.node.publish(self.keys.dialogue_state(sid), DialogueState(state=session.state.value), session_id=sid)
        return DialogueStarted(session_id=sid, agent=self.node.source, teaching=session.may_teach)

    def _touch(self, sid: str) -> None:
        with self._lock:
            self._last_input[sid] = self._touched[sid] = self.clock()

    def _handle_end(self, request: Request, owner: str | None) -> DialogueEnded | list[Any]:
        sid = request.message(DialogueEnd).data.session_id
        if owner is not None and owner_of(sid) != owner:
            raise MessageError("not_owner", f"dialogue/end/{owner} ends only sessions '{owner}-...', got {sid!r}",
                               {"session_id": sid, "owner": owner})
        if not self._serves(sid):
            return []
        session = self._session(sid)
        if session is None:
            raise MessageError("unknown_session", f"no session {sid!r}", {"session_id": sid})
        self._end(sid, session)
        return DialogueEnded(session_id=sid, n_turns=session.turn)

    def _handle_concepts(self, request: Request) -> ConceptList:
        out = []
        for name in self.store.names():
            concept = self.store.get(name)
            if concept is not None:
                out.append(ConceptSummary(name=name, key=slug(name), roles=tuple(concept.roles), parent=concept.parent))
        return ConceptList(concepts=tuple(out))

    def _serve_concept(self, query: zenoh.Query) -> None:
        with query:
            key = str(query.key_expr)
            try:
                name, ids = self.keys.parse(key)
                if name != "concept":
                    raise MessageError("not_found", f"{key} is not a concept key")
                found = next((c for n in self.store.names() if slug(n) == ids["name"] and (c := self.store.get(n))), None)
                if found is None:
                    raise MessageError("not_found", f"no concept {ids['name']!r}; known: "
                                       f"{', '.join(slug(n) for n in self.store.names()) or 'none'}")
                msg = ConceptDoc(concept=found.to_json())
                query.reply(key, encode(msg, source=self.node.source), encoding=encoding_of(msg.TYPE))
            except (MessageError, BadId) as err:
                code = getattr(err, "code", "not_found")
                self._reply_err(query, code, getattr(err, "message", str(err)), key)
            except Exception as err:  # our bug: answer and keep serving
                _LOGGER.exception("while handling %s", key)
                self._reply_err(query, "internal", f"{type(err).__name__}: {err}", key)

    def _reply_err(self, query: zenoh.Query, code: str, message: str, key: str,
                   context: dict[str, Any] | None = None) -> None:
        try:
            query.reply_err(error_body(code, message, {**(context or {}), "key": key}, source=self.node.source),
                            encoding=encoding_of("error"))
        except zenoh.ZError as err:
            _LOGGER.warning("could not send an error reply: %s", err)

    # --- publications (each on its session's lane) --------------------------------------------

    def _decode_for(self, sid: str, payload: bytes, max_bytes: int, expect: tuple[type, ...]) -> Any:
        env = decode(payload, max_bytes=max_bytes, expect=expect)
        if env.session_id is not None and env.session_id != sid:
            raise MessageError("session_mismatch", f"the envelope's session_id {env.session_id!r} is not the key's "
                               f"session {sid!r}", {"session_id": env.session_id})
        return env

    def _live_session(self, sid: str) -> Session:
        session = self._session(sid)
        if session is None:
            raise MessageError("unknown_session", f"no session {sid!r}: ask dialogue/start first", {"session_id": sid})
        self._touch(sid)
        return session

    def _on_input(self, sid: str, key: str, payload: bytes) -> None:
        self._answer(sid, key, payload, self._handle_input)

    def _on_demo(self, sid: str, key: str, payload: bytes) -> None:
        self._answer(sid, key, payload, self._handle_demo)

    def _answer(self, sid: str, key: str, payload: bytes, handle: Callable[[str, str, bytes], None]) -> None:
        """handle(sid, key, payload) with what it publishes marked as the answer to this input."""
        self.n_inputs += 1
        try:
            self._answering[sid] = input_id(payload)
            handle(sid, key, payload)
        finally:
            self._answering.pop(sid, None)

    def _handle_input(self, sid: str, key: str, payload: bytes) -> None:
        session: Session | None = None
        try:
            env = self._decode_for(sid, payload, MAX_BYTES, (DialogueInput,))
            session = self._live_session(sid)
            text = env.data.text
            if len(text) > MAX_UTTERANCE_CHARS:
                self._refuse(sid, "too_long", f"an utterance of {len(text)} characters; the limit is "
                             f"{MAX_UTTERANCE_CHARS}", key, replies.too_long(MAX_UTTERANCE_CHARS), session.expects,
                             {"limit": MAX_UTTERANCE_CHARS, "size": len(text)})
                return
            reply = session.handle_text(text)
            self._save(sid, session)
            self._publish(sid, reply, session.turn)
        except MessageError as err:
            self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context},
                                    reply_to=self._answering.get(sid))
            if sid in self.sessions and err.code not in NO_TURN_CODES:  # the code for programs, plain words
                self._error_turn(sid, "Sorry, I could not read that message.", self.sessions[sid].expects)
        except Exception as err:  # our bug: log once, tell the client, keep serving
            _LOGGER.exception("while handling %s", key)
            self.node.publish_error(sid, "internal", f"{type(err).__name__}: {err}", {"key": key},
                                    reply_to=self._answering.get(sid))
            self._error_turn(sid, "Sorry, something went wrong on my side. Please say that again.",
                             session.expects if session is not None else Expects.UTTERANCE)

    def _handle_demo(self, sid: str, key: str, payload: bytes) -> None:
        session: Session | None = None
        try:
            session = self._live_session(sid)
            try:
                demo = demo_of(payload, sid)
                problem = demo_limits(demo)
            except MessageError as err:  # not a demonstration: the code for programs, plain words for the person
                self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context},
                                        reply_to=self._answering.get(sid))
                if err.code in NO_TURN_CODES:  # not this session's message at all (docs/api.md)
                    return
                problem = None
                reply = session.handle_bad_demo("it is not a demonstration I can read")
            except DemoError as err:
                self.node.publish_error(sid, "bad_demo", str(err), {"key": key}, reply_to=self._answering.get(sid))
                reply = session.handle_bad_demo(str(err))
            else:
                if problem is not None:
                    code, message, said = problem
                    self._refuse(sid, code, message, key, replies.demo_too_big(said), session.expects)
                    return
                reply = session.handle_demo(demo)
            self._save(sid, session)
            self._publish(sid, reply, session.turn)
        except MessageError as err:
            self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context},
                                    reply_to=self._answering.get(sid))
        except Exception as err:  # our bug: log once, tell the client, keep serving
            _LOGGER.exception("while handling %s", key)
            self.node.publish_error(sid, "internal", f"{type(err).__name__}: {err}", {"key": key},
                                    reply_to=self._answering.get(sid))
            self._error_turn(sid, "Sorry, something went wrong on my side. Please show me again.",
                             session.expects if session is not None else Expects.UTTERANCE)

    # --- timers (bus worker) ------------------------------------------------------------------

    def _check_timeouts(self) -> None:
        now = self.clock()
        with self._lock:
            items = list(self.sessions.items())
        for sid, session in items:
            with self._lock:
                last, touched = self._last_input.get(sid, now), self._touched.get(sid, now)
            if now - touched > self.session_ttl_s:
                self._lane(sid).submit(lambda sid=sid, session=session: self._end(sid, session))
                with self._lock:
                    self._touched[sid] = now
            elif now - last > self.timeout_s:
                with self._lock:
                    self._last_input[sid] = now
                self._lane(sid).submit(lambda sid=sid, session=session: self._time_out(sid, session))

    def _time_out(self, sid: str, session: Session) -> None:
        reply = session.timeout(session.turn)
        if reply.acts or reply.transitions:
            self._save(sid, session)
            self._publish(sid, reply, session.turn)


def _instance(source: str) -> str:
    """'agent/<instance>' -> '<instance>'."""
    return source.split("/", 1)[1] if source.startswith("agent/") else source


def demo_limits(demo: Demonstration) -> tuple[str, str, str] | None:
    """(code, message, what a person hears) when a demonstration is past the service's limits."""
    if demo.n_frames > MAX_DEMO_FRAMES:
        return ("too_many_frames", f"a demonstration of {demo.n_frames} frames; the limit is {MAX_DEMO_FRAMES}",
                f"it is too long for me ({demo.n_frames} frames; I can take {MAX_DEMO_FRAMES})")
    if demo.n_objects > MAX_DEMO_OBJECTS:
        return ("too_many_objects", f"a demonstration of {demo.n_objects} objects; the limit is {MAX_DEMO_OBJECTS}",
                f"it shows too many blocks for me ({demo.n_objects}; I can follow {MAX_DEMO_OBJECTS})")
    return None


def input_id(payload: bytes) -> str | None:
    """The envelope id of an input publication (a dialogue.input or a demo), None when it has none
    (a bare Demonstration document, or not JSON at all: the handlers say what is wrong with it)."""
    try:
        doc = json.loads(payload)
    except ValueError:
        return None
    msg_id = doc.get("id") if isinstance(doc, dict) else None
    return msg_id if isinstance(msg_id, str) else None


def demo_of(payload: bytes, sid: str | None = None) -> Demonstration:
    """The demonstration of a demo/<sid> payload: a `demo` envelope (frames and binding, docs/api.md),
    or a bare Demonstration document (agent.core.concepts.Demonstration.to_json).

    MessageError (with the decoding code, or session_mismatch) when it is not a readable message;
    DemoError when it is one but not a usable demonstration (the reason is for a person)."""
    from sim.capture import demo_from_message

    try:
        env = decode(payload, max_bytes=DEMO_MAX_BYTES, expect=(DemoMessage,))
    except MessageError as err:
        if err.code != "bad_envelope":
            raise
        try:
            doc = json.loads(payload)
        except ValueError:
            raise err from None
        if not isinstance(doc, dict) or not {"t", "pos", "objects"} <= set(doc):
            raise
        try:
            return Demonstration.from_json(doc)
        except DemoError as bad:  # a document that does not parse: its details are for programs
            raise MessageError("bad_payload", str(bad)) from None
    if sid is not None and env.session_id is not None and env.session_id != sid:
        raise MessageError("session_mismatch", f"the envelope's session_id {env.session_id!r} is not the key's "
                           f"session {sid!r}", {"session_id": env.session_id})
    return demo_from_message(env.data)
