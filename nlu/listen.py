"""The streaming speech front end: audio -> VAD -> recognizer (grammar by the dialogue's `expects`) -> input.

``Listener`` is fed 16 kHz mono s16le chunks (about 100 ms, as on ``audio/<stream_id>``). The
energy detector (nlu.vad) finds an utterance; from its start (with ``preroll_ms`` of audio
before it) the chunks are streamed into the Recognizer with the grammar that
``nlu.grammar.Grammars`` chooses for what the dialogue expects, giving partial texts; at its
end the transcript is taken, and decoded again with the open model when it holds "[unk]".
The grammar is fixed when the utterance starts (``expect`` takes effect at the next one).

``ConfirmGate`` is the confirmation policy, pure: a transcript whose mean word confidence is
below ``min_mean`` (0.6), or with a key word (a colour, path, manner, yes/no...) below ``min_content`` (0.5), is not passed to
the dialogue; the agent asks "Did you say <text>?" instead, and a yes forwards it, a no asks
the user to say it again, anything else is heard as a new utterance.

    listener = Listener(rec, Grammars(rec.missing_words))
    listener.expect("yes_no")
    for chunk in chunks:
        for event in listener.push(chunk):
            if isinstance(event, Heard):
                result = gate.hear(event)      # -> result.forward (a DialogueInput) or result.say
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Any

from agent.bus.messages import DialogueInput, Modality
from nlu.asr import UNK, AsrError, Transcript, Word
from nlu.grammar import OPEN, Grammars, Plan, has_unk, repair
from nlu import lexicon as lx
from nlu.vad import SAMPLE_RATE, Endpointer, VadConfig, VadEventKind

_LOGGER = logging.getLogger(__name__)

def _key_words() -> frozenset[str]:
    from nlu.answers import ANSWER_PHRASES

    words: set[str] = set()
    for table in (lx.COLOURS, lx.PATHS, lx.MANNERS, lx.SHAPES, lx.DIRECTIONS):
        for entry in table:
            for phrase in entry.phrases:
                words.update(phrase.replace("-", " ").split())
    for kind in ("yes", "no"):
        words.update(p for p in ANSWER_PHRASES[kind] if " " not in p)
    return frozenset(words - {"to", "of", "the", "a", "on", "in", "me", "up", "down", "by", "from", "at", "side",
                              "it", "is", "that", "i", "you", "not"})


KEY_WORDS = _key_words()
"""Words that decide what the agent does: colours, paths, manners, shapes, directions, yes and no.
A key word below ConfidencePolicy.min_content asks for confirmation, and so does a word the
lexicon does not know (it may be a new word to learn). Verbs and nouns are not key words:
the motion verbs all mean the same to the agent, and Vosk is often unsure of them when right."""


def is_key_word(word: str) -> bool:
    """Whether a recognized word's confidence decides on its own (KEY_WORDS, or a word the lexicon lacks)."""
    return word in KEY_WORDS or not lx.is_known_word(word)


# --- the confirmation policy (pure) ------------------------------------------------------------

@dataclass(frozen=True, slots=True)
class ConfidencePolicy:
    """When a transcript is too unsure to act on."""

    min_mean: float = 0.6
    """Mean word confidence below this asks for confirmation."""
    min_content: float = 0.5
    """A key word (is_key_word) below this asks for confirmation."""

    def __post_init__(self) -> None:
        for name in ("min_mean", "min_content"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"ConfidencePolicy.{name} must be in [0, 1], got {value!r}")


@dataclass(frozen=True, slots=True)
class Assessment:
    """What the policy makes of one transcript."""

    is_confident: bool
    """Whether the text may go to the dialogue as it is."""
    reason: str
    """'ok', 'empty', 'low_mean' or 'low_word'."""
    low_words: tuple[str, ...] = ()
    """Key words below min_content."""


def spoken_text(words: tuple[Word, ...] | list[Word], text: str = "") -> str:
    """The words without "[unk]", joined; `text` without "[unk]" when there are no words."""
    parts = [w.word for w in words] if words else text.split()
    return " ".join(p for p in parts if p != UNK)


def assess(transcript: Transcript, policy: ConfidencePolicy = ConfidencePolicy()) -> Assessment:
    """Apply the policy to a transcript (its words' Vosk confidences)."""
    words = [w for w in transcript.words if w.word != UNK]
    if not words:
        if spoken_text((), transcript.text):  # text without word details: trust the mean
            ok = transcript.confidence >= policy.min_mean
            return Assessment(ok, "ok" if ok else "low_mean")
        return Assessment(False, "empty")
    low = tuple(w.word for w in words if is_key_word(w.word) and w.conf < policy.min_content)
    mean = sum(w.conf for w in words) / len(words)
    if mean < policy.min_mean:
        return Assessment(False, "low_mean", low)
    if low:
        return Assessment(False, "low_word", low)
    return Assessment(True, "ok")


