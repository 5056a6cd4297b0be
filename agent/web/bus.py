"""The web bridge's one door to zenoh: sessions, inputs, demonstrations, audio, the table, presence.

Everything the page needs from the zenoh API (docs/api.md) goes through `WebBus`. The dialogue goes
through the client library (agent/client.py, the one door for integrators): each tab's session is an
`agent.client.AsyncConversation` (its turns, states, errors and transcripts in the agent's order,
what it sends waits for the agent's subscriber), the concepts and the simulator's state are the
client's queries. What the client library does not do stays here: the inputs others publish for the
session (the speech recogniser's), the agent's spoken replies, the push-to-talk stream (sent as it
is spoken, not as one buffer), the table's live poses, `sim/drag` and who is alive (pushed as it
changes, not asked). Zenoh callbacks only hand decoded values to the listener a caller registered
(they must not block: zenoh-python docs/concepts.rst); the blocking calls (queries, waits) are plain
methods that the web server runs in worker threads.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import (
    AudioKind,
    DemoMessage,
    DialogueInput,
    DragKind,
    MessageError,
    ScenePoses,
    SimDrag,
    SimState,
    decode,
    encode,
)
from agent.bus.node import RELIABLE, Caller, RemoteError
from agent.client import AgentError, AsyncClient, AsyncConversation, Client, NoAgentError
from agent.voice import audio_attachment, parse_audio_attachment

_LOGGER = logging.getLogger(__name__)

ROLE = "chat"
"""The role the bridge speaks as (docs/api.md: a client of the dialogue)."""

QUERY_TIMEOUT_S = 10.0
"""How long a query of the bridge waits for its answer."""


class BusUnavailable(RuntimeError):
    """A peer the page needs is not on the bus (the agent, the simulator), in plain English."""


@dataclass(frozen=True, slots=True)
class SessionEvent:
    """Something that happened in one dialogue session, as the page shows it."""

    kind: str
    """turn, state, input, partial, transcript, speech or error."""
    data: Any
    """DialogueTurn, DialogueState, DialogueInput, AsrTranscript (partial and transcript), bytes
    of s16le 16 kHz PCM (speech: one whole reply), or Error."""
    source: str | None = None
    """The sender's role/instance."""


@dataclass
class _Speech:
    pcm: list[bytes] = field(default_factory=list)


class SessionFeed:
    """What the page shows of one dialogue session beyond the client library's events: the inputs
    published for it (the speech recogniser's, another client's) and the agent's spoken replies
    (its keys only: a secure profile's ACL lets a user read the sessions it opened, not every session)."""

    def __init__(self, session: zenoh.Session, keys: Keys, sid: str, on_event: Callable[[SessionEvent], None]) -> None:
        self.sid = sid
        self.on_event = on_event
        self._speech: dict[str, _Speech] = {}
        self._lock = threading.Lock()
        decoders: list[tuple[str, Callable[[zenoh.Sample], None]]] = [
            (keys.dialogue_input(sid), self._typed("input", DialogueInput)),
            (keys.tts_audio(sid), self._on_speech),
        ]
        self._subscribers = [session.declare_subscriber(key, handler) for key, handler in decoders]

    def _typed(self, kind: str, cls: type) -> Callable[[zenoh.Sample], None]:
        def on_sample(sample: zenoh.Sample) -> None:
            try:
                env = decode(sample.payload.to_bytes(), expect=(cls,))
            except MessageError as err:
                _LOGGER.warning("web: ignoring a bad %s message on %s: %s", kind, sample.key_expr, err)
                return
            self.on_event(SessionEvent(kind, env.data, env.source))
        return on_sample

    def _on_speech(self, sample: zenoh.Sample) -> None:
        try:
            meta = parse_audio_attachment(None if sample.attachment is None else sample.attachment.to_bytes())
        except MessageError as err:
            _LOGGER.warning("web: ignoring bad speech audio: %s", err)
            return
        key = meta["reply_to"] or ""
        with self._lock:
            if meta["kind"] is AudioKind.START:
                self._speech[key] = _Speech()
            elif meta["kind"] is AudioKind.CHUNK:
                self._speech.setdefault(key, _Speech()).pcm.append(sample.payload.to_bytes())
            else:
                speech = self._speech.pop(key, None)
                if speech is None or not speech.pcm:
                    return
                pcm = b"".join(speech.pcm)
        if meta["kind"] is AudioKind.STOP:
            self.on_event(SessionEvent("speech", pcm))

    def close(self) -> None:
        for sub in self._subscribers:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subscribers.clear()


EVENT_KINDS = frozenset({"turn", "state", "error", "partial", "transcript", "understood", "setup"})
"""The client library's events the page shows (agent.client.Event.kind)."""


