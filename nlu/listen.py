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

from collections.abc import Callable, Sequence

from agent.bus.messages import DialogueInput, Modality
from nlu.asr import UNK, Alternative, AsrError, Transcript, Word, with_nbest
from nlu.grammar import OPEN, Grammars, Plan, has_unk, repair, repair_alternatives
from nlu import lexicon as lx
from nlu.meaning import CONFIRM_ANSWER_BELOW, CONFIRM_BELOW, CONFIRM_MOVE_BELOW, NBEST, Choice, Context, MeaningChooser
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
    min_meaning: float = CONFIRM_BELOW
    """For an utterance decoded for meaning (nlu.meaning): a calibrated p_correct below this asks
    for confirmation (the word thresholds above then do not apply)."""
    min_answer: float = CONFIRM_ANSWER_BELOW
    """The same for a choice that means a yes, no or don't-know answer."""
    min_move: float = CONFIRM_MOVE_BELOW
    """The same for a choice that means a demonstration move."""

    def __post_init__(self) -> None:
        for name in ("min_mean", "min_content", "min_meaning", "min_answer", "min_move"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"ConfidencePolicy.{name} must be in [0, 1], got {value!r}")

    def least_meaning(self, meaning: tuple | None) -> float:
        """The p_correct below which a choice with this meaning (nlu.meaning.meaning) is confirmed."""
        kind = meaning[:1] if meaning is not None else ()
        return self.min_answer if kind == ("answer",) else self.min_move if kind == ("move",) else self.min_meaning


@dataclass(frozen=True, slots=True)
class Assessment:
    """What the policy makes of one transcript."""

    is_confident: bool
    """Whether the text may go to the dialogue as it is."""
    reason: str
    """'ok', 'empty', 'low_mean', 'low_word' or 'low_meaning'."""
    low_words: tuple[str, ...] = ()
    """Key words below min_content."""


def spoken_text(words: tuple[Word, ...] | list[Word], text: str = "") -> str:
    """The words without "[unk]", joined; `text` without "[unk]" when there are no words."""
    parts = [w.word for w in words] if words else text.split()
    return " ".join(p for p in parts if p != UNK)


def assess(transcript: Transcript, policy: ConfidencePolicy = ConfidencePolicy(),
           choice: Choice | None = None) -> Assessment:
    """Apply the policy to a transcript: the calibrated meaning confidence of its `choice` when
    it was decoded for meaning, else its words' Vosk confidences."""
    if choice is not None:
        if not choice.text:
            return Assessment(False, "empty")
        # A meaning the person has just turned down is never acted on again unasked.
        ok = choice.p_correct >= policy.least_meaning(choice.best.meaning) and not choice.best.features.get("rejected")
        return Assessment(ok, "ok" if ok else "low_meaning")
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
    """The final transcript (after any open-model fallback; for a choice, the chosen words)."""
    plan: str = "open"
    """The grammar plan it was first decoded with (yes_no, domain, demonstration, open)."""
    fell_back: bool = False
    """Whether "[unk]" made it decode (part of) the audio again with the open model."""
    start_sample: int = 0
    """Where the utterance starts in its stream (16 kHz samples)."""
    end_sample: int = 0
    """Where the detector heard it end (16 kHz samples)."""
    choice: Choice | None = None
    """The hypothesis chosen for its meaning (nlu.meaning), when decoded for meaning."""
    first: Choice | None = None
    """The first pass's choice, when a second (warped) pass was decoded too."""
    corrects: bool = False
    """Read as a correction of the request the agent just heard ("no, I said around the green
    block": nlu.correct), decoded again with the correction grammar."""
    displaced: str = ""
    """The reading this one was taken over, when the same audio also read as something else the
    dialogue expects (a correction heard over a demonstration move: the move's words). What the
    correction puts right is then asked about before it is acted on."""

    @property
    def text(self) -> str:
        """The words said, without "[unk]"."""
        if self.choice is not None:
            return self.choice.text
        return spoken_text(self.transcript.words, self.transcript.text)

    @property
    def confidence(self) -> float:
        """The calibrated meaning confidence of a choice, else the mean word confidence."""
        return self.choice.p_correct if self.choice is not None else self.transcript.confidence

    def to_input(self, confidence: float | None = None) -> DialogueInput:
        """The dialogue input of this utterance (modality speech)."""
        conf = self.confidence if confidence is None else confidence
        return DialogueInput(text=self.text, modality=Modality.SPEECH, confidence=round(float(conf), 4))

    def again(self, hypothesis) -> "Heard":
        """This utterance with another of its hypotheses chosen (a second guess after "no")."""
        from dataclasses import replace

        if self.choice is None:
            return self
        hyps = (hypothesis,) + tuple(h for h in self.choice.hypotheses if h is not hypothesis)
        return replace(self, choice=replace(self.choice, best=hypothesis, hypotheses=hyps))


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


def yes_or_no_please(text: str) -> str:
    """What the agent asks when the reply to "Did you say: X?" was neither a yes nor a no nor
    anything else it could read (noise, a filler): the same question, said to be answered yes or no."""
    return f"Did you say: {text}? Please just say yes or no."


def say_otherwise(text: str) -> str:
    """What the agent says when it would ask "Did you say: X?" about the same X again: a person
    asked the same question twice in a row says it in other words."""
    return f'Sorry, I keep hearing "{text}". Please say it again in other words.'