@dataclass(frozen=True, slots=True)
class Heard:
    """One utterance as recognized."""

    transcript: Transcript
    """The final transcript (after any open-model fallback)."""
    plan: str = "open"
    """The grammar plan it was first decoded with (yes_no, domain, open)."""
    fell_back: bool = False
    """Whether "[unk]" made it decode the audio again with the open model."""
    start_sample: int = 0
    """Where the utterance starts in its stream (16 kHz samples)."""
    end_sample: int = 0
    """Where the detector heard it end (16 kHz samples)."""

    @property
    def text(self) -> str:
        """The words said, without "[unk]"."""
        return spoken_text(self.transcript.words, self.transcript.text)

    @property
    def confidence(self) -> float:
        """Mean word confidence of the transcript."""
        return self.transcript.confidence

    def to_input(self, confidence: float | None = None) -> DialogueInput:
        """The dialogue input of this utterance (modality speech)."""
        conf = self.confidence if confidence is None else confidence
        return DialogueInput(text=self.text, modality=Modality.SPEECH, confidence=round(float(conf), 4))


@dataclass(frozen=True, slots=True)
class Partial:
    """Text recognized so far in the open utterance."""

    text: str
    """The partial text."""


@dataclass(frozen=True, slots=True)
class GateResult:
    """What the gate does with one utterance."""

    forward: DialogueInput | None = None
    """The input to give the dialogue, or None."""
    say: str | None = None
    """What the agent says itself instead (a confirmation question, a request to repeat)."""
    expects: str | None = None
    """What the gate waits for now: 'yes_no' while a confirmation is open, None: the dialogue's."""
    assessment: Assessment | None = None
    """The policy's verdict on the utterance, when it was assessed."""


def did_you_say(text: str) -> str:
    """The confirmation question."""
    return f"Did you say: {text}?"


NOT_CAUGHT = "Sorry, I did not catch that. Please say it again."
SAY_AGAIN = "Sorry. Please say it again."


@dataclass
class ConfirmGate:
    """Confirmation before a doubtful transcript reaches the dialogue (one per conversation)."""

    policy: ConfidencePolicy = field(default_factory=ConfidencePolicy)
    """Thresholds."""
    pending: Heard | None = None
    """The utterance awaiting the user's yes or no."""

    @property
    def expects(self) -> str | None:
        """'yes_no' while a confirmation question is open."""
        return "yes_no" if self.pending is not None else None

    def hear(self, heard: Heard) -> GateResult:
        """One utterance in; what to forward or say."""
        from nlu.answers import interpret_answer

        if self.pending is not None:
            pending, self.pending = self.pending, None
            answer = interpret_answer(heard.text)
            if answer.kind == "yes":
                # The user confirmed the words: they are as certain as typed text now.
                return GateResult(forward=pending.to_input(confidence=1.0))
            if answer.kind == "no":
                return GateResult(say=SAY_AGAIN)
            # neither: the user said something else, heard as a new utterance
        verdict = assess(heard.transcript, self.policy)
        if verdict.reason == "empty":
            return GateResult(say=NOT_CAUGHT, assessment=verdict)
        if not verdict.is_confident:
            self.pending = heard
            return GateResult(say=did_you_say(heard.text), expects="yes_no", assessment=verdict)
        return GateResult(forward=heard.to_input(), assessment=verdict)


# --- the streaming front end --------------------------------------------------------------------

