"""The client library: the one door for programs that talk to a showme agent over zenoh (docs/api.md).

It imports zenoh and the bus's wire contract (`agent.bus.messages`, `agent.bus.keys`,
`agent.bus.config`, which use the standard library only) and nothing else of the project at import time, so a program
that only talks to an agent loads neither numpy nor spaCy nor pybullet. Two flavours with
the same methods: `Client`/`Conversation` (blocking) and `AsyncClient`/`AsyncConversation`
(asyncio: every wait is awaited, no thread is held while waiting).

    from agent.client import Client

    with Client.connect("tcp/127.0.0.1:7447") as client, client.conversation() as chat:
        print(chat.say("move the red block around the green block").text)

The rule a reply follows (docs/api.md, "When a reply is complete"): after each input the
agent publishes turns on dialogue/turn/<sid>; the reply is complete with the first turn whose
`expects` is not `none`. Errors about an input come with turns that say it in plain words (an
`error` act, or a request for another demonstration): they are kept in `Reply.errors`, and the
reply goes on to its expecting turn. Only when there is no session to speak in (`unknown_session`,
`session_mismatch`), or the speech recogniser could not use an audio stream (error/asr/<sid>),
no turn comes: `reply` raises AgentError.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import queue
import re
import threading
import time
import uuid
import wave
from collections.abc import AsyncIterator, Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from agent.bus.config import SERVICE_ENDPOINT, endpoints, loopback_config
from agent.bus.keys import ANY, Keys, check_id, check_owner
from agent.bus.messages import (
    AsrTranscript,
    AudioChunk,
    AudioKind,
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
    Envelope,
    Error,
    Expects,
    MessageError,
    Modality,
    DemoSetup,
    Performance,
    UnderstoodDemo,
    decode,
    decode_error,
    encode,
    encoding_of,
    from_json,
)

DEFAULT_ENDPOINT = SERVICE_ENDPOINT
"""Where `showme run` listens unless told otherwise (zenoh's conventional port 7447 on loopback)."""

DEFAULT_TIMEOUT_S = 60.0
"""How long a reply (or a query) may take; a performance takes a few seconds."""

SOURCE = "chat/client"
"""The envelope `source` of what a client sends: third-party clients use the role `chat`."""

NO_TURN_CODES = frozenset({"unknown_session", "session_mismatch"})
"""Codes of the agent's errors after which no turn follows: there is no session of that id to speak in.
Every other error of the agent comes with turns; an error of the speech recogniser (error/asr/<sid>)
never does (it had nothing to hand on)."""

RATE = 16000
"""Samples per second of audio on the bus (s16le mono)."""

CHUNK_SAMPLES = 1600
"""Samples per audio chunk (100 ms)."""


class AgentError(Exception):
    """An error from a peer: an error reply to a query, or an error on error/<role>/<sid> that ends a reply."""

    def __init__(self, error: Error, key: str = "") -> None:
        super().__init__(f"{key}: {error.code}: {error.message}" if key else f"{error.code}: {error.message}")
        self.error = error
        """The Error message (code, message, context)."""
        self.key = key
        """The key it concerns."""

    @property
    def code(self) -> str:
        """docs/api.md's code; `timeout` when no reply came in time, `no_agent` when no agent is on the bus."""
        return self.error.code


class NoAgentError(AgentError, TimeoutError):
    """No agent answered on the bus (none running, another key root, or not reachable)."""


@dataclass(frozen=True, slots=True)
class Event:
    """One publication of a conversation, decoded."""

    kind: str
    """turn, state, error, partial, transcript, performance, understood or setup."""
    key: str
    """The key it came on."""
    envelope: Envelope
    """The decoded message; `data` is the payload dataclass."""

    @property
    def data(self) -> Any:
        """The payload (DialogueTurn, DialogueState, Error, AsrTranscript, Performance, UnderstoodDemo)."""
        return self.envelope.data


@dataclass(frozen=True, slots=True)
class Reply:
    """The agent's answer to one input: its turns up to the one that expects something."""

    turns: tuple[DialogueTurn, ...] = ()
    """The turns in order; the last one's `expects` is not none."""
    errors: tuple[Error, ...] = ()
    """Errors published for this session while the reply came (the turns say the same for a person)."""
    heard: tuple[AsrTranscript, ...] = ()
    """What the recogniser heard, for audio input."""

    @property
    def expects(self) -> Expects:
        """What the agent waits for now."""
        return self.turns[-1].expects if self.turns else Expects.NONE

    @property
    def text(self) -> str:
        """The turns' texts, one per line."""
        return "\n".join(t.text for t in self.turns if t.text)

    @property
    def question(self) -> dict[str, Any] | None:
        """The pattern asked about, when the reply asks a yes/no question about one."""
        return self.turns[-1].question if self.turns else None

    def __iter__(self) -> Iterator[DialogueTurn]:
        return iter(self.turns)

    def __len__(self) -> int:
        return len(self.turns)

    def __getitem__(self, index: Any) -> Any:
        return self.turns[index]


def client_config(connect: str | Sequence[str] = DEFAULT_ENDPOINT, *, mode: str = "client") -> zenoh.Config:
    """A zenoh.Config that connects to `connect` (one endpoint or several), listens nowhere, scouting off.
    In zenoh's client mode (the default) opening fails at once when nothing listens there."""
    return loopback_config(connect=[connect] if isinstance(connect, str) else list(connect), mode=mode)


# --- the blocking flavour ------------------------------------------------------------------------

class Client:
    """One zenoh session on which to reach agents: conversations, concepts, who is alive.

    `session` is borrowed (never closed here) unless the client opened it (`connect`)."""

    def __init__(self, session: zenoh.Session, keys: Keys | None = None, *, timeout_s: float = DEFAULT_TIMEOUT_S,
                 source: str = SOURCE, owner: str | None = None, teach: bool = False) -> None:
        self.session = session
        self.keys = keys or Keys()
        self.timeout_s = timeout_s
        self.source = source
        self.owner = check_owner(owner, "owner") if owner is not None else None
        """The user this client's sessions belong to (the secure profile's login): they are started and
        ended on dialogue/start/<owner> and dialogue/end/<owner>, with ids '<owner>-...' (the ACL lets a
        user reach only those). None: plain dialogue/start."""
        self.teach = teach
        """Open teaching sessions (dialogue/teach/<owner>): under the secure profile the only ones in
        which the agent learns new actions or forgets, and only teachers may open them."""
        self.app: Any = None
        """The service run in this process (agent.app.AgentApp) when agent.app.embedded made the client."""
        self._owned: zenoh.Session | None = None

    @classmethod
    def connect(cls, endpoint: str | Sequence[str] = DEFAULT_ENDPOINT, *, config: zenoh.Config | None = None,
                key_root: str = "showme", timeout_s: float = DEFAULT_TIMEOUT_S, owner: str | None = None,
                teach: bool = False) -> "Client":
        """A client on a new zenoh session to `endpoint` (or as `config` says); close it, or use `with`.
        NoAgentError when nothing listens there."""
        try:
            session = zenoh.open(config if config is not None else client_config(endpoint))
        except zenoh.ZError as err:
            where = ", ".join(endpoints(config, "connect")) if config is not None else endpoint
            raise NoAgentError(Error(code="no_agent", message=f"cannot reach {where} (is `showme run` running "
                                     f"there?): {str(err).split(' at ')[0]}")) from None
        client = cls(session, Keys(key_root), timeout_s=timeout_s, owner=owner, teach=teach)
        client._owned = session
        return client

    def close(self) -> None:
        """Close the zenoh session if this client opened it."""
        if self._owned is not None:
            session, self._owned = self._owned, None
            session.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def peers(self, timeout_s: float = 1.0) -> list[tuple[str, str]]:
        """(role, instance) of every peer alive on the bus now (liveliness tokens alive/<role>/<instance>)."""
        out = set()
        for reply in self.session.liveliness().get(self.keys.alive_all(), timeout=timeout_s):
            if reply.ok is not None:
                try:
                    name, ids = self.keys.parse(str(reply.ok.key_expr))
                except KeyError:
                    continue
                if name == "alive":
                    out.add((ids["role"], ids["instance"]))
        return sorted(out)

    def wait_agent(self, timeout_s: float | None = None) -> str:
        """The instance of an agent alive on the bus, waiting for one up to `timeout_s`; NoAgentError."""
        found: queue.SimpleQueue[str] = queue.SimpleQueue()

        def on_token(sample: zenoh.Sample) -> None:
            if sample.kind == zenoh.SampleKind.PUT:
                found.put(str(sample.key_expr).rsplit("/", 1)[-1])

        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        sub = self.session.liveliness().declare_subscriber(self.keys.alive("agent", ANY), on_token, history=True)
        try:
            return found.get(timeout=timeout_s)
        except queue.Empty:
            raise NoAgentError(Error(code="no_agent", message=f"no agent alive under {self.keys.prefix} after "
                                     f"{timeout_s:g} s (is `showme run` running, and reachable?)")) from None
        finally:
            sub.undeclare()

    def query(self, key: str, msg: Any = None, *, timeout_s: float | None = None) -> list[Envelope]:
        """Every reply of one query on `key` (a payload dataclass or none), in order; AgentError on an error reply."""
        return _query(self.session, key, msg, self.timeout_s if timeout_s is None else timeout_s, self.source)

    def concepts(self) -> tuple[ConceptSummary, ...]:
        """The learned concepts (queryable concepts)."""
        (env,) = self.query(self.keys.concepts())
        return _expect(env, ConceptList).concepts

    def concept(self, key: str) -> dict[str, Any]:
        """One concept's document (docs/concepts.md) by its key (ConceptSummary.key); AgentError not_found."""
        (env,) = self.query(self.keys.concept(key))
        return _expect(env, ConceptDoc).concept

    def conversation(self, session_id: str | None = None) -> "Conversation":
        """A new dialogue session (or `session_id` resumed), opened; end it with `end()` or use `with`."""
        return Conversation(self, session_id).open()


class Conversation:
    """One dialogue session with an agent, from the client's side."""

    def __init__(self, client: Client, session_id: str | None = None) -> None:
        self.client = client
        self.session = client.session
        self.keys = client.keys
        self.timeout_s = client.timeout_s
        owner = client.owner
        self.sid = (check_id(session_id, "session_id") if session_id is not None
                    else f"{owner}-{uuid.uuid4().hex[:12]}" if owner else uuid.uuid4().hex[:12])
        """The session id (chosen here, so that every key can be subscribed before the session starts)."""
        self.agent: str | None = None
        """The `source` of the agent that owns the session ('agent/<instance>')."""
        self.transcript: list[tuple[str, str]] = []
        """(speaker, text) of the conversation: speaker 'user' or 'agent'."""
        self.states: list[str] = []
        """Every state the session went through, as far as consumed events tell."""
        self.performance: Performance | None = None
        """The latest performance (dialogue/performance/<sid>): what the agent did, with its trajectory."""
        self.understood: UnderstoodDemo | None = None
        """The latest demonstration as the agent understood it (dialogue/understood/<sid>)."""
        self.setup: DemoSetup | None = None
        """Where the typed demonstration under way begins, once the person said so (dialogue/setup/<sid>)."""
        self.teaching: bool | None = None
        """Whether the agent may learn and forget in this session (DialogueStarted.teaching), once open."""
        self.resumed = False
        """True when the session existed already (this client, or another, coming back by its id)."""
        self.prompt: Reply | None = None
        """Of a resumed session: what the agent waits for, as a Reply of the one turn it said last
        (the pending question, with its `question`); None when new or idle."""
        self._mine: dict[str, None] = {}
        """Ids of the inputs this conversation sent (the latest MAX_IDS)."""
        self._others: dict[str, None] = {}
        """Ids of utterances another client sent in this session (it resumed the session by its id):
        the agent's turns that reply to them (envelope `reply_to`) are no part of this client's
        replies. Demonstrations too: they come on demo/<sid>, which this conversation also hears."""
        self._tracker = _Tracker(self)
        self._inbox = _Feed()
        self._subs: list[Any] = []
        self._publishers: dict[str, Any] = {}
        self._unread: collections.deque[tuple[str, str, bytes]] = collections.deque()

    # --- lifetime ---------------------------------------------------------------------------

    def open(self) -> "Conversation":
        """Subscribe to the session's keys, then ask an agent for the session (dialogue/start)."""
        self.client.wait_agent(self.timeout_s)
        self._subscribe(self._inbox.put)
        self._start(self.client.query(self._start_key(), DialogueStartRequest(session_id=self.sid)))
        return self

    def _start_key(self) -> str:
        owner = self.client.owner
        if owner and self.client.teach:
            return self.keys.dialogue_teach_as(owner)
        return self.keys.dialogue_start_as(owner) if owner else self.keys.dialogue_start()

    def end(self) -> int:
        """End the session (dialogue/end) and stop listening; how many turns it had (0 if it was gone,
        or if `close` came first)."""
        n_turns = 0
        if not self._subs:
            return n_turns
        try:
            owner = self.client.owner
            end = self.keys.dialogue_end_as(owner) if owner else self.keys.dialogue_end()
            (env,) = self.client.query(end, DialogueEnd(session_id=self.sid), timeout_s=5.0)
            n_turns = _expect(env, DialogueEnded).n_turns
        except (AgentError, zenoh.ZError, ValueError):
            pass
        finally:
            self.close()
        return n_turns

    def close(self) -> None:
        """Stop listening without ending the session (it can be resumed by its id)."""
        for obj in [*self._subs, *self._publishers.values()]:
            with contextlib.suppress(zenoh.ZError):
                obj.undeclare()
        self._subs.clear()
        self._publishers.clear()

    def __enter__(self) -> "Conversation":
        return self

    def __exit__(self, *exc: object) -> None:
        self.end()

    def _subscribe(self, deliver: Callable[[tuple[str, str, bytes]], None]) -> None:
        # One subscriber for the whole session keeps the agent's order (a record before its turn).
        # A zenoh callback only enqueues: decoding happens where the events are read.
        def on_sample(sample: zenoh.Sample) -> None:
            key = str(sample.key_expr)
            kind = _kind_of(self.keys, key)
            if kind == "input":  # only whose it is: not an event, never queued behind the agent's turns
                self._saw_input(sample.payload.to_bytes())
            elif kind is not None:
                deliver((kind, key, sample.payload.to_bytes()))

        self._subs.append(self.session.declare_subscriber(self.keys.session_all(self.sid), on_sample))
        # demonstrations are inputs too, on demo/<sid> (outside <root>/v1/*/*/<sid>): whose they are.
        # A demonstration reaches this client before the agent's turns answering it (the agent
        # answers only once it has it), so the turns are told apart as an utterance's are.
        self._subs.append(self.session.declare_subscriber(
            self.keys.demo(self.sid), lambda sample: self._saw_input(sample.payload.to_bytes())))

    def _saw_input(self, payload: bytes) -> None:
        """An input in this session: another client's when this conversation did not send it (the
        speech adapter's, which forwards what it heard from whoever spoke, counts as nobody's)."""
        head = _envelope_head(payload)
        if head is None:
            return
        msg_id, source = head
        if msg_id not in self._mine and not source.startswith("asr/"):
            _remember(self._others, msg_id)

    def _start(self, replies: list[Envelope]) -> None:
        started = _expect(replies[0], DialogueStarted)
        if started.session_id != self.sid:
            raise AgentError(Error(code="bad_reply", message=f"asked for session {self.sid}, got {started.session_id}"),
                             self.keys.dialogue_start())
        self.agent = replies[0].source
        self.teaching = started.teaching
        self.resumed = started.resumed
        self.prompt = Reply(turns=(started.prompt,)) if started.prompt is not None else None

    # --- sending ----------------------------------------------------------------------------

    def _put(self, key: str, msg: Any, *, attachment: bytes | None = None, payload: bytes | None = None,
             wait_s: float | None = None) -> str:
        """Put one message (or raw `payload` with an envelope attachment) once a subscriber matches; its id."""
        pub = self._publishers.get(key)
        if pub is None:
            pub = self._publishers[key] = self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
            # a put before the agent's subscriber has reached this session would be lost
            _wait_matching(pub, self.timeout_s if wait_s is None else wait_s, f"a subscriber on {key}")
        msg_id = uuid.uuid4().hex
        _remember(self._mine, msg_id)
        if payload is None:
            pub.put(encode(msg, session_id=self.sid, source=self.client.source, msg_id=msg_id),
                    encoding=encoding_of(msg.TYPE))
        else:
            pub.put(payload, attachment=attachment)
        return msg_id

    def send(self, text: str, *, modality: Modality | str = Modality.TEXT, confidence: float | None = None) -> str:
        """Publish one utterance on dialogue/input/<sid> without waiting; the message id."""
        self.transcript.append(("user", text))
        return self._put(self.keys.dialogue_input(self.sid),
                         DialogueInput(text=text, modality=Modality(modality), confidence=confidence))

    def send_demo(self, demo: Any) -> str:
        """Publish a whole demonstration on demo/<sid> without waiting; the message id. `demo`: a
        DemoMessage or its `data` object as a dict (docs/api.md, `demo`)."""
        msg = _demo_message(demo)
        self.transcript.append(("user", f"[demonstrates: {len(msg.frames)} frames]"))
        return self._put(self.keys.demo(self.sid), msg)

    def send_audio(self, pcm: bytes, *, stream_id: str | None = None, realtime: bool = False) -> int:
        """Stream 16 kHz s16le mono PCM on audio/<stream_id> (start, 100 ms chunks, stop) for this
        session, paced like a microphone with `realtime`; the number of samples. Needs an agent run
        with its speech adapter (`showme run --voice`)."""
        key = self.keys.audio(check_id(stream_id or f"{self.sid}-mic", "stream_id"))
        n = len(pcm) // 2
        step, seq, t0 = 2 * CHUNK_SAMPLES, 0, time.monotonic()
        parts = [(AudioKind.START, b"", 0)]
        parts += [(AudioKind.CHUNK, pcm[i:i + step], i // 2) for i in range(0, 2 * n, step)]
        parts.append((AudioKind.STOP, b"", n))
        for kind, chunk, offset in parts:
            if realtime:
                time.sleep(max(0.0, t0 + offset / RATE - time.monotonic()))
            meta = encode(AudioChunk(kind=kind, seq=seq, sample_offset=offset, session_id=self.sid, rate=RATE),
                          session_id=self.sid, source=self.client.source)
            self._put(key, None, payload=chunk, attachment=meta)
            seq += 1
        return n

    def say(self, text: str, **kwargs: Any) -> Reply:
        """Send one utterance; the agent's reply."""
        self.send(text, **kwargs)
        return self.reply()

    def show(self, demo: Any) -> Reply:
        """Send a whole demonstration (see send_demo); the agent's reply."""
        self.send_demo(demo)
        return self.reply()

    def say_audio(self, pcm: bytes, **kwargs: Any) -> Reply:
        """Stream audio (see send_audio); the agent's reply, with what was heard in `Reply.heard`."""
        self.send_audio(pcm, **kwargs)
        return self.reply()

    def say_wav(self, path: str, **kwargs: Any) -> Reply:
        """say_audio with a 16 kHz mono 16-bit WAV file."""
        return self.say_audio(read_wav(path), **kwargs)

    # --- receiving --------------------------------------------------------------------------

    def next_event(self, timeout_s: float | None = None) -> Event | None:
        """The next publication of this session, waiting up to `timeout_s` (None: the client's timeout); None on timeout."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while True:
            raw = self._unread.popleft() if self._unread else self._inbox.get(max(0.0, deadline - time.monotonic()))
            if raw is None:
                return None
            event = self._tracker.take(raw)
            if event is not None:
                return event

    def events(self, timeout_s: float | None = None) -> Iterator[Event]:
        """Every publication of this session as it comes, until none came for `timeout_s`."""
        while (event := self.next_event(timeout_s)) is not None:
            yield event

    def reply(self, timeout_s: float | None = None) -> Reply:
        """The agent's turns up to the one that expects something (docs/api.md, 'When a reply is complete');
        AgentError for an input that got no turn, or `timeout` when the reply did not come in time."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        builder = _ReplyBuilder(self.keys.dialogue_turn(self.sid), self._others)
        while not builder.done:
            event = self.next_event(max(0.0, deadline - time.monotonic()))
            if event is None:
                builder.timed_out(timeout_s)
            builder.add(event)
        return builder.reply()

    collect = reply

    def state_names(self) -> list[str]:
        """States published so far and not yet returned by this call (reads what has arrived, keeps the rest)."""
        for raw in self._inbox.drain():
            if raw[0] == "state":
                self._tracker.take(raw)
            else:
                self._unread.append(raw)
        out, self._tracker.new_states = self._tracker.new_states, []
        return out

    def wait_performance(self, timeout_s: float | None = None) -> Performance:
        """The performance of the current reply (dialogue/performance/<sid> comes before its perform_done turn)."""
        while self.performance is None:
            if self.next_event(timeout_s) is None:
                raise AgentError(Error(code="timeout", message="no performance was published"),
                                 self.keys.dialogue_performance(self.sid))
        return self.performance


class _Feed:
    """What zenoh's callbacks hand over, oldest first; bounded: past `maxlen` the oldest is dropped
    (a program that never reads its events does not grow without end)."""

    def __init__(self, maxlen: int = 10000) -> None:
        self._items: collections.deque[tuple[str, str, bytes]] = collections.deque(maxlen=maxlen)
        self._cond = threading.Condition()
        self.n_dropped = 0
        """Publications dropped because nobody read them in time."""

    def put(self, item: tuple[str, str, bytes]) -> None:
        with self._cond:
            if len(self._items) == self._items.maxlen:
                self.n_dropped += 1
            self._items.append(item)
            self._cond.notify()

    def get(self, timeout_s: float) -> tuple[str, str, bytes] | None:
        with self._cond:
            if not self._cond.wait_for(lambda: self._items, timeout=timeout_s):
                return None
            return self._items.popleft()

    def drain(self) -> list[tuple[str, str, bytes]]:
        with self._cond:
            out = list(self._items)
            self._items.clear()
            return out


class _Tracker:
    """Decodes one raw publication into an Event and keeps the conversation's bookkeeping."""

    def __init__(self, conv: Any) -> None:
        self.conv = conv
        self.new_states: list[str] = []

    def take(self, raw: tuple[str, str, bytes]) -> Event | None:
        kind, key, payload = raw
        try:
            env = decode(payload, max_bytes=None, expect=_KINDS[kind])
        except MessageError:  # a peer's bug; a client cannot act on it
            return None
        data = env.data
        if kind == "turn" and data.text:
            self.conv.transcript.append(("agent", data.text))
        elif kind == "state":
            self.conv.states.append(data.state)
            self.new_states.append(data.state)
        elif kind == "performance":
            self.conv.performance = data
        elif kind == "understood":
            self.conv.understood = data
        elif kind == "setup":
            self.conv.setup = data
        return Event(kind=kind, key=key, envelope=env)


class _ReplyBuilder:
    """The rule of a complete reply, shared by both flavours."""

    def __init__(self, key: str, others: Mapping[str, None] | None = None) -> None:
        self.key = key
        self.others = others if others is not None else {}
        """Ids of other clients' inputs in the session: what replies to them is not this reply."""
        self.turns: list[DialogueTurn] = []
        self.errors: list[Error] = []
        self.heard: list[AsrTranscript] = []
        self.done = False

    def add(self, event: Event) -> None:
        if event.envelope.reply_to is not None and event.envelope.reply_to in self.others:
            return  # the agent answering another client in this session
        if event.kind == "turn":
            self.turns.append(event.data)
            self.done = event.data.expects != Expects.NONE
        elif event.kind == "error":
            self.errors.append(event.data)
            if event.data.code in NO_TURN_CODES or event.key.split("/")[-2] == "asr":
                raise AgentError(event.data, event.key)
        elif event.kind == "transcript":
            self.heard.append(event.data)

    def timed_out(self, timeout_s: float) -> None:
        raise AgentError(Error(code="timeout", message=f"no complete reply after {timeout_s:g} s "
                               f"({len(self.turns)} turns came)", context={"turns": [t.text for t in self.turns]}),
                         self.key)

    def reply(self) -> Reply:
        return Reply(turns=tuple(self.turns), errors=tuple(self.errors), heard=tuple(self.heard))


# --- the asyncio flavour ------------------------------------------------------------------------

class AsyncClient:
    """`Client` for asyncio programs (a web bridge, a bot): the same methods, awaited."""

    def __init__(self, client: Client) -> None:
        self.sync = client
        """The blocking client underneath (its session, keys, timeout)."""

    @classmethod
    async def connect(cls, endpoint: str | Sequence[str] = DEFAULT_ENDPOINT, **kwargs: Any) -> "AsyncClient":
        """As Client.connect."""
        return cls(await asyncio.to_thread(Client.connect, endpoint, **kwargs))

    @classmethod
    def of(cls, session: zenoh.Session, keys: Keys | None = None, **kwargs: Any) -> "AsyncClient":
        """An async client on a borrowed zenoh session."""
        return cls(Client(session, keys, **kwargs))

    async def close(self) -> None:
        await asyncio.to_thread(self.sync.close)

    async def __aenter__(self) -> "AsyncClient":
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def peers(self, timeout_s: float = 1.0) -> list[tuple[str, str]]:
        return await asyncio.to_thread(self.sync.peers, timeout_s)

    async def wait_agent(self, timeout_s: float | None = None) -> str:
        return await asyncio.to_thread(self.sync.wait_agent, timeout_s)

    async def query(self, key: str, msg: Any = None, *, timeout_s: float | None = None) -> list[Envelope]:
        return await asyncio.to_thread(self.sync.query, key, msg, timeout_s=timeout_s)

    async def concepts(self) -> tuple[ConceptSummary, ...]:
        return await asyncio.to_thread(self.sync.concepts)

    async def concept(self, key: str) -> dict[str, Any]:
        return await asyncio.to_thread(self.sync.concept, key)

    async def conversation(self, session_id: str | None = None) -> "AsyncConversation":
        """A new dialogue session, opened; `await conv.end()` or `async with`."""
        return await AsyncConversation(self, session_id).open()


class AsyncConversation:
    """`Conversation` for asyncio: events arrive on an asyncio queue fed from zenoh's callbacks."""

    def __init__(self, client: AsyncClient, session_id: str | None = None) -> None:
        self.client = client
        self.sync = Conversation(client.sync, session_id)
        """The blocking conversation underneath: its publishing and bookkeeping (sid, transcript, states, performance)."""
        self._loop: asyncio.AbstractEventLoop | None = None
        self._queue: asyncio.Queue[tuple[str, str, bytes]] | None = None

    @property
    def sid(self) -> str:
        return self.sync.sid

    @property
    def transcript(self) -> list[tuple[str, str]]:
        return self.sync.transcript

    @property
    def performance(self) -> Performance | None:
        return self.sync.performance

    @property
    def understood(self) -> UnderstoodDemo | None:
        return self.sync.understood

    @property
    def setup(self) -> DemoSetup | None:
        return self.sync.setup

    @property
    def resumed(self) -> bool:
        return self.sync.resumed

    @property
    def prompt(self) -> Reply | None:
        return self.sync.prompt

    async def open(self) -> "AsyncConversation":
        self._loop = asyncio.get_running_loop()
        self._queue = asyncio.Queue(maxsize=10000)
        loop, q = self._loop, self._queue

        def put(raw: tuple[str, str, bytes]) -> None:  # on the loop: bounded as the blocking flavour's feed
            if q.full():
                q.get_nowait()
            q.put_nowait(raw)

        await self.client.wait_agent(self.sync.timeout_s)
        self.sync._subscribe(lambda raw: loop.call_soon_threadsafe(put, raw))
        self.sync._start(await self.client.query(self.sync._start_key(), DialogueStartRequest(session_id=self.sid)))
        return self

    async def end(self) -> int:
        return await asyncio.to_thread(self.sync.end)

    async def close(self) -> None:
        await asyncio.to_thread(self.sync.close)

    async def __aenter__(self) -> "AsyncConversation":
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.end()

    async def send(self, text: str, **kwargs: Any) -> str:
        return await asyncio.to_thread(self.sync.send, text, **kwargs)

    async def send_demo(self, demo: Any) -> str:
        return await asyncio.to_thread(self.sync.send_demo, demo)

    async def send_audio(self, pcm: bytes, **kwargs: Any) -> int:
        return await asyncio.to_thread(self.sync.send_audio, pcm, **kwargs)

    async def say(self, text: str, **kwargs: Any) -> Reply:
        await self.send(text, **kwargs)
        return await self.reply()

    async def show(self, demo: Any) -> Reply:
        await self.send_demo(demo)
        return await self.reply()

    async def say_audio(self, pcm: bytes, **kwargs: Any) -> Reply:
        await self.send_audio(pcm, **kwargs)
        return await self.reply()

    async def next_event(self, timeout_s: float | None = None) -> Event | None:
        """As Conversation.next_event, awaited."""
        deadline = time.monotonic() + (self.sync.timeout_s if timeout_s is None else timeout_s)
        while True:
            try:
                raw = await asyncio.wait_for(self._queue.get(), max(0.0, deadline - time.monotonic()))
            except (asyncio.TimeoutError, TimeoutError):
                return None
            event = self.sync._tracker.take(raw)
            if event is not None:
                return event

    async def events(self, timeout_s: float | None = None) -> AsyncIterator[Event]:
        """Every publication of this session as it comes, until none came for `timeout_s`."""
        while (event := await self.next_event(timeout_s)) is not None:
            yield event

    async def reply(self, timeout_s: float | None = None) -> Reply:
        """As Conversation.reply, awaited."""
        timeout_s = self.sync.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        builder = _ReplyBuilder(self.sync.keys.dialogue_turn(self.sid), self.sync._others)
        while not builder.done:
            event = await self.next_event(max(0.0, deadline - time.monotonic()))
            if event is None:
                builder.timed_out(timeout_s)
            builder.add(event)
        return builder.reply()


# --- helpers -------------------------------------------------------------------------------------

_KINDS: Mapping[str, tuple[type, ...]] = {
    "turn": (DialogueTurn,), "state": (DialogueState,), "error": (Error,), "partial": (AsrTranscript,),
    "transcript": (AsrTranscript,), "performance": (Performance,), "understood": (UnderstoodDemo,),
    "setup": (DemoSetup,),
}


_KIND_OF_KEY: Mapping[str, str] = {
    "dialogue_input": "input",  # whose utterances they are (Conversation._saw_input), not events
    "dialogue_turn": "turn", "dialogue_state": "state", "error": "error", "asr_partial": "partial",
    "asr_transcript": "transcript", "dialogue_performance": "performance", "dialogue_understood": "understood",
    "dialogue_setup": "setup",
}
"""Event kind of each key a session's events come on (the others under it, speech audio, are not events)."""


MAX_IDS = 1000
"""How many input ids a conversation remembers (its own, and other clients')."""


def _remember(ids: dict[str, None], msg_id: str) -> None:
    """Add `msg_id` to an insertion-ordered set of ids, dropping the oldest past MAX_IDS."""
    ids[msg_id] = None
    while len(ids) > MAX_IDS:
        del ids[next(iter(ids))]


_HEAD = re.compile(rb'"(id|source)"\s*:\s*"([^"\\]*)"')


def _envelope_head(payload: bytes) -> tuple[str, str] | None:
    """(id, source) of an envelope, read without decoding a demonstration's megabytes of frames
    when the envelope's own fields come before its `data` (as agent.bus.messages.encode writes
    them; any other order is read whole); None when it is no envelope."""
    cut = payload.find(b'"data"')
    if cut > 0:
        fields = dict((k.decode(), v.decode("utf-8", "replace")) for k, v in _HEAD.findall(payload[:cut]))
        if "id" in fields:
            return fields["id"], fields.get("source", "")
    try:
        doc = json.loads(payload)
    except ValueError:
        return None
    if not isinstance(doc, dict) or not isinstance(doc.get("id"), str):
        return None
    return doc["id"], str(doc.get("source") or "")


def _kind_of(keys: Keys, key: str) -> str | None:
    try:
        name, _ids = keys.parse(key)
    except KeyError:
        return None
    return _KIND_OF_KEY.get(name)


def _expect(env: Envelope, cls: type) -> Any:
    if not isinstance(env.data, cls):
        raise AgentError(Error(code="bad_reply", message=f"expected {cls.TYPE}, got {env.type}"))
    return env.data


def _wait_matching(entity: Any, timeout_s: float, what: str) -> None:
    """Wait until a publisher or querier has a match (zenoh's matching listener, no polling)."""
    matched = threading.Event()
    listener = entity.declare_matching_listener(lambda status: status.matching and matched.set())
    try:
        if not entity.matching_status.matching and not matched.wait(timeout_s):
            raise NoAgentError(Error(code="no_agent", message=f"no {what} after {timeout_s:g} s"))
    finally:
        listener.undeclare()


def _query(session: zenoh.Session, key: str, msg: Any, timeout_s: float, source: str) -> list[Envelope]:
    # no consolidation: a stream of replies on one key must all arrive (docs/api.md, "Queries")
    querier = session.declare_querier(key, timeout=timeout_s, consolidation=zenoh.ConsolidationMode.NONE)
    try:
        _wait_matching(querier, timeout_s, f"queryable on {key}")
        kwargs = {} if msg is None else {"payload": encode(msg, source=source), "encoding": encoding_of(msg.TYPE)}
        out = []
        for reply in querier.get(**kwargs):
            if reply.ok is not None:
                out.append(decode(reply.ok.payload.to_bytes(), max_bytes=None))
            else:
                raise AgentError(_reply_error(reply.err), key)
    finally:
        querier.undeclare()
    if not out:
        raise AgentError(Error(code="timeout", message=f"no reply in {timeout_s:g} s"), key)
    return out


def _reply_error(err: zenoh.ReplyError) -> Error:
    raw = err.payload.to_bytes()
    if str(err.encoding).startswith("application/json"):
        return decode_error(raw)
    text = raw.decode("utf-8", "replace")  # zenoh's own: 'Timeout'
    return Error(code="timeout" if text.strip().lower() == "timeout" else "remote", message=text)


def _demo_message(demo: DemoMessage | Mapping[str, Any]) -> DemoMessage:
    if isinstance(demo, DemoMessage):
        return demo
    if isinstance(demo, Mapping):
        return from_json(DemoMessage, dict(demo))
    raise TypeError(f"a demonstration is a DemoMessage or its data object, not {type(demo).__name__} "
                    "(sim.capture.demo_message converts an agent.core.concepts.Demonstration)")


def read_wav(path: str) -> bytes:
    """The samples of a 16 kHz mono 16-bit PCM WAV file; ValueError naming what differs."""
    with wave.open(str(path), "rb") as w:
        got = (w.getframerate(), w.getnchannels(), w.getsampwidth())
        if got != (RATE, 1, 2):
            raise ValueError(f"{path}: {got[0]} Hz, {got[1]} channel(s), {8 * got[2]}-bit; the bus takes "
                             f"{RATE} Hz mono 16-bit (convert it, e.g. sox IN.wav -r 16000 -c 1 -b 16 OUT.wav)")
        return w.readframes(w.getnframes())