@dataclass
class ConfirmGate:
    """Confirmation before a doubtful transcript reaches the dialogue (one per conversation).

    After "Did you say: X?" a yes forwards X; a no offers the next most likely other meaning
    of the same utterance once ("Did you say: Y?"), when the decoder had one worth asking
    about (``second_guess``), else asks to say it again; anything else is a new utterance."""

    policy: ConfidencePolicy = field(default_factory=ConfidencePolicy)
    """Thresholds."""
    pending: Heard | None = None
    """The utterance awaiting the user's yes or no."""
    second_guess: float = 0.1
    """Least share (of the hypotheses' softmax) another meaning needs to be offered after a no."""
    _guesses: list = field(default_factory=list)
    _asked: list = field(default_factory=list)
    """The texts asked about ("Did you say: X?") since the last utterance that went through."""
    rejected: tuple = ()
    """Meanings (nlu.meaning.meaning) the person turned down since the last utterance that went
    through and was not a command: answered no to "Did you say: X?", or said "cancel" right after
    the agent acted on X. The decoder reads the next utterance with them (Context.rejected): the
    recognizer tends to hear a voice the same way twice ("around" heard "along" again)."""
    _last: Heard | None = None
    """The last utterance that went through (what a "cancel" turns down)."""
    _reasked: bool = False
    """Whether the open confirmation was asked again already ("Please just say yes or no")."""
    parse: Callable[[str, str], Any] | None = None
    """nlu.parse's parse(text, expects), for placing a correction in the request it corrects
    (nlu.correct.splice); None: a correction is heard as a plain no."""
    slot_q: Any = None
    """The open question about one misheard word (nlu.slot.SlotQuestion: "Did you say around,
    along or past?"), or None."""
    _slot_reasked: bool = False
    _slot_fill: tuple | None = None
    """(question, word): the request asked about ("Did you say: X?") is the frame of that
    question with that word in it; a no turns the word down and asks about the others."""
    hearings: list = field(default_factory=list)
    """How the request in doubt was heard (nlu.slot.Hearing: the readings of each hearing, those
    turned down marked), since the last request that went through."""
    settled: tuple = ()
    """The slots asked about and answered since the last request that went through."""
    n_slot_questions: int = 0
    """Questions about one word asked (for benchmarks)."""

    @property
    def corrects(self) -> bool:
        """Whether the open confirmation is about a request, which the reply may correct."""
        m = _meaning_of(self.pending) if self.pending is not None else None
        return self.parse is not None and self.pending is not None and (m is None or m[0] == "request")

    @property
    def took_request(self) -> bool:
        """Whether the last utterance that went through was a request (which the person may put
        right once the agent's reply shows how it was heard: "no, I said around the green block")."""
        m = _meaning_of(self._last) if self._last is not None else None
        return self.parse is not None and m is not None and m[0] == "request"

    @property
    def expects(self) -> str | None:
        """'yes_no' while a confirmation question is open, 'slot' while a question about one word is."""
        if self.pending is not None:
            return "yes_no"
        return "slot" if self.slot_q is not None else None

    @property
    def slot_words(self) -> tuple[str, ...]:
        """The words the open question about one word offers (the slot grammar's candidates)."""
        return tuple(self.slot_q.candidates) if self.slot_q is not None else ()

    def hear(self, heard: Heard) -> GateResult:
        """One utterance in; what to forward or say."""
        from nlu.answers import interpret_answer

        if self.slot_q is not None:
            q, self.slot_q = self.slot_q, None
            reasked, self._slot_reasked = self._slot_reasked, False
            result = self._hear_slot(q, heard, reasked)
            if result is not None:
                return result
        if self.pending is not None:
            pending, self.pending = self.pending, None
            reasked, self._reasked = self._reasked, False
            answer = interpret_answer(heard.text)
            if heard.corrects and self.parse is not None:
                fixed = self._corrected(pending, heard)
                if fixed is not None:
                    self._reject(pending)
                    self._turn_down(pending.text)
                    self._guesses = []
                    return self._hear_fixed(fixed, heard)
            if answer.kind == "yes":
                # The user confirmed the words: they are as certain as typed text now.
                self._asked = []
                self._settle()
                return self._forward(pending, confidence=1.0)
            if answer.kind == "no":
                self._reject(pending)
                slot = self._ask_slot(pending)
                if slot is not None:
                    return slot
                if self._guesses:
                    self.pending = pending.again(self._guesses.pop(0))
                    self._guesses = []
                    self._asked.append(self.pending.text)
                    return GateResult(say=did_you_say(self.pending.text), expects="yes_no")
                return GateResult(say=SAY_AGAIN)
            if not _says_something_else(heard):
                # Neither yes nor no nor anything else that could be acted on (nothing heard, a filler
                # such as "you know", "no clue" for a "no" in noise): asked once more as a plain yes or
                # no, then the person is asked to say it again. Never "Did you say: you know?".
                self._guesses = []
                if not reasked:
                    self._reasked, self.pending = True, pending
                    return GateResult(say=yes_or_no_please(pending.text), expects="yes_no")
                return GateResult(say=NOT_CAUGHT if not heard.text else SAY_AGAIN)
            # the user said something else (a request said again, a command), heard as a new utterance
            self._guesses = []
        if heard.corrects and self.took_request:
            # "no, I said around the green block" once the agent took the request (its reply showed how
            # it heard it): the dialogue puts the request right itself (the same splice, on the words it
            # was given); asked about as the request put right when heard unsurely
            fixed = self._corrected(self._last, heard)
            if fixed is not None:
                verdict = assess(heard.transcript, self.policy)
                if verdict.is_confident and not heard.displaced:
                    return GateResult(forward=heard.to_input(), assessment=verdict)
                if fixed in self._asked:
                    return GateResult(say=say_otherwise(fixed), assessment=verdict)
                self.pending = heard
                self._asked.append(fixed)
                self._guesses = []
                return GateResult(say=did_you_say(fixed), expects="yes_no", assessment=verdict)
        verdict = assess(heard.transcript, self.policy, heard.choice)
        if verdict.reason == "empty":
            return GateResult(say=NOT_CAUGHT, assessment=verdict)
        if not verdict.is_confident and _answer_to_nothing(heard):
            # a yes or no while no question is open: the dialogue says that nothing was asked, which
            # costs nothing when misheard; "Did you say: yes?" would ask about an answer to no question
            self._asked = []
            return self._forward(heard, assessment=verdict)
        if not verdict.is_confident:
            if heard.text in self._asked:
                # Asked already and not settled ("no", or heard the same again): asking the same
                # question again would go round in circles; the one word in doubt is asked about
                # alone when the hearings disagree on one, else the person is asked for other words.
                self._note(heard)
                slot = self._ask_slot(None)
                if slot is not None:
                    return slot
                return GateResult(say=say_otherwise(heard.text), assessment=verdict)
            self._note(heard)
            self.pending = heard
            self._asked.append(heard.text)
            self._guesses = self._worth_asking(heard)
            return GateResult(say=did_you_say(heard.text), expects="yes_no", assessment=verdict)
        self._asked = []
        return self._forward(heard, assessment=verdict)

    def _corrected(self, pending: Heard, correction: Heard) -> str | None:
        """The request `pending` as `correction` ("no, I said around the green block") puts it right
        (the correction's most likely hypothesis that fits in it), or None when none fits."""
        from nlu.correct import correction_fragment, splice

        words = [w for w in pending.transcript.words if w.word != UNK]
        said = [w.word for w in words]

        def sure(i: int) -> float:
            return words[i].conf if said == pending.text.split() and i < len(words) else 0.5

        from nlu.meaning import meaning

        turned_down = set(self.rejected) | {_meaning_of(pending)}
        texts = [a.text for a in correction.transcript.alternatives] or [correction.text]
        for text in dict.fromkeys(texts[:3]):
            fragment = correction_fragment(text)
            fixed = splice(pending.text, fragment, self.parse, sure) if fragment is not None else None
            # the same meaning again ("along" heard in the correction too) corrects nothing
            if fixed is not None and fixed != pending.text and meaning(self.parse(fixed, "utterance")) not in turned_down:
                return fixed
        return None

    def _hear_fixed(self, text: str, correction: Heard) -> GateResult:
        """A request put right by the person's correction: forwarded when the correction was heard
        surely, else asked about ("Did you say: <the request put right>?"); the agent says what it
        now takes the request to be either way."""
        fixed = Heard(transcript=Transcript(text=text, confidence=correction.confidence), plan=correction.plan,
                      start_sample=correction.start_sample, end_sample=correction.end_sample)
        if text in self._asked:
            return GateResult(say=say_otherwise(text))
        if correction.choice is not None and correction.choice.p_correct >= self.policy.min_meaning:
            self._asked = []
            self.rejected = ()
            self._last = None
            self._settle()
            return GateResult(forward=fixed.to_input(correction.confidence))
        self.pending = fixed
        self._asked.append(text)
        self._note(fixed)
        return GateResult(say=did_you_say(text), expects="yes_no")

    # --- one word asked about alone (nlu.slot) ---------------------------------------------------

    def _settle(self) -> None:
        """A request went through (or was confirmed): its hearings, the word offered and the slots
        asked about are done with."""
        self.hearings, self._slot_fill, self.settled = [], None, ()

    def _note(self, heard: Heard) -> None:
        """Keep how a request in doubt was heard: each reading of its n-best with its share (a
        reading with no choice, such as a request put right, with half a share)."""
        import math

        from nlu.slot import Hearing

        m = _meaning_of(heard)
        if m is not None and m[0] != "request":
            return
        if heard.choice is not None:
            hyps = heard.choice.hypotheses
            top = max(h.total for h in hyps)
            e = [math.exp(h.total - top) for h in hyps]
            new = [Hearing(spoken_text((), h.text), x / sum(e)) for h, x in zip(hyps, e) if x / sum(e) >= 0.01]
        else:
            new = [Hearing(heard.text, 0.5)]
        self.hearings = (self.hearings + new)[-40:]

    def _turn_down(self, said: str) -> None:
        """Mark the hearing `said` as turned down by the person (kept, with half a share, when it was
        not among the hearings)."""
        from dataclasses import replace as _replace

        from nlu.slot import Hearing

        self.hearings = [_replace(h, rejected=True) if h.text == said else h for h in self.hearings]
        if not any(h.text == said for h in self.hearings):
            self.hearings.append(Hearing(said, 0.5, rejected=True))

    def _ask_slot(self, turned_down: Heard | None) -> GateResult | None:
        """After a no (to "Did you say: X?" about a request, `turned_down`): the one word the
        hearings disagree on asked about alone ("Sorry, I keep mishearing one word: ... Did you
        say around, along or past?"), or, when one other word is left, "Did you say: X with that
        word?"; None when there is nothing to ask."""
        from nlu.slot import ask

        if self.parse is None:
            return None
        fill, self._slot_fill = self._slot_fill, None
        if turned_down is not None:
            self._turn_down(turned_down.text)
        if fill is not None and turned_down is not None and turned_down.text == fill[0].filled(fill[1]):
            q = fill[0].without(fill[1])  # the word just offered was not it: the others
        else:
            q = ask(self.hearings)
        if q is None:
            return None
        if len(q.candidates) == 1:
            text = q.filled(q.candidates[0])
            if text in self._asked:
                return None
            self._slot_fill = (q, q.candidates[0])
            self.pending = Heard(transcript=Transcript(text=text, confidence=0.5), plan="slot")
            self._asked.append(text)
            return GateResult(say=did_you_say(text), expects="yes_no")
        from nlu.slot import question_text

        self.slot_q = q
        self.n_slot_questions += 1
        return GateResult(say=question_text(q), expects="slot")

    def _hear_slot(self, q, heard: Heard, reasked: bool) -> GateResult | None:
        """The reply to a question about one word: the request with the word said, asked about
        ("Did you say: move the red block around the green block?"); none of those: the request
        again, please; nothing heard: the question once more. None: the reply says something else
        (a request said again, a command), heard as a new utterance."""
        from nlu.slot import question_text, read_answer

        if heard.plan != "slot":
            return None
        alts = [(a.text, a.posterior) for a in heard.transcript.alternatives] or [(heard.text, 1.0)]
        word, _share = read_answer(alts, q)
        if word == "none":
            return GateResult(say=SAY_AGAIN)
        if word is None:
            if not reasked:
                self.slot_q, self._slot_reasked = q, True
                return GateResult(say=question_text(q, again=True), expects="slot")
            return GateResult(say=NOT_CAUGHT)
        text = q.filled(word)
        from nlu.slot import Hearing, ask

        # another word of the request the recognizer is known to mishear, or heard otherwise: asked too
        self.settled = tuple(dict.fromkeys(self.settled + (q.slot,)))
        nxt = ask([Hearing(text, 1.0)] + [h for h in self.hearings if h.rejected], skip=self.settled)
        if nxt is not None and len(nxt.candidates) >= 2 and nxt.frame == text:
            self.slot_q = nxt
            self.n_slot_questions += 1
            return GateResult(say=question_text(nxt), expects="slot")
        self._slot_fill = (q, word)
        self.pending = Heard(transcript=Transcript(text=text, confidence=_share), plan="slot")
        self._asked.append(text)
        return GateResult(say=did_you_say(text), expects="yes_no")

    def _forward(self, heard: Heard, confidence: float | None = None,
                 assessment: Assessment | None = None) -> GateResult:
        kind = _meaning_of(heard)
        if kind is not None and kind[:2] == ("command", "cancel"):
            if self._last is not None:
                self._reject(self._last)
            self._last = None
        elif kind is not None and kind[0] != "command":
            self.rejected, self._last = (), heard
            self._settle()
        return GateResult(forward=heard.to_input(confidence), assessment=assessment)

    def _reject(self, heard: Heard) -> None:
        m = _meaning_of(heard)
        if m is not None and m[0] not in ("command", "unknown") and m not in self.rejected:
            self.rejected = (self.rejected + (m,))[-3:]

    def _worth_asking(self, heard: Heard) -> list:
        import math

        if heard.choice is None:
            return []
        hyps = heard.choice.hypotheses
        top = max(h.total for h in hyps)
        norm = sum(math.exp(h.total - top) for h in hyps)
        return [h for h in heard.choice.others() if math.exp(h.total - top) / norm >= self.second_guess
                and " ".join(w for w in h.text.split() if w != UNK) and h.meaning not in self.rejected][:1]