def decode(recognizer: Any, pcm: bytes, plan: Plan = OPEN) -> Heard:
    """One whole utterance (16 kHz s16le) with a plan: the grammar, then the open model on "[unk]"."""
    t = repair(recognizer.transcribe(pcm, plan.grammar), plan)
    fell_back = False
    if plan.fallback_open and has_unk(t.text):
        t, fell_back = recognizer.transcribe(pcm, None), True
    return Heard(transcript=t, plan=plan.name, fell_back=fell_back, end_sample=len(pcm) // 2)


class Listener:
    """One audio stream: ``push`` chunks, get ``Partial`` and ``Heard`` events.

    Drives a shared ``nlu.asr.Recognizer`` (one open utterance at a time; a stream that starts
    speaking while another stream's utterance is open is decoded whole when it ends).
    Not thread-safe: one thread feeds one Listener.
    """

    def __init__(self, recognizer: Any, grammars: Grammars | None = None, *, vad: VadConfig = VadConfig(),
                 preroll_ms: int = 300, max_utterance_s: float = 30.0) -> None:
        self.recognizer = recognizer
        """The nlu.asr.Recognizer (or anything with transcribe/start/feed/finish)."""
        self.grammars = grammars
        """Grammar plans by `expects`; None: always the open model."""
        self.vad = Endpointer(vad)
        """The utterance detector."""
        self.preroll = SAMPLE_RATE * preroll_ms // 1000
        """Samples before the detected start that are decoded too (the detector starts late)."""
        self.max_samples = int(max_utterance_s * SAMPLE_RATE)
        """An utterance is cut here (16 kHz samples)."""
        self.expects = "utterance"
        """What the dialogue expects; chooses the next utterance's grammar."""
        self.n_samples = 0
        """Samples pushed so far."""
        self._ring = bytearray()
        self._ring_start = 0
        self._utt: bytearray | None = None
        self._utt_start = 0
        self._plan: Plan = OPEN
        self._streaming = False
        self._n_heard = 0
        self._unheard = bytearray()

    @property
    def in_utterance(self) -> bool:
        """Whether an utterance is open."""
        return self._utt is not None

    def expect(self, expects: str) -> None:
        """Set what the dialogue expects (takes effect at the next utterance)."""
        self.expects = str(getattr(expects, "value", expects))

    def plan(self) -> Plan:
        """The plan the next utterance gets."""
        return self.grammars.for_expects(self.expects) if self.grammars is not None else OPEN

    def push(self, chunk: bytes) -> list[Heard | Partial]:
        """Feed s16le PCM; the events it completes, in order."""
        if len(chunk) % 2:
            raise AsrError("bad_audio", f"s16le PCM must have an even number of bytes, got {len(chunk)}")
        was_open = self._utt is not None
        self._ring += chunk
        self.n_samples += len(chunk) // 2
        keep = 2 * (self.preroll + 2 * SAMPLE_RATE) + len(chunk)
        if len(self._ring) > keep:
            cut = len(self._ring) - keep
            cut -= cut % 2
            del self._ring[:cut]
            self._ring_start += cut // 2
        if self._n_heard == 0 and len(self._unheard) < 2 * self.max_samples:
            self._unheard += chunk
        out: list[Heard | Partial] = []
        if was_open:
            partial = self._feed(chunk)
            if partial:
                out.append(Partial(partial))
        for ev in self.vad.push(chunk):
            if ev.kind is VadEventKind.SPEECH_START and self._utt is None:
                self._begin(ev.sample)
            elif ev.kind is VadEventKind.SPEECH_END and self._utt is not None:
                out.append(self._end(ev.sample))
        if self._utt is not None and self.n_samples - self._utt_start >= self.max_samples:
            _LOGGER.info("utterance longer than %.0f s: cut", self.max_samples / SAMPLE_RATE)
            out.append(self._end(self.n_samples))
        return out

    def flush(self) -> list[Heard]:
        """End of stream: the open utterance, if any, ends here. A stream in which the detector
        heard nothing (speech in loud noise) is decoded whole: start..stop bounds an utterance too."""
        if self._utt is not None:
            return [self._end(self.n_samples)]
        if self._n_heard == 0 and self._unheard:
            pcm, self._unheard = bytes(self._unheard), bytearray()
            self._n_heard += 1
            heard = decode(self.recognizer, pcm, self.plan())
            return [heard] if heard.transcript.text else []
        return []

    def cancel(self) -> None:
        """Drop the open utterance (its audio is discarded)."""
        if self._utt is not None and self._streaming:
            self.recognizer.cancel()
        self._utt, self._streaming = None, False

    def _begin(self, sample: int) -> None:
        start = max(sample - self.preroll, self._ring_start)
        audio = bytes(self._ring[2 * (start - self._ring_start):])
        self._utt, self._utt_start, self._plan = bytearray(), start, self.plan()
        try:
            self.recognizer.start(self._plan.grammar)
            self._streaming = True
        except AsrError as err:
            if err.code != "busy":
                raise
            self._streaming = False  # another stream holds the recognizer: decode whole at the end
        self._feed(audio)

    def _feed(self, pcm: bytes) -> str | None:
        self._utt += pcm
        return self.recognizer.feed(pcm) if self._streaming else None

    def _end(self, sample: int) -> Heard:
        pcm, start, plan, streaming = bytes(self._utt), self._utt_start, self._plan, self._streaming
        self._utt, self._streaming = None, False
        self._n_heard += 1
        self._unheard = bytearray()
        if not streaming:
            heard = decode(self.recognizer, pcm, plan)
        else:
            t = repair(self.recognizer.finish(), plan)
            fell_back = False
            if plan.fallback_open and has_unk(t.text):
                t, fell_back = self.recognizer.transcribe(pcm, None), True
            heard = Heard(transcript=t, plan=plan.name, fell_back=fell_back)
        return Heard(transcript=heard.transcript, plan=heard.plan, fell_back=heard.fell_back,
                     start_sample=start, end_sample=sample)
