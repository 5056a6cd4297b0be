"""The agent's speech adapter on zenoh (DESIGN.md sections 5 and 6, docs/speech.md).

Two peers on one zenoh session, each with its own worker thread (zenoh callbacks only enqueue):

- **asr**: subscribes ``audio/<stream_id>`` (PCM s16le mono 16 kHz; attachment an ``audio.chunk``
  envelope: start, chunk..., stop); each stream gets an ``nlu.listen.Listener`` whose grammar
  follows what the stream's dialogue session expects (its last agent turn on
  ``dialogue/turn/<sid>``); publishes ``asr/partial/<sid>`` and ``asr/transcript/<sid>``, and
  passes each utterance through the confirmation gate (``nlu.listen.ConfirmGate``): a
  confident one goes to ``dialogue/input/<sid>`` (modality speech, with its confidence), a
  doubtful one makes the adapter ask "Did you say ...?" itself (a ``dialogue.turn`` from
  ``asr/<instance>``, act ask_confirm, expects yes_no). Serves ``asr/transcribe`` (a WAV file in,
  an ``asr.transcript`` out; parameter ``expects=utterance|yes_no|demonstration|none`` picks
  the grammar plan, default the open model). When a turn performs or informs, it asks the
  agent's ``concepts`` queryable for learned names and rebuilds the domain grammar with new words.
- **tts**: subscribes ``dialogue/turn/*`` and speaks every turn's text with ``nlg.tts.Speaker``
  on ``tts/audio/<sid>``: start, 100 ms chunks, stop; the attachment envelope's ``reply_to`` is
  the id of the turn spoken.

One Recognizer serves every stream, one open utterance at a time (a second stream that starts
speaking meanwhile is decoded whole at its end).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import zenoh

from agent.bus.keys import ANY, BadId, Keys, default_instance
from agent.bus.messages import (
    MAX_BYTES,
    Act,
    AsrTranscript,
    AudioChunk,
    AudioKind,
    ConceptList,
    DialogueTurn,
    Expects,
    MessageError,
    Word,
    decode,
    encode,
)
from agent.bus.node import RELIABLE, Node, Request, RemoteError, request, wait_until
from nlu.asr import SAMPLE_RATE, Transcript
from nlu.grammar import Grammars
from nlu.listen import ConfidencePolicy, ConfirmGate, Heard, Listener, Partial, SpeechDecoder
from nlu.meaning import Context, MeaningChooser

_LOGGER = logging.getLogger(__name__)

CHUNK_SAMPLES = 1600
"""Samples per tts/audio chunk (100 ms at 16 kHz)."""

MAX_WAV_BYTES = 16 << 20
"""Largest WAV accepted by asr/transcribe (about 8 minutes of 16 kHz s16)."""

RATE = 16000
"""Sample rate on the bus."""

TALK_SCENE = {
    "schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
    "objects": [{"id": "red", "colour": "red", "position": [0.0, -0.1]},
                {"id": "green", "colour": "green", "position": [0.0, 0.0]},
                {"id": "blue", "colour": "blue", "position": [0.3, 0.2]},
                {"id": "yellow", "colour": "yellow", "position": [-0.3, 0.2]},
                {"id": "orange", "colour": "orange", "position": [0.32, -0.25]},
                {"id": "purple", "colour": "purple", "position": [-0.32, -0.25]}],
}
"""The scene of a spoken conversation (`showme talk`, `showme listen`): the paper's red block two
blocks south of the green one, and the other colours a request is likely to name, each once,
far enough apart that a block moved around or next to another has room."""


def scene_line(scene: Mapping[str, Any] | None = None) -> str:
    """What is on the table, in words: "On the table: a red, a green and an orange block."."""
    colours = [str(o.get("colour", o.get("id", "?"))) for o in (scene or TALK_SCENE).get("objects", ())]
    if not colours:
        return "The table is empty."
    counts: dict[str, int] = {}
    for c in colours:
        counts[c] = counts.get(c, 0) + 1
    parts = [(f"{'an' if c[0] in 'aeiou' else 'a'} {c}" if n == 1 else f"{n} {c}") for c, n in counts.items()]
    listed = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
    return f"On the table: {listed} block{'s' if len(colours) > 1 and any(n > 1 for n in counts.values()) else ''}."


def scene_context(expects: str, scene: Mapping[str, Any] | None = None, words: tuple[str, ...] = ()):
    """The nlu.meaning.Context of a scene document (default TALK_SCENE) for what the dialogue expects."""
    from nlu.meaning import Context

    colours = tuple(str(o.get("colour", "")) for o in (scene or TALK_SCENE).get("objects", ()))
    return Context(expects=str(getattr(expects, "value", expects)), colours=tuple(c for c in colours if c),
                   words=tuple(words), n_blocks=len(colours))


def agent_context(agent: Any, scene: Any) -> Callable[[str | None, str], Context]:
    """(sid, expects) -> Context from an in-process AgentNode: the colours of the session's scene
    (`scene`, a sim.scene.Scene, before the session has one) and the words of the concept it is
    learning. Read from the voice adapter's thread; the values are replaced, never mutated, by the
    agent, so a read sees one state or the next."""
    from nlu.grammar import concept_words

    def context(sid: str | None, expects: str) -> Context:
        session = agent.sessions.get(sid) if sid is not None else None
        sc = getattr(session, "scene", None) or scene
        colours = tuple(b.colour for b in sc.objects)
        pending = getattr(session, "pending", None)
        words = concept_words([pending.concept]) if pending is not None else ()
        expects = str(getattr(expects, "value", expects))
        return Context(expects=expects, colours=colours, words=words, n_blocks=len(colours),
                       mover=_mover_colour(session, sc) if expects == "demonstration" else None,
                       relative=getattr(session, "last_move_relative", None) if expects == "demonstration" else None)

    return context


def _mover_colour(session: Any, scene: Any) -> str | None:
    """The colour of the block a demonstration under way moves: the block moved last, else the
    request's theme (as agent.session.Session._one_move takes a move with no theme or "it")."""
    pending = getattr(session, "pending", None)
    binding = getattr(pending, "binding", None) or {}
    block = getattr(session, "last_mover", None) or binding.get("theme")
    return next((b.colour for b in getattr(scene, "objects", ()) if b.id == block), None) if block else None