CORRECTION_CUES = (("i", "said"), ("i", "meant"), ("i", "mean"))
"""Words of a correction that no demonstration move has."""


def _cued(text: str) -> bool:
    """Whether `text` holds a correction's cue (CORRECTION_CUES)."""
    words = text.split()
    return any(tuple(words[i:i + len(c)]) == c for c in CORRECTION_CUES for i in range(len(words)))


def _says_something_else(heard: Heard) -> bool:
    """Whether a reply to "Did you say ...?" that is neither yes nor no says something the dialogue
    can take as a new utterance: a request, a move or a which-part answer said again, a command.
    Without a choice by meaning (word-confidence policy) any words do."""
    if not heard.text.strip():
        return False
    m = _meaning_of(heard)
    if m is None:
        return True
    return m[0] in ("request", "move", "parts", "command")


def _answer_to_nothing(heard: Heard) -> bool:
    """Whether an utterance heard with the request grammar (no question open: Grammars.domain, which
    holds the plain answers, nlu.grammar.idle_answers) means a plain yes or no."""
    m = _meaning_of(heard)
    return heard.plan == "domain" and m is not None and m[0] == "answer" and m[1] in ("yes", "no")


def _meaning_of(heard: Heard) -> tuple | None:
    """The chosen meaning of an utterance decoded for meaning, else None."""
    return heard.choice.best.meaning if heard.choice is not None else None


