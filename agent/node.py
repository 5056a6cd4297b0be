"""The agent's zenoh adapter (DESIGN.md section 5): a registry of sessions, serving the dialogue keys.

Queryables dialogue/start, dialogue/end, concepts, concepts/<name> and agent/<instance>/info;
subscribers on dialogue/input/* and demo/*; publications on dialogue/turn/<sid>,
dialogue/state/<sid> and error/agent/<sid>; the liveliness token alive/agent/<instance>.

Zenoh callbacks only enqueue: every query and every publication is handled on the one
worker thread of the bus Server, so sessions and the store are touched by one thread and
inputs of a session are handled in arrival order. One catch point per inbound message: a
query gets an error reply, a publication an error/agent/<sid> message; the loop goes on.
"""

from __future__ import annotations

import json
import logging
import time
import uuid
from collections.abc import Callable
from typing import Any

import zenoh

from agent.bus.keys import ANY, BadId, Keys, check_id, default_instance, slug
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
    decode,
    encode,
    encoding_of,
    error_body,
    from_json,
)
from agent.bus.node import Node, Request
from agent.core.concepts import Demonstration, DemoError
from agent.records import record_key, record_message
from agent.session import Performer, Reply, Session
from sim.scene import Scene

_LOGGER = logging.getLogger(__name__)

DEFAULT_TIMEOUT_S = 300.0
"""A session waiting for the user this long without a turn goes back to idle."""

MAX_SESSIONS = 1000
"""Sessions held at once; dialogue/start beyond this is refused (code too_many_sessions)."""

AGENT_ERROR_CODES = ("unknown_session", "too_many_sessions", "not_found", "bad_demo", "internal")
"""Codes of the agent beyond the decoding ones (docs/dialogue.md)."""


