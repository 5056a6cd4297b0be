"""Which Vosk grammar to decode an utterance with, chosen by what the dialogue expects (DESIGN.md section 6).

Policy (measured with bench/asr.py, docs/speech.md):

- ``yes_no`` (the agent verifies a pattern, or asks "Did you say ...?"): ``YES_NO_GRAMMAR``
  plus the command words people say there ("that's enough", "cancel", "show it again").
- ``utterance``, ``demonstration``, ``none`` (a request or a typed move may come): a *domain
  grammar*, every single word of ``nlu.lexicon.all_words()`` plus the words of learned
  concept names, plus ``"[unk]"``. Single words, so any sequence of them is allowed.
  With it the request WER drops from 30% (open model) to about 9%, at a tenth of the cost.
- Whenever the result holds ``"[unk]"`` (a word outside the grammar: maybe a new word), the
  same audio is decoded again with the open model (``Plan.fallback_open``).

Every word is checked against the model's vocabulary (``Recognizer.missing_words``) before a
grammar is built: the missing ones are left out (and logged), since Vosk would silently drop
them. ``Grammars.learn(names)`` rebuilds the domain grammar when the agent learns a word.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

from nlu.asr import UNK, YES_NO_GRAMMAR
from nlu.lexicon import all_words

_LOGGER = logging.getLogger(__name__)

EXPECTS = ("utterance", "yes_no", "demonstration", "none")
"""What a dialogue turn may expect (agent.bus.messages.Expects values)."""

YES_NO_EXTRA: tuple[str, ...] = (
    "no more questions", "cancel", "never mind", "show it again", "again", "repeat that",
    "i think so", "of course", "not at all", "definitely", "absolutely", "yes it does", "no it doesn't",
)
"""Phrases beyond YES_NO_GRAMMAR that an answer or an aside while verifying may be."""

_WORD = re.compile(r"[a-z0-9']+")


class GrammarPolicyError(ValueError):
    """An `expects` value the policy does not know."""


@dataclass(frozen=True, slots=True)
class Plan:
    """How to decode one utterance."""

    grammar: tuple[str, ...] | None
    """Phrases for the recognizer (None: the open model)."""
    fallback_open: bool
    """Decode the same audio again with the open model when the result holds "[unk]"."""
    name: str
    """A label for logs and benchmarks: 'yes_no', 'domain' or 'open'."""


OPEN = Plan(grammar=None, fallback_open=False, name="open")
"""The open model, no fallback."""


def concept_words(names: Iterable[str]) -> tuple[str, ...]:
    """The words of concept names ('slide around clockwise', 'away_from' -> slide, around, clockwise, away, from)."""
    out: dict[str, None] = {}
    for name in names:
        for w in _WORD.findall(str(name).lower().replace("_", " ").replace("-", " ")):
            out.setdefault(w, None)
    return tuple(out)


def domain_words(extra: Iterable[str] = ()) -> tuple[str, ...]:
    """The lexicon's words plus `extra`, sorted, without "[unk]"."""
    return tuple(sorted(set(all_words()) | {w for w in extra if _WORD.fullmatch(w)}))


def yes_no_phrases() -> tuple[str, ...]:
    """YES_NO_GRAMMAR and YES_NO_EXTRA, "[unk]" last."""
    phrases = [p for p in YES_NO_GRAMMAR if p != UNK] + [p for p in YES_NO_EXTRA if p not in YES_NO_GRAMMAR]
    return tuple(dict.fromkeys(phrases)) + (UNK,)


HOMOPHONES: dict[str, str] = {"know": "no"}
"""Words of the yes/no grammar that sound like an answer word. Vosk splits its posterior
between "no" and the "know" of "i don't know" (each gets 0.5 on a clean "no"), so in the
yes/no plan a "know" that does not follow "don't"/"not" is read as "no", and a word of
such a pair gets the pair's confidence (twice its own, at most 1)."""


def repair(transcript, plan: Plan):
    """A yes/no transcript with HOMOPHONES resolved (see there); other plans unchanged."""
    from nlu.asr import Transcript, Word

    if plan.name != "yes_no" or not transcript.words:
        return transcript
    pair = set(HOMOPHONES) | set(HOMOPHONES.values())
    words = []
    for i, w in enumerate(transcript.words):
        prev = transcript.words[i - 1].word if i else ""
        word = HOMOPHONES.get(w.word, w.word) if prev not in ("don't", "not", "do") else w.word
        conf = min(1.0, 2.0 * w.conf) if w.word in pair else w.conf
        words.append(Word(word=word, conf=conf, start=w.start, end=w.end))
    return Transcript(text=" ".join(w.word for w in words), words=tuple(words),
                      confidence=sum(w.conf for w in words) / len(words), grammar=transcript.grammar)


def has_unk(text: str) -> bool:
    """Whether a recognized text holds Vosk's out-of-grammar token."""
    return UNK in text.split()


class Grammars:
    """The grammar plans of one recognizer, with words checked against its vocabulary.

    ``missing_words`` is the recognizer's vocabulary check (``Recognizer.missing_words``);
    it is called once per new set of words (the recognizer caches the answers).
    """

    def __init__(self, missing_words: Callable[[Sequence[str]], list[str]]) -> None:
        self.missing_words = missing_words
        """Vocabulary check: words -> those the model lacks."""
        self.learned: tuple[str, ...] = ()
        """Words of learned concept names included in the domain grammar."""
        self.dropped: tuple[str, ...] = ()
        """Words left out of the grammars because the model's vocabulary lacks them."""
        self._domain: Plan | None = None
        self._yes_no: Plan | None = None

    def _checked(self, phrases: Sequence[str]) -> tuple[str, ...]:
        words = sorted({w for p in phrases for w in p.split() if w != UNK})
        missing = set(self.missing_words(words))
        if missing:
            self.dropped = tuple(sorted(set(self.dropped) | missing))
            _LOGGER.info("grammar: %d word(s) not in the model's vocabulary left out: %s",
                         len(missing), ", ".join(sorted(missing)))
        return tuple(p for p in phrases if p == UNK or not (set(p.split()) & missing))

    def domain(self) -> Plan:
        """The domain word grammar (lexicon + learned words + "[unk]"), open-model fallback."""
        if self._domain is None:
            words = self._checked(domain_words(self.learned))
            self._domain = Plan(grammar=words + (UNK,), fallback_open=True, name="domain")
        return self._domain

    def yes_no(self) -> Plan:
        """The yes/no grammar (answers and asides), open-model fallback on "[unk]"."""
        if self._yes_no is None:
            self._yes_no = Plan(grammar=self._checked(yes_no_phrases()), fallback_open=True, name="yes_no")
        return self._yes_no

    def for_expects(self, expects: str) -> Plan:
        """The plan for what the dialogue's last turn expects (utterance, yes_no, demonstration, none)."""
        value = getattr(expects, "value", expects)
        if value == "yes_no":
            return self.yes_no()
        if value in EXPECTS:
            return self.domain()
        raise GrammarPolicyError(f"expects must be one of {', '.join(EXPECTS)}, got {expects!r}")

    def learn(self, names: Iterable[str]) -> bool:
        """Add the words of concept names; True (and the domain grammar is rebuilt) when one is new."""
        new = [w for w in concept_words(names) if w not in self.learned and w not in all_words()]
        if not new:
            return False
        self.learned = tuple(sorted(set(self.learned) | set(new)))
        self._domain = None
        _LOGGER.info("grammar: learned word(s) %s", ", ".join(new))
        return True