@contextlib.contextmanager
def _agent_errors(what: str) -> Any:
    """The client library's errors as the bridge's: nobody answering is BusUnavailable (`what` is
    not running); an error reply is RemoteError, with the peer's own explanation."""
    try:
        yield
    except NoAgentError:
        raise BusUnavailable(f"{what} is not running") from None
    except AgentError as err:
        if err.code in ("timeout", "no_agent"):
            raise BusUnavailable(f"{what} is not running") from None
        raise RemoteError(err.error, err.key) from None


class WebConversation:
    """One tab's dialogue session: an `agent.client.AsyncConversation` whose events are handed to
    `on_event` as they come (a task on the event loop), and a SessionFeed for the rest. Open, use
    and close it on the event loop."""

    def __init__(self, bus: "WebBus", on_event: Callable[[SessionEvent], None]) -> None:
        self.bus = bus
        self.on_event = on_event
        self.conv: AsyncConversation | None = None
        self.feed: SessionFeed | None = None
        self._pump: asyncio.Task | None = None

    @property
    def sid(self) -> str:
        return self.conv.sid

    async def open(self) -> "WebConversation":
        with _agent_errors("The agent"):
            self.conv = await AsyncConversation(AsyncClient(self.bus.client)).open()
        self.feed = await asyncio.to_thread(SessionFeed, self.bus.session, self.bus.keys, self.conv.sid,
                                            self.on_event)
        self._pump = asyncio.ensure_future(self._events())
        return self

    async def _events(self) -> None:
        while True:
            event = await self.conv.next_event(3600.0)
            if event is not None and event.kind in EVENT_KINDS:
                self.on_event(SessionEvent(event.kind, event.data, event.envelope.source))

    async def say(self, text: str) -> None:
        with _agent_errors("The agent"):
            await self.conv.send(text)

    async def show(self, demo: DemoMessage) -> None:
        """A whole demonstration."""
        with _agent_errors("The agent"):
            await self.conv.send_demo(demo)

    async def close(self, *, end: bool = True) -> None:
        """Stop listening; with `end`, end the session at the agent too (dialogue/end)."""
        if self._pump is not None:
            self._pump.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._pump
            self._pump = None
        if self.feed is not None:
            await asyncio.to_thread(self.feed.close)
            self.feed = None
        if self.conv is not None:
            conv, self.conv = self.conv, None
            await (conv.end() if end else conv.close())