class AgentNode:
    """The dialogue service on one zenoh session; use as a context manager."""

    def __init__(self, session: zenoh.Session, keys: Keys, *, store: Any, parse: Callable[..., Any],
                 scene_factory: Callable[[], Scene], performer: Performer | None = None,
                 instance: str | None = None, timeout_s: float = DEFAULT_TIMEOUT_S,
                 max_sessions: int = MAX_SESSIONS, clock: Callable[[], float] = time.monotonic,
                 models: dict[str, str] | None = None, on_stop: Callable[[], None] | None = None) -> None:
        self.session = session
        self.keys = keys
        self.store = store
        self.parse = parse
        self.scene_factory = scene_factory
        self.performer = performer
        self.instance = instance or default_instance()
        self.timeout_s = timeout_s
        self.max_sessions = max_sessions
        self.clock = clock
        self.sessions: dict[str, Session] = {}
        """Live sessions by id (touched only on the worker thread)."""
        self._last_input: dict[str, float] = {}
        self.node = Node(session, keys, "agent", self.instance,
                         capabilities=("dialogue_start", "dialogue_input", "dialogue_turn", "dialogue_state",
                                       "dialogue_end", "demo", "concepts", "concept", "error"),
                         models=models or {}, idle_s=0.2, on_idle=self._check_timeouts,
                         on_stop=on_stop)
        self._subscribers: list[Any] = []
        self._concept_queryable: Any = None
        self.n_inputs = 0
        """Publications handled (inputs and demos, good or bad)."""

    # --- lifetime -----------------------------------------------------------------------------

    def __enter__(self) -> "AgentNode":
        self.node.__enter__()
        server = self.node.server
        server.add(self.keys.dialogue_start(), self._handle_start)
        server.add(self.keys.dialogue_end(), self._handle_end)
        server.add(self.keys.concepts(), self._handle_concepts)
        # concepts/<name>: the bus Server does not tell a handler the concrete key, so this
        # queryable forwards its queries onto the same worker itself.
        self._concept_queryable = self.session.declare_queryable(
            self.keys.concept(ANY), lambda q: server.call(lambda: self._serve_concept(q)))
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.dialogue_input(ANY), lambda s: self._enqueue(s, self._on_input)))
        self._subscribers.append(self.session.declare_subscriber(
            self.keys.demo(ANY), lambda s: self._enqueue(s, self._on_demo)))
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
        if self._concept_queryable is not None:
            try:
                self._concept_queryable.undeclare()
            except zenoh.ZError:
                pass
            self._concept_queryable = None
        self.node.__exit__(*exc)

    def _enqueue(self, sample: zenoh.Sample, handle: Callable[[str, bytes], None]) -> None:
        # A zenoh callback: copy out the bytes and hand over to the worker, nothing else.
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        self.node.server.call(lambda: handle(key, payload))

    # --- publishing ---------------------------------------------------------------------------

    def _publish(self, sid: str, reply: Reply, turn: int) -> None:
        for tr in reply.transitions:
            self.node.publish(self.keys.dialogue_state(sid), DialogueState(state=tr.state.value, previous=tr.previous.value),
                              session_id=sid, turn=turn)
        for act in reply.acts:
            if act.record is not None:  # what the agent understood or did goes out just before its turn
                self.node.publish(record_key(self.keys, sid, act.record), record_message(act.record),
                                  session_id=sid, turn=turn)
            self.node.publish(self.keys.dialogue_turn(sid),
                              DialogueTurn(text=act.text, act=act.act, expects=act.expects,
                                           question=None if act.question is None else from_json(Question, act.question)),
                              session_id=sid, turn=turn)

    def _error_turn(self, sid: str, text: str, expects: Expects) -> None:
        self.node.publish(self.keys.dialogue_turn(sid), DialogueTurn(text=text, act=Act.ERROR, expects=expects),
                          session_id=sid)

    # --- queryables ---------------------------------------------------------------------------

    def _new_session(self, sid: str) -> Session:
        return Session(sid, parse=self.parse, store=self.store, scene=self.scene_factory(), performer=self.performer)

    def _handle_start(self, request: Request) -> DialogueStarted:
        env = request.message(DialogueStartRequest) if request.payload else None
        sid = env.data.session_id if env is not None else None
        if sid is not None:
            try:
                check_id(sid, "session_id")
            except BadId as err:
                raise MessageError("bad_payload", str(err), {"field": "session_id"}) from None
        else:
            sid = uuid.uuid4().hex[:12]
        if sid not in self.sessions:
            if len(self.sessions) >= self.max_sessions:
                raise MessageError("too_many_sessions", f"the agent holds {len(self.sessions)} sessions already; "
                                   f"end one with dialogue/end", {"limit": self.max_sessions})
            self.sessions[sid] = self._new_session(sid)
            self.node.publish(self.keys.dialogue_state(sid), DialogueState(state=self.sessions[sid].state.value),
                              session_id=sid)
        self._last_input[sid] = self.clock()
        return DialogueStarted(session_id=sid)

    def _handle_end(self, request: Request) -> DialogueEnded:
        sid = request.message(DialogueEnd).data.session_id
        session = self.sessions.pop(sid, None)
        self._last_input.pop(sid, None)
        if session is None:
            raise MessageError("unknown_session", f"no session {sid!r}", {"session_id": sid})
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

    def _reply_err(self, query: zenoh.Query, code: str, message: str, key: str) -> None:
        try:
            query.reply_err(error_body(code, message, {"key": key}, source=self.node.source),
                            encoding=encoding_of("error"))
        except zenoh.ZError as err:
            _LOGGER.warning("could not send an error reply: %s", err)

    # --- publications -------------------------------------------------------------------------

    def _sid_of(self, key: str, expected: str) -> str | None:
        try:
            name, ids = self.keys.parse(key)
        except BadId:
            return None
        return ids.get("sid") if name == expected else None

    def _on_input(self, key: str, payload: bytes) -> None:
        self.n_inputs += 1
        sid = self._sid_of(key, "dialogue_input")
        if sid is None:
            self.node.publish_error(None, "bad_envelope", f"not a dialogue input key: {key}", {"key": key})
            return
        try:
            env = decode(payload, max_bytes=MAX_BYTES, expect=(DialogueInput,))
            session = self._session(sid)
            self._last_input[sid] = self.clock()
            reply = session.handle_text(env.data.text)
            self._publish(sid, reply, session.turn)
        except MessageError as err:
            self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context})
            if sid in self.sessions:  # the code for programs, plain words for the person (docs/api.md)
                self._error_turn(sid, "Sorry, I could not read that message.", self.sessions[sid].expects)
        except Exception as err:  # our bug: log once, tell the client, keep serving
            _LOGGER.exception("while handling %s", key)
            self.node.publish_error(sid, "internal", f"{type(err).__name__}: {err}", {"key": key})
            self._error_turn(sid, "Sorry, something went wrong on my side. Please say that again.", Expects.UTTERANCE)

    def _on_demo(self, key: str, payload: bytes) -> None:
        self.n_inputs += 1
        sid = self._sid_of(key, "demo")
        if sid is None:
            self.node.publish_error(None, "bad_envelope", f"not a demo key: {key}", {"key": key})
            return
        try:
            session = self._session(sid)
            self._last_input[sid] = self.clock()
            try:
                demo = demo_of(payload)
            except MessageError as err:  # not a demonstration: the code for programs, plain words for the person
                self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context})
                reply = session.handle_bad_demo("it is not a demonstration I can read")
            except DemoError as err:
                self.node.publish_error(sid, "bad_demo", str(err), {"key": key})
                reply = session.handle_bad_demo(str(err))
            else:
                reply = session.handle_demo(demo)
            self._publish(sid, reply, session.turn)
        except MessageError as err:
            self.node.publish_error(sid, err.code, err.message, {"key": key, **err.context})
        except Exception as err:  # our bug: log once, tell the client, keep serving
            _LOGGER.exception("while handling %s", key)
            self.node.publish_error(sid, "internal", f"{type(err).__name__}: {err}", {"key": key})
            self._error_turn(sid, "Sorry, something went wrong on my side. Please show me again.", Expects.DEMONSTRATION)

    def _session(self, sid: str) -> Session:
        session = self.sessions.get(sid)
        if session is None:
            raise MessageError("unknown_session", f"no session {sid!r}: ask dialogue/start first", {"session_id": sid})
        return session

    def _check_timeouts(self) -> None:
        now = self.clock()
        for sid, session in list(self.sessions.items()):
            if now - self._last_input.get(sid, now) > self.timeout_s:
                reply = session.timeout(session.turn)
                self._last_input[sid] = now
                if reply.acts or reply.transitions:
                    self._publish(sid, reply, session.turn)


def demo_of(payload: bytes) -> Demonstration:
    """The demonstration of a demo/<sid> payload: a `demo` envelope (frames and binding, docs/api.md),
    or a bare Demonstration document (agent.core.concepts.Demonstration.to_json).

    MessageError with its own code (bad_json, bad_envelope, wrong_type, bad_payload...) when the
    payload is not a message at all; DemoError (the agent's bad_demo) when it is one but cannot be
    used as a demonstration (too short, a bound block missing, nothing moved)."""
    from sim.capture import demo_from_message

    try:
        env = decode(payload, max_bytes=DEMO_MAX_BYTES, expect=(DemoMessage,))
    except MessageError as err:
        if err.code != "bad_envelope":
            raise
        doc = json.loads(payload)  # bad_envelope: it was a JSON object
        if not {"t", "pos", "objects"} <= set(doc):
            raise
        return Demonstration.from_json(doc)
    return demo_from_message(env.data)
