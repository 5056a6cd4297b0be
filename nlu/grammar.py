"""Which Vosk grammar to decode an utterance with, chosen by what the dialogue expects (DESIGN.md section 6).

Policy (measured with bench/asr.py, docs/speech.md):

- ``yes_no`` (the agent verifies a pattern, or asks "Did you say ...?"): ``YES_NO_GRAMMAR``
  plus the command words people say there ("that's enough", "cancel", "show it again").
- ``utterance``, ``demonstration``, ``none`` (a request or a typed move may come): a *domain
  grammar*: every single word of ``nlu.lexicon.all_words()`` plus the words of learned
  concept names, every phrase of the lexicon (``all_phrases``: "away from", "that is
  enough questions"), the *request sentences* that ``request_sentences`` generates from the
  lexicon's tables (verb, object, path, landmark, manner; goals; politeness), plus
  ``"[unk]"``. Vosk turns a phrase list into a bigram language model (Kaldi's
  LanguageModelEstimator, counts of each phrase's bigrams, backing off to single words), so
  the single words keep every sequence possible while the phrases and sentences make the
  domain's word orders likely. Words the lexicon also writes apart ("clock wise", "north
  east", "on to") are given in their one-word spelling only, as a recogniser writes them.
  Measured with bench/asr.py (docs/speech.md): request WER
  33% with the open model, 31% with single words only, about 3% with the sentences.
- Whenever the result holds ``"[unk]"`` (a word outside the grammar: maybe a new word), the
  same audio is decoded again with the open model (``Plan.fallback_open``).

Every word is checked against the model's vocabulary (``Recognizer.missing_words``) before a
grammar is built: the missing ones are left out (and logged), since Vosk would silently drop
them. ``Grammars.learn(names)`` rebuilds the domain grammar when the agent learns a word.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from nlu.asr import UNK, YES_NO_GRAMMAR
from nlu import lexicon
from nlu.lexicon import all_phrases, all_words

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


UNKNOWN_SENTENCES = 10
"""Sentences of each request shape with "[unk]" in a new word's slot (``request_sentences``)."""


def _cycle(items: Sequence[str]):
    while True:
        yield from items


def request_sentences(paths: Iterable[str] = (), unknown: int = UNKNOWN_SENTENCES) -> tuple[str, ...]:
    """Sentences of the request shapes the parser reads, built from the lexicon's tables.

    Each table's phrases appear in the slots of a few sentence shapes, the other slots
    filled by cycling through the other tables (deterministic, no randomness), so every word
    order of the domain is counted a few times without the cross product:

    - ``VERB the COLOUR NOUN PATH the COLOUR NOUN`` for every path phrase (and `paths`, the
      learned words that name a path) with every noun of a block, verbs cycling over the
      motion verbs' lemmas (the imperative people use); each other verb form once;
    - ``VERB it PATH the COLOUR one``, ``... MANNER`` for every manner, ``FILLER VERB ...``
      for every filler that opens a request, ``VERB the COLOUR NOUN DIRECTION``;
    - goals: ``GOAL-VERB the blocks``, ``build a SHAPE of blocks``, ``make a SHAPE``;
    - `unknown` sentences of each shape with ``[unk]`` where a new word comes (the verb, the
      path, a manner after the object), so an unknown word is heard as ``[unk]`` (and the
      open model decodes the utterance again) more often than as a lexicon word.
    """
    colours = [p for e in lexicon.COLOURS for p in e.phrases]
    nouns = [p for e in lexicon.NOUNS for p in e.phrases if p not in lexicon.PLURAL_NOUNS]
    motion = [v for v in lexicon.VERBS if v.goal is None and v.concept is None]
    lemmas = _cycle([v.lemma for v in motion])
    pairs = _cycle([(a, b) for a in colours for b in colours if a != b])
    path_phrases = [p for e in lexicon.PATHS for p in e.phrases] + [w for w in paths if _WORD.fullmatch(w)]
    out: list[str] = []

    def move(verb: str, path: str, noun: str = "block") -> str:
        a, b = next(pairs)
        return f"{verb} the {a} block {path} the {b} {noun}"

    for path in path_phrases:
        for noun in nouns:
            out.append(move(next(lemmas), path, noun))
    paths_cycle = _cycle(path_phrases)
    for verb in lexicon.VERBS:
        for form in verb.forms:
            if verb.goal is not None:
                out.append(f"{form} the blocks")
            else:
                out.append(move(form, next(paths_cycle)))
                out.append(f"{form} it {next(paths_cycle)} the {next(pairs)[1]} one")
    for manner in (p for e in lexicon.MANNERS for p in e.phrases):
        out.append(f"{move(next(lemmas), next(paths_cycle))} {manner}")
    for filler in ("please", "can you", "could you", "would you", "can you please", "could you please",
                   "i want you to", "i would like you to", "now", "next", "ok", "okay", "and then", "now please"):
        out.append(f"{filler} {move(next(lemmas), next(paths_cycle))}")
    for direction in (p for e in lexicon.DIRECTIONS for p in e.phrases):
        out.append(f"{next(lemmas)} the {next(pairs)[0]} block {direction}")
    for shape in (p for e in lexicon.SHAPES for p in e.phrases):
        out.append(f"build a {shape} of blocks")
        out.append(f"make a {shape}")
    for _ in range(unknown):  # a word the agent does not know yet, where a new one comes
        a, b = next(pairs)
        verb, path = next(lemmas), next(paths_cycle)
        out += [f"{verb} the {a} block {UNK} the {b} block", f"{UNK} the {a} block {path} the {b} block",
                f"{verb} the {a} block {UNK}", f"{verb} the {a} block {UNK} {path} the {b} block"]
    return tuple(dict.fromkeys(" ".join(s.replace("-", " ").split()) for s in out))  # as a recogniser spells them


def joined_spellings(words: Iterable[str]) -> dict[tuple[str, ...], str]:
    """Word pairs and triples of the vocabulary that are one of its words written apart
    ('clock wise' -> 'clockwise', 'north east' -> 'northeast', 'on to' -> 'onto')."""
    vocab = set(words)
    out: dict[tuple[str, ...], str] = {}
    for phrase in all_phrases():
        ws = phrase.replace("-", " ").split()
        for n in (2, 3):
            for i in range(len(ws) - n + 1):
                joined = "".join(ws[i:i + n])
                if joined in vocab:
                    out[tuple(ws[i:i + n])] = joined
    return out


def spoken_spelling(phrase: str, joined: Mapping[tuple[str, ...], str]) -> str:
    """The phrase as a recogniser should write it: words written apart joined (see `joined_spellings`)."""
    ws = phrase.replace("-", " ").split()
    out: list[str] = []
    i = 0
    while i < len(ws):
        for n in (3, 2):
            if tuple(ws[i:i + n]) in joined:
                out.append(joined[tuple(ws[i:i + n])])
                i += n
                break
        else:
            out.append(ws[i])
            i += 1
    return " ".join(out)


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
        """The domain grammar (lexicon words + learned words, lexicon phrases, request
        sentences with the learned words as paths, "[unk]"), open-model fallback."""
        if self._domain is None:
            words = domain_words(self.learned)
            joined = joined_spellings(words)
            phrases = tuple(dict.fromkeys(
                spoken_spelling(p, joined) for p in words + all_phrases() + request_sentences(self.learned)
                if all(w == UNK or _WORD.fullmatch(w) for w in p.replace("-", " ").split())))
            self._domain = Plan(grammar=self._checked(phrases) + (UNK,), fallback_open=True, name="domain")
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