def _bus_expects(expects: str) -> Expects:
    """What a turn expects on the bus (the grammar's 'which' is an utterance there)."""
    return Expects.UTTERANCE if expects in ("which", "slot") else Expects(expects)


def bus_transcript(heard: Heard, *, is_final: bool = True) -> AsrTranscript:
    """The asr.transcript message of an utterance."""
    t = heard.transcript
    return AsrTranscript(text=heard.text, is_final=is_final,
                         words=tuple(Word(word=w.word, conf=round(w.conf, 4), start=round(w.start, 3),
                                          end=round(w.end, 3)) for w in t.words),
                         confidence=round(heard.confidence, 4) if heard.choice is not None else None)


def audio_attachment(kind: AudioKind, seq: int, offset: int, sid: str | None, *, reply_to: str | None = None,
                     source: str | None = None) -> bytes:
    """The attachment bytes of one audio sample (an audio.chunk envelope)."""
    return encode(AudioChunk(kind=kind, seq=seq, sample_offset=offset, session_id=sid, rate=RATE),
                  session_id=sid, reply_to=reply_to, source=source)


def publish_audio(session: zenoh.Session, key: str, pcm: bytes, sid: str | None, *, chunk_samples: int = CHUNK_SAMPLES,
                  reply_to: str | None = None, source: str | None = None, match_timeout_s: float = 10.0,
                  realtime: bool = False) -> int:
    """Put PCM on `key` as start, chunks, stop (the audio protocol); returns the number of samples.

    `realtime`: pace the chunks at the audio's own rate, as a microphone delivers them (the
    stop goes out when the last chunk's audio has ended); otherwise as fast as possible.

    Waits (up to `match_timeout_s`, else TimeoutError) until a subscriber matches: a put
    before the listener's declaration has reached this session is lost, and a stream
    without its start would never be heard. With match_timeout_s <= 0 it does not wait
    (the agent's own speech goes out whether or not anyone listens)."""
    publisher = session.declare_publisher(key, congestion_control=RELIABLE)
    try:
        if match_timeout_s > 0:
            wait_until(lambda: publisher.matching_status.matching, match_timeout_s, f"a listener on {key}")
        seq = 0
        publisher.put(b"", attachment=audio_attachment(AudioKind.START, seq, 0, sid, reply_to=reply_to, source=source))
        step = 2 * chunk_samples
        t0 = time.monotonic()
        for i in range(0, len(pcm), step):
            if realtime:
                time.sleep(max(0.0, t0 + i / 2 / SAMPLE_RATE - time.monotonic()))
            seq += 1
            publisher.put(pcm[i:i + step], attachment=audio_attachment(AudioKind.CHUNK, seq, i // 2, sid,
                                                                       reply_to=reply_to, source=source))
        if realtime:
            time.sleep(max(0.0, t0 + len(pcm) / 2 / SAMPLE_RATE - time.monotonic()))
        seq += 1
        publisher.put(b"", attachment=audio_attachment(AudioKind.STOP, seq, len(pcm) // 2, sid, reply_to=reply_to,
                                                       source=source))
    finally:
        publisher.undeclare()
    return len(pcm) // 2