# --- the streaming front end --------------------------------------------------------------------

FALLBACK_MARGIN_S = 0.15
"""Audio decoded on each side of an "[unk]" span by the open model."""

WHOLE_FALLBACK = 0.7
"""When "[unk]" spans cover more than this share of the utterance, the open model decodes all of it."""

SECOND_PASS_BELOW = 0.7
"""A first choice less sure than this (p_correct) is decoded a second time from the audio slowed
and lowered by WARP, and the choice made over both n-best lists. On the tuning part: meaning
accuracy 69.4% with one pass, 73.9% with a second pass below 0.7 (28% of the utterances decoded
twice), 75.4% with two passes always."""

WARP = 1.25
"""Resampling factor of the second pass: the same audio played 25% slower and lower (a longer
vocal tract, slower speech), as if another speaker said it. Measured on the tuning requests of
the test audio (108 utterances, 9 voice families): the first pass alone chose the right meaning
for 60, with a second pass at 1.12 for 60, at 0.92 for 58, at 1.25 for 66, with both 1.12 and
1.25 for 66 (30 alternatives instead of 10: 58)."""


def warp(pcm: bytes, factor: float = WARP) -> bytes:
    """16 kHz s16le PCM resampled by `factor` and read again at 16 kHz (slower and lower when > 1)."""
    from nlu.audio import from_s16le, resample, to_s16le

    return to_s16le(resample(from_s16le(pcm), SAMPLE_RATE, int(round(SAMPLE_RATE * factor))))


