"""The web bridge's one door to zenoh: sessions, inputs, demonstrations, audio, the table, presence.

Everything the page needs from the zenoh API (docs/api.md) goes through `WebBus`, so that
switching to the client library (agent/client.py, issue 14) is one class. Zenoh callbacks only
hand decoded values to the listener a caller registered (they must not block: zenoh-python
docs/concepts.rst); the blocking calls (queries, waits) are plain methods that the web server runs
in worker threads.
"""

from __future__ import annotations

import logging
import threading
import uuid
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import zenoh

from agent.bus.keys import Keys
from agent.bus.messages import (
    AsrTranscript,
    AudioKind,
    ConceptDoc,
    ConceptList,
    DemoMessage,
    DialogueEnd,
    DialogueInput,
    DialogueStartRequest,
    DialogueState,
    DialogueTurn,
    DragKind,
    Error,
    MessageError,
    Modality,
    ScenePoses,
    SimDrag,
    SimState,
    decode,
    encode,
)
from agent.bus.node import RELIABLE, Caller, RemoteError, publish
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
    """The subscriptions of one dialogue session (its keys only: a secure profile's ACL lets a user
    read the sessions it opened, not every session)."""

    def __init__(self, session: zenoh.Session, keys: Keys, sid: str, on_event: Callable[[SessionEvent], None]) -> None:
        self.sid = sid
        self.on_event = on_event
        self._speech: dict[str, _Speech] = {}
        self._lock = threading.Lock()
        decoders: list[tuple[str, Callable[[zenoh.Sample], None]]] = [
            (keys.dialogue_turn(sid), self._typed("turn", DialogueTurn)),
            (keys.dialogue_state(sid), self._typed("state", DialogueState)),
            (keys.dialogue_input(sid), self._typed("input", DialogueInput)),
            (keys.asr_partial(sid), self._typed("partial", AsrTranscript)),
            (keys.asr_transcript(sid), self._typed("transcript", AsrTranscript)),
            (keys.error("agent", sid), self._typed("error", Error)),
            (keys.error("asr", sid), self._typed("error", Error)),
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
                 on_presence: Callable[[Mapping[str, int]], None] | None = None) -> None:
        from agent.bus.keys import default_instance

        self.session = session
        self.keys = keys or Keys()
        self.instance = instance or f"web-{default_instance()}"
        self.source = f"{ROLE}/{self.instance}"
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

    def _request(self, key: str, msg: Any = None, *, what: str, **kwargs: Any) -> list[Any]:
        try:
            with Caller(self.session, key, timeout_s=QUERY_TIMEOUT_S, match_timeout_s=2.0,
                        source=self.source) as caller:
                return caller.call(msg, **kwargs)
        except TimeoutError:
            raise BusUnavailable(f"{what} is not running") from None

    def start_session(self) -> str:
        """A new dialogue session with the agent; its id."""
        (env,) = self._request(self.keys.dialogue_start(), DialogueStartRequest(session_id=None), what="The agent")
        return env.data.session_id

    def end_session(self, sid: str) -> None:
        try:
            self._request(self.keys.dialogue_end(), DialogueEnd(session_id=sid), what="The agent", session_id=sid)
        except (BusUnavailable, RemoteError, zenoh.ZError) as err:
            _LOGGER.info("web: could not end session %s: %s", sid, err)

    def feed(self, sid: str, on_event: Callable[[SessionEvent], None]) -> SessionFeed:
        """Subscribe to session `sid`'s turns, states, inputs, transcripts, speech and errors."""
        return SessionFeed(self.session, self.keys, sid, on_event)

    def say(self, sid: str, text: str) -> None:
        publish(self.session, self.keys.dialogue_input(sid), DialogueInput(text=text, modality=Modality.TEXT),
                session_id=sid, source=self.source)

    def show(self, sid: str, demo: DemoMessage) -> None:
        """A whole demonstration for session `sid`."""
        publish(self.session, self.keys.demo(sid), demo, session_id=sid, source=self.source)

    def audio(self, sid: str) -> AudioOut:
        """A new push-to-talk stream for session `sid`."""
        return AudioOut(self.session, self.keys, sid, self.source)

    def concepts(self) -> list[dict[str, Any]]:
        """Every learned concept's document (docs/concepts.md)."""
        (env,) = self._request(self.keys.concepts(), what="The agent")
        listing: ConceptList = env.data
        out = []
        for summary in listing.concepts:
            try:
                (doc,) = self._request(self.keys.concept(summary.key), what="The agent")
            except RemoteError as err:  # forgotten meanwhile
                _LOGGER.info("web: concept %s: %s", summary.key, err)
                continue
            if isinstance(doc.data, ConceptDoc):
                out.append(doc.data.concept)
        return out

    # --- the table ---------------------------------------------------------------------------

    def sim_state(self) -> SimState:
        (env,) = self._request(self.keys.sim_state(), what="The simulator")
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


__all__ = ["AudioOut", "BusUnavailable", "SessionEvent", "SessionFeed", "WebBus", "encode_for_browser"]