@dataclass
class _Stream:
    """One open audio stream."""

    stream_id: str
    sid: str | None
    listener: Listener
    next_seq: int = 1
    n_gaps: int = 0
    n_heard: int = 0


@dataclass
class _Conversation:
    """What the adapter knows of one dialogue session."""

    expects: str = "utterance"
    """What the agent's last turn expects ('which' after "Which part is wrong?": nlu.grammar)."""
    parts: tuple[str, ...] = ()
    """The parts the agent listed with its last "Which part is wrong?" (else ())."""
    gate: ConfirmGate = field(default_factory=ConfirmGate)
    """Its confirmation gate."""


class VoiceNode:
    """The asr and tts peers of the agent; a context manager on an open zenoh session."""

    def __init__(self, session: zenoh.Session, keys: Keys, *, recognizer: Any, speaker: Any = None,
                 instance: str | None = None, policy: ConfidencePolicy = ConfidencePolicy(),
                 learn_from_agent: bool = True, parse: Any = None,
                 context: Callable[[str | None, str], Context] | None = None) -> None:
        self.session = session
        self.keys = keys
        self.recognizer = recognizer
        """The nlu.asr.Recognizer (entered by the caller)."""
        self.speaker = speaker
        """An entered nlg.tts.Speaker, or None: no tts peer."""
        self.instance = instance or default_instance()
        self.policy = policy
        """The confirmation thresholds."""
        self.learn_from_agent = learn_from_agent
        """Ask the agent's concepts queryable for new words after it performs."""
        self.grammars = Grammars(recognizer.missing_words)
        """Grammar plans, rebuilt when a concept with a new word is learned."""
        self.parse = parse
        """parse(text, expects) for reading the hypotheses (nlu.parse); None: a Parser of its own."""
        self.context = context
        """(sid, expects) -> the dialogue's Context (scene colours, words); None: TALK_SCENE and learned words."""
        self.chooser: MeaningChooser | None = None
        """Chooses among the n-best by meaning (set up on entering)."""
        self._own_parser: Any = None
        self.asr = Node(session, keys, "asr", self.instance,
                        capabilities=("audio", "asr_transcribe", "asr_partial", "asr_transcript"),
                        models={"asr": str(getattr(recognizer, "model_dir", ""))})
        self.tts = Node(session, keys, "tts", self.instance, capabilities=("tts_audio",),
                        models={"tts": str(getattr(getattr(speaker, "engine", None), "value", ""))}) \
            if speaker is not None else None
        self.streams: dict[str, _Stream] = {}
        """Open audio streams by stream id (asr worker only)."""
        self.conversations: dict[str, _Conversation] = {}
        """Dialogue sessions heard of, by sid (asr worker only)."""
        self.heard: list[tuple[str | None, Heard]] = []
        """Every utterance recognized, with its sid (for tests and talk)."""
        self.n_spoken = 0
        """Turns spoken on tts/audio."""
        self._subscribers: list[Any] = []

    # --- lifetime --------------------------------------------------------------------------------

    def __enter__(self) -> "VoiceNode":
        if self.parse is None:
            from nlu.parse import Parser

            self._own_parser = Parser().__enter__()
            self.parse = self._own_parser.parse
        self.chooser = MeaningChooser(self.parse)
        self.asr.__enter__()
        self.asr.server.add(self.keys.asr_transcribe(), self._handle_transcribe, max_bytes=MAX_WAV_BYTES)
        self.grammars.domain(self._context(None, "utterance").colours)  # vocabulary check up front
        self.grammars.yes_no()
        self._subscribers.append(self.session.declare_subscriber(self.keys.audio(ANY), self._on_audio_sample))
        self._subscribers.append(self.session.declare_subscriber(self.keys.dialogue_turn(ANY), self._on_turn_sample))
        self.asr.declare_alive()
        if self.tts is not None:
            self.tts.__enter__()
            self.tts.declare_alive()
        _LOGGER.info("voice %s: asr%s under %s", self.instance, " and tts" if self.tts else "", self.keys.prefix)
        return self

    def __exit__(self, *exc: object) -> None:
        for sub in self._subscribers:
            try:
                sub.undeclare()
            except zenoh.ZError:
                pass
        self._subscribers.clear()
        if self.tts is not None:
            self.tts.__exit__(*exc)
        self.asr.__exit__(*exc)
        if self._own_parser is not None:
            self._own_parser.__exit__(*exc)
            self._own_parser = None

    # --- zenoh callbacks: copy out and enqueue, nothing else ----------------------------------

    def _on_audio_sample(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        att = None if sample.attachment is None else sample.attachment.to_bytes()
        self.asr.server.call(lambda: self._on_audio(key, payload, att))

    def _on_turn_sample(self, sample: zenoh.Sample) -> None:
        key, payload = str(sample.key_expr), sample.payload.to_bytes()
        self.asr.server.call(lambda: self._on_turn(key, payload))
        if self.tts is not None:
            self.tts.server.call(lambda: self._speak(key, payload))

    # --- asr -----------------------------------------------------------------------------------

    def _conversation(self, sid: str) -> _Conversation:
        conv = self.conversations.get(sid)
        if conv is None:
            conv = self.conversations[sid] = _Conversation(gate=ConfirmGate(self.policy, parse=self.parse))
        return conv

    def _listen_for(self, sid: str) -> None:
        """Every stream of the session decodes its next utterance for what the dialogue expects now."""
        conv = self._conversation(sid)
        also = conv.expects if conv.gate.expects else None  # behind our own "Did you say ...?"
        for stream in self.streams.values():
            if stream.sid == sid:
                # a correction may come while our "Did you say ...?" about a request is open, or once
                # the agent, asking to be shown the request it took, has said how it heard it
                corrects = conv.gate.corrects or (also is None and conv.expects == "demonstration"
                                                  and conv.gate.took_request)
                parts = conv.gate.slot_words if conv.gate.expects == "slot" else conv.parts
                stream.listener.expect(self._expects_of(sid), parts, also=also, corrects=corrects)

    def _expects_of(self, sid: str | None) -> str:
        if sid is None:
            return "utterance"
        conv = self._conversation(sid)
        return conv.gate.expects or conv.expects

    def _on_turn(self, key: str, payload: bytes) -> None:
        try:
            name, ids = self.keys.parse(key)
            env = decode(payload, expect=(DialogueTurn,))
        except (BadId, MessageError) as err:
            _LOGGER.debug("voice: ignoring turn on %s: %s", key, err)
            return
        sid = ids.get("sid")
        if name != "dialogue_turn" or sid is None or not str(env.source or "").startswith("agent/"):
            return  # our own confirmation turns do not change what the dialogue expects
        turn = env.data
        conv = self._conversation(sid)
        if turn.expects is not Expects.NONE:
            q = turn.question
            if q is not None and getattr(q, "kind", "") == "which" and getattr(q, "parts", ()):
                conv.expects, conv.parts = "which", tuple(q.parts)  # the parts by number or in words
            else:
                conv.expects, conv.parts = turn.expects.value, ()
            self._listen_for(sid)
        if self.learn_from_agent and turn.act is Act.PERFORM_DONE:
            self._learn_words()

    def _learn_words(self) -> None:
        try:
            replies = request(self.session, self.keys.concepts(), timeout_s=5.0, match_timeout_s=1.0)
        except (RemoteError, TimeoutError, zenoh.ZError) as err:
            _LOGGER.info("voice: could not list concepts: %s", err)
            return
        names = [c.name for env in replies if isinstance(env.data, ConceptList) for c in env.data.concepts]
        if self.grammars.learn(names):
            _LOGGER.info("voice: domain grammar rebuilt with %s", ", ".join(self.grammars.learned))
            self.grammars.domain(self._context(None, "utterance").colours)

    def _on_audio(self, key: str, payload: bytes, attachment: bytes | None) -> None:
        stream_id = sid = None
        try:
            name, ids = self.keys.parse(key)
            if name != "audio":
                return
            stream_id = ids["stream_id"]
            if attachment is None:
                raise MessageError("bad_envelope", f"{key}: audio without an audio.chunk attachment")
            env = decode(attachment, expect=(AudioChunk,))
            meta: AudioChunk = env.data
            sid = meta.session_id or env.session_id
            if meta.rate != RATE:
                raise MessageError("bad_payload", f"audio rate must be {RATE} Hz, got {meta.rate}", {"field": "rate"})
            self._audio(stream_id, sid, meta, payload)
        except (MessageError, BadId) as err:
            code = getattr(err, "code", "bad_envelope")
            self.asr.publish_error(sid, code, getattr(err, "message", str(err)), {"key": key})
        except Exception as err:  # our bug or the recognizer's: tell, drop the stream, keep serving
            _LOGGER.exception("while handling %s", key)
            if stream_id is not None:
                stream = self.streams.pop(stream_id, None)
                if stream is not None:
                    stream.listener.cancel()
            self.asr.publish_error(sid, getattr(err, "code", "internal"), f"{type(err).__name__}: {err}", {"key": key})

    def _audio(self, stream_id: str, sid: str | None, meta: AudioChunk, pcm: bytes) -> None:
        stream = self.streams.get(stream_id)
        if meta.kind is AudioKind.START or stream is None:
            if stream is not None:  # a new start: the old utterance ends here
                self._events(stream, stream.listener.flush())
            listener = Listener(self.recognizer, self.grammars, chooser=self.chooser,
                                context=lambda expects, sid=sid: self._context(sid, expects))
            stream = self.streams[stream_id] = _Stream(stream_id, sid, listener, next_seq=meta.seq + 1)
            if sid is not None:
                self._listen_for(sid)
            else:
                listener.expect(self._expects_of(sid))
            if meta.kind is AudioKind.START:
                return
        elif meta.seq != stream.next_seq:
            stream.n_gaps += 1
            _LOGGER.warning("audio/%s: seq %d after %d (lost or reordered samples)", stream_id, meta.seq,
                            stream.next_seq - 1)
        stream.next_seq = meta.seq + 1
        if meta.kind is AudioKind.STOP:
            del self.streams[stream_id]
            self._events(stream, stream.listener.flush())
            if stream.n_heard == 0 and stream.sid is not None:  # silence only: say so, or the user waits
                self._gate(stream.sid, Heard(transcript=Transcript(text="")))
            return
        if len(pcm) % 2:
            raise MessageError("bad_payload", f"s16le PCM needs an even number of bytes, got {len(pcm)}")
        self._events(stream, stream.listener.push(pcm))

    def _events(self, stream: _Stream, events: list) -> None:
        tsid = stream.sid or stream.stream_id
        for ev in events:
            if isinstance(ev, Partial):
                self.asr.publish(self.keys.asr_partial(tsid), AsrTranscript(text=ev.text, is_final=False),
                                 session_id=stream.sid)
                continue
            stream.n_heard += 1
            self.heard.append((stream.sid, ev))
            self.asr.publish(self.keys.asr_transcript(tsid), bus_transcript(ev), session_id=stream.sid)
            _LOGGER.info("heard %r (confidence %.2f, %s%s)", ev.text, ev.confidence, ev.plan,
                         ", open-model fallback" if ev.fell_back else "")
            if stream.sid is not None:
                self._gate(stream.sid, ev)

    def _gate(self, sid: str, heard: Heard) -> None:
        conv = self._conversation(sid)
        result = conv.gate.hear(heard)
        if result.forward is not None:
            self.asr.publish(self.keys.dialogue_input(sid), result.forward, session_id=sid)
        elif result.say is not None:
            asking = result.expects in ("yes_no", "slot")  # "Did you say ...?", "Did you say around or past?"
            self.asr.publish(self.keys.dialogue_turn(sid),
                             DialogueTurn(text=result.say, act=Act.ASK_CONFIRM if asking else Act.INFORM,
                                          expects=_bus_expects(result.expects or conv.expects)), session_id=sid)
        self._listen_for(sid)

    def _context(self, sid: str | None, expects: str) -> Context:
        """What the dialogue and its scene say about the next utterance (for the choice by meaning)."""
        if self.context is not None:
            try:
                ctx = self.context(sid, expects)
                return Context(expects=ctx.expects, colours=ctx.colours,
                               words=tuple(dict.fromkeys(ctx.words + self.grammars.learned)), n_blocks=ctx.n_blocks,
                               parts=ctx.parts, rejected=self._rejected(sid))
            except Exception:  # the agent's state is read from another thread: never let it stop the hearing
                _LOGGER.exception("voice: reading the dialogue's context failed")
        return replace(scene_context(expects, words=self.grammars.learned), rejected=self._rejected(sid))

    def _rejected(self, sid: str | None) -> tuple:
        """The meanings the person just turned down in this dialogue (ConfirmGate.rejected)."""
        conv = self.conversations.get(sid) if sid is not None else None
        return conv.gate.rejected if conv is not None else ()

    def _handle_transcribe(self, req: Request) -> AsrTranscript:
        from nlu.audio import AudioError, load_pcm16k

        params = dict(p.split("=", 1) for p in req.parameters.split(";") if "=" in p) if req.parameters else {}
        expects = params.get("expects")
        try:
            plan = self.grammars.for_expects(expects) if expects else None
        except ValueError as err:
            raise MessageError("bad_payload", str(err), {"field": "expects"}) from None
        if not req.payload:
            raise MessageError("bad_audio", "asr/transcribe needs a WAV file as the query payload")
        if len(req.payload) > MAX_WAV_BYTES:
            raise MessageError("too_large", f"WAV of {len(req.payload)} bytes exceeds {MAX_WAV_BYTES}")
        try:
            pcm = load_pcm16k(req.payload, name="the query's audio")
        except AudioError as err:
            raise MessageError("bad_audio", str(err)) from None
        if plan is None:  # the open model, Vosk's best string
            return bus_transcript(SpeechDecoder(self.recognizer).decode(pcm))
        context = self._context(None, expects)
        if context is not None and context.colours:  # the request grammar of the blocks on the table
            plan = self.grammars.for_expects(expects, colours=context.colours)
        heard = SpeechDecoder(self.recognizer, self.chooser).decode(pcm, plan, context)
        return bus_transcript(heard)

    # --- tts -----------------------------------------------------------------------------------

    def _speak(self, key: str, payload: bytes) -> None:
        try:
            name, ids = self.keys.parse(key)
            env = decode(payload, expect=(DialogueTurn,))
        except (BadId, MessageError):
            return
        sid = ids.get("sid")
        text = env.data.text.strip()
        if name != "dialogue_turn" or sid is None or not text:
            return
        try:
            pcm, _ = self.speaker.synthesize(text, rate=RATE)
        except Exception as err:  # TtsError or piper's: tell, keep serving
            _LOGGER.exception("while speaking %r", text)
            self.tts.publish_error(sid, "tts_failed", f"{type(err).__name__}: {err}", {"text": text[:200]})
            return
        publish_audio(self.session, self.keys.tts_audio(sid), pcm, sid, reply_to=env.id, source=self.tts.source,
                      match_timeout_s=0)
        self.n_spoken += 1


def parse_audio_attachment(attachment: bytes | None) -> Mapping[str, Any]:
    """(for clients) The audio.chunk fields and envelope of an audio sample's attachment."""
    if attachment is None:
        raise MessageError("bad_envelope", "audio sample without an attachment")
    env = decode(attachment, max_bytes=MAX_BYTES, expect=(AudioChunk,))
    return {"kind": env.data.kind, "seq": env.data.seq, "sample_offset": env.data.sample_offset,
            "session_id": env.data.session_id, "reply_to": env.reply_to}