class AudioOut:
    """One push-to-talk utterance on audio/<stream_id>: start, 100 ms chunks of s16le, stop."""

    def __init__(self, session: zenoh.Session, keys: Keys, sid: str, source: str) -> None:
        self.sid = sid
        self.source = source
        # '<sid>-...': a secure profile's ACL lets a user send audio only under its own sessions' ids
        self.stream_id = f"{sid}-mic-{uuid.uuid4().hex[:8]}"
        self._publisher = session.declare_publisher(keys.audio(self.stream_id), congestion_control=RELIABLE)
        self._seq = 0
        self._offset = 0
        self._pending = b""
        self._put(AudioKind.START, b"")

    def _put(self, kind: AudioKind, pcm: bytes) -> None:
        self._publisher.put(pcm, attachment=audio_attachment(kind, self._seq, self._offset, self.sid,
                                                             source=self.source))
        self._seq += 1
        self._offset += len(pcm) // 2

    def write(self, pcm: bytes) -> None:
        """More samples (any length; sent in 100 ms chunks)."""
        self._pending += pcm
        step = 3200
        while len(self._pending) >= step:
            chunk, self._pending = self._pending[:step], self._pending[step:]
            self._put(AudioKind.CHUNK, chunk)

    def close(self) -> None:
        """The button was let go: the rest, then stop."""
        if self._publisher is None:
            return
        tail = self._pending[:len(self._pending) // 2 * 2]
        if tail:
            self._put(AudioKind.CHUNK, tail)
        self._pending = b""
        self._put(AudioKind.STOP, b"")
        self._publisher.undeclare()
        self._publisher = None


class WebBus:
    """The bridge's zenoh side on one open session: use as a context manager.

    `on_poses(frame)` gets every scene/poses frame (decoded, as ScenePoses); `on_presence(roles)`
    the roles alive now (a mapping role -> number of instances) whenever that changes."""

    def __init__(self, session: zenoh.Session, keys: Keys | None = None, *, instance: str | None = None,
                 on_poses: Callable[[ScenePoses], None] | None = None,
                 on_presence: Callable[[Mapping[str, int]], None] | None = None,
                 owner: str | None = None, may_teach: bool = True) -> None:
        from agent.bus.keys import default_instance

        self.session = session
        self.keys = keys or Keys()
        self.instance = instance or f"web-{default_instance()}"
        self.source = f"{ROLE}/{self.instance}"
        self.client = Client(session, self.keys, timeout_s=QUERY_TIMEOUT_S, source=self.source, owner=owner,
                             teach=may_teach)
        """The client library on the same zenoh session: the dialogue, the concepts, the queries."""
        self.owner = owner
        """The secure profile's user this bus is logged in as (its sessions are '<owner>-...'), or None."""
        self.may_teach = may_teach
        """Whether this user may demonstrate and move the blocks (the secure profile's teachers)."""
        self.on_poses = on_poses
        self.on_presence = on_presence
        self._alive: set[tuple[str, str]] = set()
        self._lock = threading.Lock()
        self._subscribers: list[Any] = []
        self._drag: Caller | None = None
        self._drag_lock = threading.Lock()

    def __enter__(self) -> "WebBus":
        self._subscribers.append(self.session.declare_subscriber(self.keys.scene_poses(), self._on_poses))
        self._subscribers.append(self.session.liveliness().declare_subscriber(
            self.keys.alive_all(), self._on_alive, history=True))
        self._drag = Caller(self.session, self.keys.sim_drag(), timeout_s=QUERY_TIMEOUT_S, match_timeout_s=1.0,
                            source=self.source).__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        for sub in self._subscribers:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subscribers.clear()
        if self._drag is not None:
            self._drag.__exit__()
            self._drag = None

    # --- what is on the bus ------------------------------------------------------------------

    def _on_poses(self, sample: zenoh.Sample) -> None:
        if self.on_poses is None:
            return
        try:
            frame = decode(sample.payload.to_bytes(), expect=(ScenePoses,)).data
        except MessageError as err:
            _LOGGER.debug("web: ignoring a bad pose frame: %s", err)
            return
        self.on_poses(frame)

    def _on_alive(self, sample: zenoh.Sample) -> None:
        try:
            name, ids = self.keys.parse(str(sample.key_expr))
        except KeyError:
            return
        if name != "alive":
            return
        peer = (ids["role"], ids["instance"])
        with self._lock:
            if sample.kind == zenoh.SampleKind.DELETE:
                self._alive.discard(peer)
            else:
                self._alive.add(peer)
            roles = self._roles()
        if self.on_presence is not None:
            self.on_presence(roles)

    def _roles(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for role, _ in self._alive:
            out[role] = out.get(role, 0) + 1
        return out

    def roles(self) -> dict[str, int]:
        """Role -> number of live instances, now."""
        with self._lock:
            return self._roles()

    # --- dialogue --------------------------------------------------------------------------------

    def conversation(self, on_event: Callable[[SessionEvent], None]) -> WebConversation:
        """A new dialogue session (not yet open: `await conv.open()` on the event loop); its events
        go to `on_event`, from the loop's thread or zenoh's."""
        return WebConversation(self, on_event)

    def audio(self, sid: str) -> AudioOut:
        """A new push-to-talk stream for session `sid`."""
        return AudioOut(self.session, self.keys, sid, self.source)

    def concepts(self) -> list[dict[str, Any]]:
        """Every learned concept's document (docs/concepts.md)."""
        with _agent_errors("The agent"):
            listing = self.client.concepts()
        out = []
        for summary in listing:
            try:
                with _agent_errors("The agent"):
                    out.append(self.client.concept(summary.key))
            except RemoteError as err:  # forgotten meanwhile
                _LOGGER.info("web: concept %s: %s", summary.key, err)
        return out

    # --- the table ---------------------------------------------------------------------------

    def sim_state(self) -> SimState:
        with _agent_errors("The simulator"):
            (env,) = self.client.query(self.keys.sim_state())
        if not isinstance(env.data, SimState):
            raise MessageError(f"sim/state answered {env.type}, not sim.state")
        return env.data

    def drag(self, kind: DragKind, x: float, y: float) -> str | None:
        """A pointer on the table (sim/drag); the block held afterwards, or None."""
        if self._drag is None:
            raise RuntimeError("WebBus used outside its with block")
        with self._drag_lock:
            try:
                (env,) = self._drag.call(SimDrag(kind=kind, x=x, y=y))
            except TimeoutError:
                raise BusUnavailable("The simulator is not running") from None
        return env.data.obj


def encode_for_browser(msg: Any) -> dict[str, Any]:
    """A payload dataclass as the plain JSON object of its `data` (what the page reads)."""
    import json

    return json.loads(encode(msg))["data"]


__all__ = ["AudioOut", "BusUnavailable", "SessionEvent", "SessionFeed", "WebBus", "WebConversation",
           "encode_for_browser"]