class SpeechDecoder:
    """How the agent decodes one utterance: the plan's grammar with Vosk's n-best, "[unk]"
    spans decoded again by the open model (only those stretches of audio, so the fallback
    costs little), then the hypothesis that makes sense in the dialogue's context
    (nlu.meaning.MeaningChooser). Without a chooser: Vosk's single best string with its word
    confidences, and the whole utterance decoded again on "[unk]" (the older behaviour)."""

    def __init__(self, recognizer: Any, chooser: MeaningChooser | None = None, *, alternatives: int = NBEST,
                 second_pass: float = SECOND_PASS_BELOW) -> None:
        self.recognizer = recognizer
        self.chooser = chooser
        self.second_pass = second_pass
        """p_correct below which a second, warped pass is decoded (0: never)."""
        self.n_second = 0
        """Utterances decoded a second time."""
        self.alternatives = alternatives if chooser is not None else 0
        """n-best size asked of Vosk (0 without a chooser)."""
        self.n_fallbacks = 0
        """Open-model decodes (of a stretch or of a whole utterance)."""
        self.fallback_s = 0.0
        """Seconds of audio the open model decoded, in all."""

    def start(self, plan: Plan) -> None:
        self.recognizer.start(plan.grammar, alternatives=self.alternatives) if self.alternatives else \
            self.recognizer.start(plan.grammar)

    def transcribe(self, pcm: bytes, plan: Plan) -> Transcript:
        if self.alternatives:
            return self.recognizer.transcribe(pcm, plan.grammar, alternatives=self.alternatives)
        return self.recognizer.transcribe(pcm, plan.grammar)

    def decode(self, pcm: bytes, plan: Plan = OPEN, context: Context | None = None) -> Heard:
        """One whole utterance (16 kHz s16le); quiet speech is raised first (nlu.audio.quiet_gain)."""
        from nlu.audio import apply_gain, quiet_gain

        if self.chooser is not None:
            pcm = apply_gain(pcm, quiet_gain(pcm))
        return self.complete(self.transcribe(pcm, plan), pcm, plan, context)

    def complete(self, t: Transcript, pcm: bytes, plan: Plan, context: Context | None = None) -> Heard:
        """The transcript of an utterance (decoded or streamed with `plan`) -> what was heard."""
        if self.chooser is None or not t.alternatives:
            t = repair(t, plan)
            fell_back = False
            if plan.fallback_open and has_unk(t.text):
                t, fell_back = self.recognizer.transcribe(pcm, None), True
                self._count(len(pcm) / 2 / SAMPLE_RATE)
            return Heard(transcript=t, plan=plan.name, fell_back=fell_back, end_sample=len(pcm) // 2)
        alts, fell_back = self._fill_unk(t.alternatives, pcm) if plan.fallback_open else (t.alternatives, False)
        alts = repair_alternatives(alts, plan)
        ctx = context or Context(expects=_expects_of_plan(plan))
        parsed_of: dict = {}  # the texts of both passes parsed once
        choice = first = self.chooser.choose(Transcript(text=alts[0].text, words=alts[0].words, alternatives=alts), ctx,
                                             parsed_of=parsed_of)
        if choice is not None and choice.p_correct < self.second_pass and plan.grammar is not None:
            slow = warp(pcm)
            t2 = self.recognizer.transcribe(slow, plan.grammar, alternatives=self.alternatives)
            self.n_second += 1
            if t2.alternatives:  # its "[unk]"s stay (the first pass decoded those stretches already)
                merged = merge_passes(alts, repair_alternatives(t2.alternatives, plan), 1.0 / WARP)
                again = self.chooser.hypotheses(merged, ctx, parsed_of)
                if again:
                    choice = self.chooser.summarise(again, second_pass=True)
        if choice is None:
            return Heard(transcript=Transcript(text="", grammar=t.grammar), plan=plan.name, fell_back=fell_back,
                         end_sample=len(pcm) // 2)
        words = choice.best.alternative.words if choice.best.alternative is not None else ()
        chosen = Transcript(text=choice.best.text, words=words,
                            confidence=sum(w.conf for w in words) / len(words) if words else 0.0,
                            grammar=t.grammar, alternatives=alts)
        return Heard(transcript=chosen, plan=plan.name, fell_back=fell_back, end_sample=len(pcm) // 2, choice=choice,
                     first=first if first is not choice else None)

    def _count(self, seconds: float) -> None:
        self.n_fallbacks += 1
        self.fallback_s += seconds

    def _fill_unk(self, alts: tuple[Alternative, ...], pcm: bytes) -> tuple[tuple[Alternative, ...], bool]:
        """The alternatives with each "[unk]" replaced by what the open model hears in its stretch."""
        dur = len(pcm) / 2 / SAMPLE_RATE
        spans = sorted((max(0.0, w.start - FALLBACK_MARGIN_S), min(dur, w.end + FALLBACK_MARGIN_S))
                       for i, a in enumerate(alts) if i == 0 or a.posterior >= 0.05
                       for w in a.words if w.word == UNK)
        if not spans:
            return alts, False
        merged: list[list[float]] = []
        for a, b in spans:
            if merged and a <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        if sum(b - a for a, b in merged) > WHOLE_FALLBACK * dur:
            whole = self.recognizer.transcribe(pcm, None)
            self._count(dur)
            extra = Alternative(text=whole.text, score=alts[0].score, posterior=0.0, words=whole.words)
            return (extra,) + tuple(a for a in alts if UNK not in a.text.split()) if whole.text else alts, True
        heard_words: list[Word] = []
        for a, b in merged[:3]:
            i0, i1 = int(a * SAMPLE_RATE) * 2, int(b * SAMPLE_RATE) * 2
            seg = self.recognizer.transcribe(pcm[i0:i1], None)
            self._count(b - a)
            heard_words += [Word(w.word, w.conf, w.start + a, w.end + a) for w in seg.words]
        out = []
        for alt in alts:
            words: list[Word] = []
            for w in alt.words:
                if w.word != UNK:
                    words.append(w)
                    continue
                words += [x for x in heard_words if w.start - 0.05 <= (x.start + x.end) / 2 <= w.end + 0.05]
            out.append((alt.score, words))
        return with_nbest(out), True


def merge_passes(first: tuple[Alternative, ...], second: tuple[Alternative, ...], time_scale: float):
    """Candidates (text, score, alternative) over two n-best lists of one utterance: each text's
    score is the log of its summed posteriors in the two lists (a text both passes found gains up
    to log 2); words and times from the first pass where it has the text, else the second's, its
    times scaled back to the original audio."""
    import math

    share: dict[str, float] = {}
    alt_of: dict[str, Alternative] = {}
    for alts, scale in ((first, 1.0), (second, time_scale)):
        for a in alts:
            share[a.text] = share.get(a.text, 0.0) + a.posterior
            if a.text not in alt_of:
                words = a.words if scale == 1.0 else tuple(
                    Word(w.word, w.conf, w.start * scale, w.end * scale) for w in a.words)
                alt_of[a.text] = Alternative(a.text, a.score, a.posterior, words)
    return [(text, math.log(max(p, 1e-9)), alt_of[text]) for text, p in share.items()]


def _expects_of_plan(plan: Plan) -> str:
    return {"yes_no": "yes_no", "demonstration": "demonstration", "which": "which"}.get(plan.name, "utterance")


def decode(recognizer: Any, pcm: bytes, plan: Plan = OPEN, *, chooser: MeaningChooser | None = None,
           context: Context | None = None) -> Heard:
    """One whole utterance (16 kHz s16le) with a plan: the grammar, then the open model on "[unk]"
    (for meaning, with a chooser: see SpeechDecoder)."""
    return SpeechDecoder(recognizer, chooser).decode(pcm, plan, context)


class Listener:
    """One audio stream: ``push`` chunks, get ``Partial`` and ``Heard`` events.

    Drives a shared ``nlu.asr.Recognizer`` (one open utterance at a time; a stream that starts
    speaking while another stream's utterance is open is decoded whole when it ends).
    Not thread-safe: one thread feeds one Listener.
    """

    def __init__(self, recognizer: Any, grammars: Grammars | None = None, *, vad: VadConfig = VadConfig(),
                 preroll_ms: int = 500, max_utterance_s: float = 30.0, chooser: MeaningChooser | None = None,
                 context: Callable[[str], Context] | None = None) -> None:
        self.recognizer = recognizer
        """The nlu.asr.Recognizer (or anything with transcribe/start/feed/finish)."""
        self.decoder = SpeechDecoder(recognizer, chooser)
        """Grammar, n-best, "[unk]" fallback and the choice by meaning."""
        self.context = context
        """expects -> the dialogue's Context (scene colours, known words) for the choice; None: expects only."""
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
        self.parts: tuple[str, ...] = ()
        """With expects 'which': the parts the agent listed ("Which part is wrong? 1: ...")."""
        self.also: str | None = None
        """What the dialogue expects behind the adapter's own confirmation (see expect)."""
        self._utt_also: str | None = None
        self.corrects = False
        """Whether the request the agent heard last may be corrected now ("no, I said ..."): set by
        the adapter while its "Did you say ...?" about a request is open (see expect)."""
        self._utt_corrects = False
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
        self._utt_context: Context | None = None

    @property
    def in_utterance(self) -> bool:
        """Whether an utterance is open."""
        return self._utt is not None

    def expect(self, expects: str, parts: Sequence[str] = (), also: str | None = None,
               corrects: bool = False) -> None:
        """Set what the dialogue expects (takes effect at the next utterance); with 'which', the
        parts of the question ("Which part is wrong? 1: ..."). `also`: what the dialogue itself
        expects while the adapter waits for the yes or no to its own "Did you say ...?": a reply
        that is no yes or no is read again as that (a request said again is a request, not a
        garbled answer); `parts` are then the dialogue's parts. `corrects`: a reply may correct the
        request just heard ("no, I said around the green block"): a no that says more, or a reply
        read as nothing else, is decoded again with the correction grammar (Heard.corrects)."""
        self.corrects = bool(corrects)
        self.expects = str(getattr(expects, "value", expects))
        self.also = None if also is None else str(getattr(also, "value", also))
        if self.also == self.expects:
            self.also = None
        self.parts = tuple(parts) if {"which", "slot"} & {self.expects, self.also} else ()

    def plan(self, context: Context | None = None) -> Plan:
        """The plan the next utterance gets (the request grammar names the blocks of `context`'s scene)."""
        if self.grammars is None:
            return OPEN
        return self.grammars.for_expects(self.expects, self.parts, context.colours if context is not None else ())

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
            context = self._context()
            plan = self.plan(context)
            if plan.name == "slot":
                heard = self._slot_answer(None, pcm, plan, self.also)
            else:
                heard = self.decoder.decode(pcm, plan, context)
            if plan.name == "slot":
                pass
            elif self.also is not None:
                heard = self._read_also(heard, pcm, self.also, self.corrects)
            elif self.corrects:
                heard = self._maybe_correction(heard, pcm)
            return [heard] if heard.text else []
        return []

    def cancel(self) -> None:
        """Drop the open utterance (its audio is discarded)."""
        if self._utt is not None and self._streaming:
            self.recognizer.cancel()
        self._utt, self._streaming = None, False

    def _begin(self, sample: int) -> None:
        start = max(sample - self.preroll, self._ring_start)
        audio = bytes(self._ring[2 * (start - self._ring_start):])
        self._utt_context = self._context()
        self._utt, self._utt_start, self._plan = bytearray(), start, self.plan(self._utt_context)
        self._utt_also, self._utt_corrects = self.also, self.corrects
        try:
            self.decoder.start(self._plan)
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
        context, self._utt_context = self._utt_context, None
        from nlu.audio import quiet_gain

        if streaming and self.decoder.chooser is not None and quiet_gain(pcm) > 1.0:
            self.recognizer.finish()  # quiet speech: decoded again, raised, once its loudest sample is known
            streaming = False
        also, self._utt_also = self._utt_also, None
        corrects, self._utt_corrects = self._utt_corrects, False
        if plan.name == "slot":
            heard = self._slot_answer(self.recognizer.finish() if streaming else None, pcm, plan, also)
        elif not streaming:
            heard = self.decoder.decode(pcm, plan, context)
        else:
            heard = self.decoder.complete(self.recognizer.finish(), pcm, plan, context)
        if plan.name == "slot":
            pass
        elif also is not None:
            heard = self._read_also(heard, pcm, also, corrects)
        elif corrects:
            heard = self._maybe_correction(heard, pcm)
        return Heard(transcript=heard.transcript, plan=heard.plan, fell_back=heard.fell_back,
                     start_sample=start, end_sample=sample, choice=heard.choice, first=heard.first,
                     corrects=heard.corrects, displaced=heard.displaced)

    def _read_also(self, heard: Heard, pcm: bytes, also: str, corrects: bool = False) -> Heard:
        """A reply to the adapter's "Did you say ...?" that is no yes or no, read again the way the
        dialogue itself expects (a request, a move, a which-part answer said again). The new reading
        is taken when it is of the kind expected and understood; else the reply stays as heard.
        With `corrects` (the question was about a request), a no that says more than no ("no, I
        said around the green block") or a reply read as neither is decoded again with the
        correction grammar, and taken (Heard.corrects) when it reads as a correction."""
        from nlu.answers import interpret_answer

        if self.grammars is None or self.decoder.chooser is None or heard.choice is None:
            return heard
        m = _meaning_of(heard)
        answer = interpret_answer(heard.text)
        if m is not None and m[0] == "command":
            return heard
        if answer.kind in ("yes", "no"):
            if corrects and answer.kind == "no":
                return self._read_correction(pcm) or heard
            return heard
        fixed = self._read_correction(pcm) if corrects else None
        if fixed is not None:
            return fixed
        context = self._context(also)
        other = self.decoder.decode(pcm, self.grammars.for_expects(also, self.parts, context.colours if context else ()),
                                    context)
        if other.choice is not None:
            f = other.choice.best.features
            kind = other.choice.best.meaning[0]
            if kind in ("request", "move", "parts") and not f.get("off_kind") and not f.get("not_understood"):
                return other
        return heard

    def _slot_answer(self, t: Transcript | None, pcm: bytes, plan: Plan, also: str | None) -> Heard:
        """The reply to "Did you say around, along or past?" decoded with the grammar of those words
        (`t`: the streamed transcript, None: decoded here), Vosk's posteriors of each text said summed
        (its alternatives, most likely first; a second pass on the audio slowed by WARP was measured on
        the tuning voices' one-word answers, 162 with 2-4 words offered: 82.7% right against 84.0%
        without, so there is none). A reply that holds neither a word offered nor a "none of those", or more than
        a word ("[unk] along"), is read again as the dialogue expects behind the question (`also`): taken
        when that reads as a command, or as a request of three words or more that was understood (the
        request said again); an answer heard only as "[unk]" is decoded once more without "[unk]"."""
        from nlu.audio import apply_gain, quiet_gain

        pcm = apply_gain(pcm, quiet_gain(pcm))
        if t is None or not t.alternatives:
            t = self.recognizer.transcribe(pcm, plan.grammar, alternatives=NBEST)
        share: dict[str, float] = {}
        alt_of: dict[str, Alternative] = {}
        for a in t.alternatives or (Alternative(t.text, 0.0, 1.0, t.words),):
            text = spoken_text((), a.text)
            if text:
                share[text] = share.get(text, 0.0) + a.posterior
                alt_of.setdefault(text, a)
        alts = tuple(Alternative(x, alt_of[x].score, p, alt_of[x].words)
                     for x, p in sorted(share.items(), key=lambda kv: -kv[1]))
        said = {w.removeprefix("i said ") for w in plan.grammar or () if w != UNK}
        top = t.alternatives[0].text.split() if t.alternatives else t.text.split()
        more = UNK in top and any(w != UNK for w in top)  # "[unk] along": more was said than a word
        if also is not None and self.grammars and (more or not any(a.text.removeprefix("i said ") in said
                                                                   for a in alts)):
            context = self._context(also)
            other = self.decoder.decode(pcm, self.grammars.for_expects(also, (), context.colours if context else ()),
                                        context)
            best = other.choice.best if other.choice is not None else None
            if best is not None and not best.features.get("not_understood") and (
                    best.meaning[0] == "command" or best.meaning[0] == "request" and len(other.text.split()) >= 3):
                return other
        if not any(a.text.removeprefix("i said ") in said for a in alts):
            # nothing but "[unk]" (a short word in noise, over the phone): the words offered without
            # "[unk]", so that the closest is heard; the gate asks about the request put right anyway
            forced = self.recognizer.transcribe(pcm, tuple(w for w in plan.grammar or () if w != UNK),
                                                alternatives=NBEST)
            alts = tuple(a for a in forced.alternatives if spoken_text((), a.text))
        best = alts[0] if alts else None
        return Heard(transcript=Transcript(text=best.text if best else "", words=best.words if best else (),
                                           confidence=best.posterior if best else 0.0, grammar=t.grammar,
                                           alternatives=alts), plan="slot", end_sample=len(pcm) // 2)

    def _maybe_correction(self, heard: Heard, pcm: bytes) -> Heard:
        """After the agent took a request (`corrects` with no confirmation open), an utterance that
        is no move, answer or command it understood is decoded again with the correction grammar:
        "no, I said around the green block" said to "Can you show me what along means?". One read
        as a move is decoded so too, and the correction taken instead (Heard.displaced: asked about
        before it is acted on) when it says "I said" or "I meant", words no move has, and the
        recognizer scores it above every hypothesis of the move's grammar: "no, I said around the
        green block" heard "the south of the green block" (a move the demonstration grammar makes
        of it) while the correction grammar hears it whole (scored 110.9 against 106.7). Measured on
        the corpus's moves decoded with both grammars: the correction grammar's best says "I said"
        or "I meant" for 1 of the 144 tuning moves and 2 of the 243 held-out ones, and scores above
        the move's best for that tuning one ("put the red block behind the orange block" heard "i
        meant behind the orange block") and neither held-out one."""
        if self.grammars is None or self.decoder.chooser is None:
            return heard
        if heard.choice is not None:
            best = heard.choice.best
            if best.meaning[0] in ("move", "command", "parts") and not best.features.get("not_understood") \
                    and not best.features.get("off_kind"):
                if best.meaning[0] != "move" or not heard.transcript.alternatives:
                    return heard
                from nlu.audio import apply_gain, quiet_gain

                fixed = self._read_correction(apply_gain(pcm, quiet_gain(pcm)))
                if fixed is None or not _cued(fixed.transcript.alternatives[0].text):
                    return heard
                if fixed.transcript.alternatives[0].score <= max(a.score for a in heard.transcript.alternatives):
                    return heard
                from dataclasses import replace

                return replace(fixed, displaced=heard.text)
        return self._read_correction(pcm) or heard

    def _read_correction(self, pcm: bytes) -> Heard | None:
        """The utterance decoded with the correction grammar, when one of Vosk's hypotheses reads as
        a correction: its transcript holds those hypotheses, most likely first (the adapter's gate
        places each in the request it corrects, nlu.correct.splice, and takes the first that fits)."""
        from nlu.correct import correction_fragment

        context = self._context("utterance")
        plan = self.grammars.correction(context.colours if context else ())
        t = self.recognizer.transcribe(pcm, plan.grammar, alternatives=NBEST)
        alts = tuple(a for a in repair_alternatives(t.alternatives, plan)
                     if not has_unk(a.text) and correction_fragment(a.text) is not None)
        if not alts or correction_fragment(t.alternatives[0].text if t.alternatives else t.text) is None:
            return None
        best = alts[0]
        return Heard(transcript=Transcript(text=best.text, words=best.words, confidence=best.posterior,
                                           grammar=t.grammar, alternatives=alts),
                     plan=plan.name, end_sample=len(pcm) // 2, corrects=True)

    def _context(self, expects: str | None = None) -> Context | None:
        expects = expects or self.expects
        ctx = self.context(expects) if self.context is not None else Context(expects=expects)
        if ctx is not None and self.parts and not ctx.parts:
            from dataclasses import replace

            ctx = replace(ctx, parts=self.parts)
        return ctx
