"""Which Vosk grammar to decode an utterance with, chosen by what the dialogue expects (DESIGN.md section 6).

Policy (measured with bench/asr.py, docs/speech.md):

- ``yes_no`` (the agent verifies a pattern, or asks "Did you say ...?"): ``YES_NO_GRAMMAR``
  plus the command words people say there ("that's enough", "cancel", "show it again").
- ``which`` (the agent asked "Which part is wrong? 1: ..., 2: ..."): ``which_sentences``: the
  parts by number and by order up to as many as were listed, "all of them", "none", "i don't
  know", the words that name one part only, the yes/no answers and the asides.
- ``utterance``, ``none`` (a request may come): the *request grammar* (``Grammars.domain``):
  whole sentences only: the *request sentences* that ``request_sentences`` generates from the
  lexicon's tables (verb, object, path, landmark, manner; goals; politeness), naming the colours
  of the blocks on the table (each other colour in one sentence), the commands and some
  demonstration steps, plus ``"[unk]"``. Vosk turns a phrase list into a bigram language model
  (Kaldi's LanguageModelEstimator, counts of each phrase's bigrams, backing off to single
  words), so every sequence of the grammar's words stays possible while the sentences make the
  domain's word orders likely; a word given alone would make it a likely start and end.
- ``demonstration`` (a typed move may come): every single word of ``nlu.lexicon.all_words()``
  plus the words of learned concept names, every phrase of the lexicon (``all_phrases``), the
  demonstration steps, the commands and the request sentences. Words the lexicon also writes apart ("clock wise", "north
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

EXPECTS = ("utterance", "yes_no", "demonstration", "none", "which", "slot")
"""What a dialogue turn may expect (agent.bus.messages.Expects values), and ``which``: the
agent asked which part of a grouped question is wrong (a turn whose question has kind
'which'; on the bus it expects an utterance); ``slot``: the speech adapter asked which of a
few words was said (nlu.slot; `parts` are the words; on the bus an utterance)."""

YES_NO_EXTRA: tuple[str, ...] = (
    "no more questions", "cancel", "never mind", "show it again", "again", "repeat that",
    "i think so", "of course", "not at all", "definitely", "absolutely", "yes it does", "no it doesn't",
)
"""Phrases beyond YES_NO_GRAMMAR that an answer or an aside while verifying may be."""

IDLE_PER_KIND = 12
"""How many of nlu.answers' yes and of its no phrases (the most common first) the request grammar holds.
With all of them (103, and every restatement) Vosk's bigram model of the request sentences shifts: 59.8%
of the held-out plain answers said in idle were heard as such, but near ties of requests flipped
("the red block around the green block" heard "underneath" in tests/test_spoken_lessons.py); with 12
and every other restatement (47 phrases) that request is heard as before."""


def idle_answers() -> tuple[str, ...]:
    """The common yes and no answers (nlu.answers' first IDLE_PER_KIND phrases of those kinds, as said:
    "yes", "sure", "of course", "not really", and every other restatement: "yes it does", "no it
    doesn't"), in the request grammar too: a yes or no said when nothing was asked is heard as such
    ("I have not asked you anything just now") instead of as a request it is not ("yes" heard "move
    us", then "Sorry, I did not understand that")."""
    from nlu.answers import ANSWER_PHRASES

    out = [contracted(p) for kind in ("yes", "no") for p in ANSWER_PHRASES[kind][:IDLE_PER_KIND]]
    out += list(restatements())[::2]
    return tuple(dict.fromkeys(p for p in out if all(_WORD.fullmatch(w) for w in p.split())))


def restatements() -> tuple[str, ...]:
    """A yes or no said again in other words: "yes it does", "yeah of course", "no it doesn't", "nope
    that's wrong"."""
    yes = ("yes", "yeah", "yep")
    no = ("no", "nope")
    echoes = ("it does", "it is", "they do", "always", "of course", "that's right", "definitely", "i think so")
    negs = ("it doesn't", "it isn't", "it does not", "they don't", "not always", "that's wrong", "that's not right",
            "not really", "not at all", "never", "i don't think so")
    return tuple(f"{y} {e}" for y in yes for e in echoes) + tuple(f"{n} {e}" for n in no for e in negs)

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


def scene_colours(colours: Iterable[str] = ()) -> tuple[str, ...]:
    """The lexicon's colour phrases of the blocks on the table (canonical ids, as nlu.meaning.Context
    has them: "grey" gives "grey" and "gray"); every colour of the lexicon when none is known."""
    wanted = {str(c).lower() for c in colours}
    out = [p for e in lexicon.COLOURS if not wanted or e.id in wanted or wanted & set(e.phrases) for p in e.phrases]
    return tuple(dict.fromkeys(out)) or tuple(p for e in lexicon.COLOURS for p in e.phrases)


def request_sentences(paths: Iterable[str] = (), unknown: int = UNKNOWN_SENTENCES,
                      colours: Sequence[str] | None = None) -> tuple[str, ...]:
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

    `colours`: the colour phrases of the blocks on the table (``scene_colours``). The sentences
    then name only those, and every other colour of the lexicon comes in one sentence, so a block
    that is not there can still be named ("move the pink block ...": the agent says there is none)
    but is far less likely than one that is (a voice's "red" heard as "violet").
    """
    all_colours = [p for e in lexicon.COLOURS for p in e.phrases]
    colours = list(colours) if colours else all_colours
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
        if colours is not all_colours:  # "the red one", as people say once the blocks are in view
            out.append(f"{next(lemmas)} the {next(pairs)[0]} one {path} the {next(pairs)[1]} one")
            out.append(f"{next(lemmas)} the {next(pairs)[0]} block {path} the {next(pairs)[1]} one")
    # a path of two grounds names both ("between the red block and the green block", "... between
    # the green and blue blocks"): without these "and" after a block is heard "in" or "on"
    others = _cycle(colours)
    for path in (p for e in lexicon.PATHS if e.id in lexicon.PAIR_PATHS for p in e.phrases):
        for noun in ("block", "one", "block"):  # "block" twice: the word people say most
            a, b = next(pairs)
            c = next(x for x in others if x not in (a, b)) if len(set(colours)) > 2 else None
            if c is not None:
                out.append(f"{next(lemmas)} the {a} {noun} {path} the {b} {noun} and the {c} {noun}")
                out.append(f"{next(lemmas)} the {a} block {path} the {b} and {c} blocks")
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
    numbers = [n for n in lexicon.NUMBERS if " " not in n and n != "both"]
    counts = _cycle(numbers)
    goal_verbs = [v for v in lexicon.VERBS if v.goal is not None]
    for shape in (p for e in lexicon.SHAPES for p in e.phrases):
        out.append(f"build a {shape} of blocks")
        out.append(f"make a {shape}")
        if shape.endswith("s"):
            continue
        for n in numbers:  # a count is a goal's key word: every count with every shape, both verbs
            out += [f"make a {shape} of {n} blocks", f"build a {shape} of {n} blocks"]
        out.append(f"make a {shape} with the {next(pairs)[0]} and {next(pairs)[1]} blocks")
    for verb in goal_verbs:
        for form in verb.forms[:1]:
            for n in numbers:
                out.append(f"{form} {n} blocks")
            out.append(f"{form} the {next(counts)} blocks")
            a, b = next(pairs)
            out.append(f"{form} the {a} and {b} blocks")
            out.append(f"{form} the {a} {b} and {next(pairs)[0]} blocks")
    for _ in range(unknown):  # a word the agent does not know yet, where a new one comes
        a, b = next(pairs)
        verb, path = next(lemmas), next(paths_cycle)
        out += [f"{verb} the {a} block {UNK} the {b} block", f"{UNK} the {a} block {path} the {b} block",
                f"{verb} the {a} block {UNK}", f"{verb} the {a} block {UNK} {path} the {b} block"]
    for c in (c for c in all_colours if c not in colours):  # a block that is not on the table, once
        out.append(f"{next(lemmas)} the {c} block {next(paths_cycle)} the {next(pairs)[1]} block")
    return tuple(dict.fromkeys(" ".join(s.replace("-", " ").split()) for s in out))  # as a recogniser spells them


SIDES = ("north", "south", "east", "west", "left", "right", "northeast", "northwest", "southeast", "southwest")
"""Words that name a side ("to its east", "to the left of it")."""


def move_sentences(colours: Sequence[str] | None = None) -> tuple[str, ...]:
    """Sentences of a typed demonstration's steps, from the lexicon's tables.

    "now to its east", "then to its north", "move it to the west of the green block",
    "move it two blocks to the left", "now three blocks up", "put it next to the blue one",
    "move the red block to the north of the green block", and the end: "done", "that's it".
    `colours`: the colour phrases of the blocks on the table (every colour of the lexicon: None).
    """
    colour_list = list(colours) if colours else [p for e in lexicon.COLOURS for p in e.phrases]
    colours = _cycle(colour_list)
    numbers = [n for n in lexicon.NUMBERS if " " not in n and n != "both"]
    counts = _cycle(numbers)
    lemmas = _cycle(["move", "put", "slide", "push", "bring", "take"])
    relations = [p for e in lexicon.PATHS if e.id in lexicon.RELATION_CARDIR or e.id in ("next_to", "near", "on")
                 for p in e.phrases]
    directions = [p for e in lexicon.DIRECTIONS for p in e.phrases]
    out: list[str] = []
    for side in SIDES:
        for opener in ("now", "then", "and now", "and then", "now move it", "next"):
            out.append(f"{opener} to its {side}")
        out += [f"move it to the {side} of the {c} block" for c in colour_list]
        out.append(f"now move it to the {side} of the {next(colours)} one")
    for rel in relations:
        out.append(f"{next(lemmas)} it {rel} the {next(colours)} block")
        out.append(f"then {next(lemmas)} it {rel} the {next(colours)} one")
        out.append(f"{next(lemmas)} the {next(colours)} block {rel} the {next(colours)} block")
    for direction in directions:
        out.append(f"{next(lemmas)} it {next(counts)} blocks {direction}")
        out += [f"now {n} blocks {direction}" for n in numbers[:6]]  # a count is a step's key word
        out.append(f"then {next(counts)} blocks {direction}")
        out.append(f"{next(lemmas)} it {direction}")
        out.append(f"now {direction}")
    for n in numbers:
        out.append(f"move it {n} blocks to the left")
        out.append(f"now {n} more blocks to the right")
    for kind, templates in lexicon.COMMANDS:
        if kind == "done":
            out += [contracted(t) for t in templates]
    return tuple(dict.fromkeys(" ".join(x.replace("-", " ").split()) for x in out))


_CONTRACT = (("i do not", "i don't"), ("do not", "don't"), ("does not", "doesn't"), ("is not", "isn't"),
             ("are not", "aren't"), ("can not", "can't"), ("that is", "that's"), ("i am", "i'm"),
             ("it is not", "it's not"), ("would not", "wouldn't"), ("let us", "let's"), ("what is", "what's"),
             ("i would", "i'd"), ("there is", "there's"), ("you are", "you're"))


def contracted(phrase: str) -> str:
    """A phrase as people say it: 'i do not know' -> "i don't know", 'that is right' -> "that's right".
    A pronoun-verb pair that ends the phrase stays apart ("yes it is", not "yes it's")."""
    out = f" {phrase} "
    for long, short in _CONTRACT:
        out = out.replace(f" {long} ", f" {short} ")
    return " ".join(out.split())


ANYTIME_COMMANDS = ("cancel", "again", "enough", "forget", "explain", "list", "help")
"""Command kinds a person may say in any state, even to a question ("stop", "show me again", "what
do you know", "forget around"): the which-part grammar holds them too."""


def control_sentences(args: Iterable[str] = (), kinds: Iterable[str] | None = None) -> tuple[str, ...]:
    """The dialogue's commands as said (nlu.lexicon.COMMANDS): "stop", "show me again",
    "what do you know", "what blocks are there", and each template with an argument ("forget
    {arg}", "what does {arg} mean") with every path, manner and shape phrase and each of `args`
    (learned concept names); "where is {arg}" with blocks. `kinds`: only those command kinds, and
    of the templates with an argument only the first of each kind, with each of `args` only."""
    only = None if kinds is None else set(kinds)
    fillers = [p for e in lexicon.PATHS if e.id in lexicon.DYNAMIC_PATHS or e.id in ("next_to",)
               for p in e.phrases[:2]]
    fillers += [p for e in lexicon.MANNERS for p in e.phrases[:1]] + [p for e in lexicon.SHAPES for p in e.phrases[:1]]
    fillers += [a for a in args if all(_WORD.fullmatch(w) for w in a.split())]
    fill = _cycle(fillers)
    blocks = _cycle([f"the {c} block" for e in lexicon.COLOURS for c in e.phrases[:1]])
    out: list[str] = []
    for kind, templates in lexicon.COMMANDS:
        if only is not None and kind not in only:
            continue
        for t in templates:
            if "{arg}" in t and kind == "scene":  # "where is {arg}": a block
                out += [contracted(t.replace("{arg}", next(blocks))) for _ in range(3)]
            elif "{arg}" in t and only is not None:  # the first template of each kind, with `args` only
                if t == templates[0]:
                    out += [contracted(t.replace("{arg}", a)) for a in args if all(_WORD.fullmatch(w) for w in a.split())]
            elif "{arg}" in t:
                if t.startswith(("forget {arg}", "what does {arg} mean")):
                    out += [contracted(t.replace("{arg}", a)) for a in fillers]
                else:
                    out.append(contracted(t.replace("{arg}", next(fill))))
            else:
                out.append(contracted(t))
                out.append(t)
    return tuple(dict.fromkeys(" ".join(x.split()) for x in out))


CORRECTIONS: tuple[str, ...] = (
    "it goes the other way", "it moves the other way", "it goes the other way round", "the other way",
    "it moves closer", "it gets closer", "it moves away", "it goes away", "it stays still", "it stays where it is",
    "it does not move", "it moves", "it should go around", "it goes around it", "it touches it", "it stops next to it",
    "it goes past it", "it is the other block", "the other one",
)
"""What follows a 'no' (or 'yes, but') when a teacher corrects: the common shapes, then every
manner and direction ("no, it goes clockwise", "no, it moves to the left") in answer_sentences."""


def answer_sentences() -> tuple[str, ...]:
    """What a person says to a yes/no question: every answer phrase of nlu.answers (as said:
    "i don't know", "that's right"), restatements ("yes it does", "no it doesn't", "no that's
    wrong"), corrections ("no it goes the other way", "no it moves closer", "yes but slowly"),
    and the asides ("skip", "that's enough", "show me again")."""
    from nlu.answers import ANSWER_PHRASES

    out: list[str] = []
    for kind, phrases in ANSWER_PHRASES.items():
        for phrase in phrases:
            out += [phrase, contracted(phrase)]
    yes = ("yes", "yeah", "yep")
    no = ("no", "nope")
    out += restatements()
    manners = [p for e in lexicon.MANNERS for p in e.phrases[:1]]
    directions = [p for e in lexicon.DIRECTIONS for p in e.phrases[:1]]
    fixes = list(CORRECTIONS) + [f"it goes {m}" for m in manners] + [f"it moves {d}" for d in directions]
    for i, fix in enumerate(fixes):
        out.append(f"{no[i % 2]} {contracted(fix)}")
        out.append(f"{no[i % 2]} {fix}")
    out += [f"{y} but {m}" for y in yes[:2] for m in manners]
    for kind, templates in lexicon.COMMANDS:
        if kind in ("enough", "again", "cancel", "skip", "help", "list"):
            out += [contracted(t) for t in templates if "{arg}" not in t]
    return tuple(dict.fromkeys(" ".join(x.split()) for x in out if all(_WORD.fullmatch(w) for w in x.split())))


ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth")
CARDINALS = ("one", "two", "three", "four", "five", "six", "seven", "eight")


def which_sentences(parts: Sequence[str]) -> tuple[str, ...]:
    """What a person says to "Which part is wrong? 1: ..., 2: ..., 3: ...": the parts by number
    and by order, for as many parts as were listed ("the second", "two and three", "number
    three", "the first one", "the first and the third", "the last one", "the first two"),
    "all of them", "none", "i don't know", a yes or no, the words that name one part only
    ("the distance one", "the one about the direction"), and the asides while verifying."""
    from nlu.parts import naming_words

    n = max(1, min(len(parts), len(ORDINALS)))
    ords, nums = ORDINALS[:n], CARDINALS[:n]
    out: list[str] = []
    for o, c in zip(ords, nums):
        out += [o, f"the {o}", f"the {o} one", f"the {o} part", f"{c}", f"number {c}", f"part {c}",
                f"it's the {o} one"]
    for i in range(n):
        for j in range(i + 1, n):
            out += [f"{nums[i]} and {nums[j]}", f"the {ords[i]} and the {ords[j]}", f"the {ords[i]} and {ords[j]}",
                    f"{ords[i]} and {ords[j]}", f"numbers {nums[i]} and {nums[j]}", f"the {ords[i]} and the {ords[j]} one"]
    if n >= 3:
        out += [f"{nums[0]} {nums[1]} and {nums[2]}", f"the {ords[0]} {ords[1]} and {ords[2]}"]
        out += [f"{a} and {b}" for a, b in zip(nums[1:], nums[2:])]
    out += ["the last", "the last one", "the last two", "the first two", "the last part"]
    out += ["all of them", "everything", "both", "each of them", "none", "none of them",
            "nothing", "no part", "it is all right", "they are all right", "all correct",
            "i don't know", "i'm not sure", "not sure", "no idea", "i don't know which"]
    stems = naming_words(parts)
    for w in dict.fromkeys(w for part in parts for w in _WORD.findall(part.lower()) if w.rstrip("s") in stems):
        out += [w, f"the {w}", f"the {w} one", f"the one about the {w}", f"the {w} part"]
    # the yes/no answers, but not "wrong" or "right": no answer to "which part is wrong?" ("wrong", with
    # "the second is wrong" and the like among the phrases, takes over "none" said by some voices)
    out += [p for p in yes_no_phrases()[:-1] if p not in ("wrong", "right", "correct")]
    out += ["that's enough questions", "that's enough", "show me again", "stop"]
    return tuple(dict.fromkeys(" ".join(x.split()) for x in out if all(_WORD.fullmatch(w) for w in x.split())))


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


def _resolved(words: Sequence[str], phrases: frozenset[str] = frozenset()) -> list[str]:
    """`words` with each HOMOPHONES word read as the answer word it sounds like, unless it follows
    one of _KNOW_AFTER (the "know" of "i don't know"), or the words are one of the grammar's
    `phrases` as they stand: a phrase the grammar holds was said as such ("what do you know",
    "show me what you know" are commands, not answers)."""
    words = list(words)
    if " ".join(words) in phrases:
        return words
    return [HOMOPHONES.get(w, w) if (words[i - 1] if i else "") not in _KNOW_AFTER else w
            for i, w in enumerate(words)]


HOMOPHONE_PLANS = ("yes_no", "domain")
"""The plans whose "know" is read as "no" (see HOMOPHONES): the yes/no grammar, and the request grammar,
which holds the plain answers (idle_answers) and "know" only in "what do you know" and the like."""

_KNOW_AFTER = ("don't", "not", "do", "you")
"""Words after which a "know" is the verb: "i don't know", "what do you know", and "you know": on the
tuning answers, the n-best lists that held "you know" were twice a "yes it does" and never a plain "no"."""


_PHRASE_SETS: dict[int, tuple[tuple[str, ...], frozenset[str]]] = {}


def _phrases_of(plan: Plan) -> frozenset[str]:
    """The plan's grammar phrases as a set (cached per grammar tuple)."""
    if plan.grammar is None:
        return frozenset()
    hit = _PHRASE_SETS.get(id(plan.grammar))
    if hit is None or hit[0] is not plan.grammar:
        if len(_PHRASE_SETS) > 32:
            _PHRASE_SETS.clear()
        hit = _PHRASE_SETS[id(plan.grammar)] = (plan.grammar, frozenset(plan.grammar))
    return hit[1]


def repair(transcript, plan: Plan):
    """A transcript of a HOMOPHONE_PLANS plan with HOMOPHONES resolved (see there); other plans unchanged."""
    from nlu.asr import Transcript, Word

    if plan.name not in HOMOPHONE_PLANS or not transcript.words:
        return transcript
    pair = set(HOMOPHONES) | set(HOMOPHONES.values())
    fixed = _resolved([w.word for w in transcript.words], _phrases_of(plan))
    words = [Word(word=f, conf=min(1.0, 2.0 * w.conf) if w.word in pair else w.conf, start=w.start, end=w.end)
             for f, w in zip(fixed, transcript.words)]
    return Transcript(text=" ".join(w.word for w in words), words=tuple(words),
                      confidence=sum(w.conf for w in words) / len(words), grammar=transcript.grammar)


def repair_alternatives(alternatives, plan: Plan):
    """The n-best hypotheses of a HOMOPHONE_PLANS plan with HOMOPHONES resolved as `repair` resolves the best
    string ("know" -> "no" unless after "don't", "not", "do" or "you"), so the choice by meaning reads
    them as answers: in noise a "no" is often heard only as "know". Texts that
    become the same stay separate hypotheses (the chooser counts each once)."""
    from nlu.asr import Alternative, Word

    if plan.name not in HOMOPHONE_PLANS:
        return alternatives
    out = []
    for alt in alternatives:
        words = [w.word for w in alt.words] if alt.words else alt.text.split()
        fixed = _resolved(words, _phrases_of(plan))
        if fixed == words:
            out.append(alt)
            continue
        new_words = tuple(Word(word=f, conf=w.conf, start=w.start, end=w.end) for f, w in zip(fixed, alt.words))
        out.append(Alternative(text=" ".join(fixed), score=alt.score, posterior=alt.posterior, words=new_words))
    return tuple(out)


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
        self.concepts: tuple[str, ...] = ()
        """The learned concept names as said ('around', 'slide around'): what "forget X" may name."""
        self.dropped: tuple[str, ...] = ()
        """Words left out of the grammars because the model's vocabulary lacks them."""
        self._domains: dict[tuple[str, ...], Plan] = {}
        self._demos: dict[tuple[str, ...], Plan] = {}
        self._yes_no: Plan | None = None
        self._which: dict[tuple[str, ...], Plan] = {}
        self._corrections: dict[tuple[str, ...], Plan] = {}

    def _checked(self, phrases: Sequence[str]) -> tuple[str, ...]:
        words = sorted({w for p in phrases for w in p.split() if w != UNK})
        missing = set(self.missing_words(words))
        if missing:
            self.dropped = tuple(sorted(set(self.dropped) | missing))
            _LOGGER.info("grammar: %d word(s) not in the model's vocabulary left out: %s",
                         len(missing), ", ".join(sorted(missing)))
        return tuple(p for p in phrases if p == UNK or not (set(p.split()) & missing))

    def _words_and_phrases(self) -> tuple[tuple[str, ...], dict]:
        words = domain_words(self.learned)
        return words + all_phrases(), joined_spellings(words)

    def _plan(self, sentences: Sequence[str], name: str) -> Plan:
        base, joined = self._words_and_phrases()
        phrases = tuple(dict.fromkeys(
            spoken_spelling(p, joined) for p in tuple(base) + tuple(sentences)
            if all(w == UNK or _WORD.fullmatch(w) for w in p.replace("-", " ").split())))
        return Plan(grammar=self._checked(phrases) + (UNK,), fallback_open=True, name=name)

    def _sentences_plan(self, sentences: Sequence[str], name: str) -> Plan:
        """A plan of whole sentences only (no loose words): see ``domain``."""
        joined = joined_spellings(domain_words(self.learned))
        phrases = tuple(dict.fromkeys(
            spoken_spelling(p, joined) for p in sentences
            if all(w == UNK or _WORD.fullmatch(w) for w in p.replace("-", " ").split())))
        return Plan(grammar=self._checked(phrases) + (UNK,), fallback_open=True, name=name)

    def domain(self, colours: Iterable[str] = ()) -> Plan:
        """The domain grammar for the blocks on the table (`colours`, canonical ids; none known:
        every colour): request sentences that name those blocks (``request_sentences`` with
        ``scene_colours``), the learned words as paths, goals with counts, the commands, a few
        demonstration steps, "[unk]"; open-model fallback on "[unk]". Whole sentences only, no
        loose words: Vosk makes a bigram model of the phrases, and a word given alone adds the
        pairs "start, word" and "word, end", which make a request heard without its verb or cut
        after any word likely (measured in docs/speech.md). Cached per set of colours."""
        def build(key: tuple[str, ...]) -> Plan:
            sentences = request_sentences(self.learned, colours=scene_colours(key) if key else None)
            return self._sentences_plan(sentences + control_sentences(self.learned) + move_sentences()[::4]
                                        + idle_answers(), "domain")

        return self._per_colours(self._domains, colours, build)

    def demonstration(self, colours: Iterable[str] = ()) -> Plan:
        """While a demonstration is awaited: the demonstration steps first ("now to its east",
        "now two blocks up", "done"), the commands, and the request sentences; the steps and the
        requests name the blocks on the table (`colours`, as ``domain``), and the lexicon's words
        and phrases are all in alone. Cached per set of colours."""
        def build(key: tuple[str, ...]) -> Plan:
            named = scene_colours(key) if key else None
            return self._plan(move_sentences(named) + control_sentences(self.learned)
                              + request_sentences(self.learned, colours=named), "demonstration")

        return self._per_colours(self._demos, colours, build)

    def yes_no(self) -> Plan:
        """The yes/no grammar (answers as said, restatements, corrections, asides), open-model fallback on "[unk]"."""
        if self._yes_no is None:
            phrases = tuple(dict.fromkeys(p for p in yes_no_phrases() if p != UNK)) + answer_sentences()
            self._yes_no = Plan(grammar=self._checked(tuple(dict.fromkeys(phrases))) + (UNK,), fallback_open=True,
                                name="yes_no")
        return self._yes_no

    def correction(self, colours: Iterable[str] = ()) -> Plan:
        """A person correcting a misheard request ("no, I said around the green block", "no, the
        red one", "I said move the red block around the green block"): the plain answers (a no that
        corrects nothing stays a no), nlu.correct's sentences for the blocks on the table
        (`colours`, as ``domain``), a quarter of the request sentences with "no i said" before
        them and alone, "[unk]"; open-model fallback on "[unk]". Cached per set of colours."""
        from nlu.correct import correction_sentences

        def build(key: tuple[str, ...]) -> Plan:
            named = scene_colours(key) if key else None
            requests = request_sentences(self.learned, colours=named)[::4]
            answers = ("no", "nope", "no no", "yes", "yeah", "no it doesn't", "no it isn't", "not really", "never",
                       "no that's wrong", "yes it is", "yes it does", "correct", "that's right")
            sentences = answers + correction_sentences(list(named or ())) + tuple(
                f"no i said {r}" if k % 2 == 0 else r for k, r in enumerate(requests))
            return self._sentences_plan(sentences, "correction")

        return self._per_colours(self._corrections, colours, build)

    def slot(self, candidates: Sequence[str]) -> Plan:
        """The answer to "Did you say around, along or past?" (nlu.slot): the candidates alone and
        after "i said", the ways of saying none of them, "[unk]"; no open-model fallback (a word
        outside these is no answer to the question). Not cached: a few phrases, built per question."""
        from nlu.slot import NONE_PHRASES

        out = [c for c in candidates if c] + [f"i said {c}" for c in candidates if c] + list(NONE_PHRASES)
        return Plan(grammar=self._checked(tuple(dict.fromkeys(out))) + (UNK,), fallback_open=False, name="slot")

    @staticmethod
    def _per_colours(cache: dict[tuple[str, ...], Plan], colours: Iterable[str],
                     build: Callable[[tuple[str, ...]], Plan]) -> Plan:
        """The plan `build` makes for a set of the table's colours (canonical ids, lower case,
        sorted), kept in `cache` (emptied past 8 sets: a long session meets few tables)."""
        key = tuple(sorted({str(c).lower() for c in colours}))
        plan = cache.get(key)
        if plan is None:
            if len(cache) > 8:
                cache.clear()
            plan = cache[key] = build(key)
        return plan

    def which(self, parts: Sequence[str]) -> Plan:
        """After "Which part is wrong?" with these parts: which_sentences and the commands a
        person may say in any state (ANYTIME_COMMANDS), open-model fallback on "[unk]".
        Cached per list of parts (a lesson asks about a few lists)."""
        key = tuple(parts)
        plan = self._which.get(key)
        if plan is None:
            if len(self._which) > 16:
                self._which.clear()
            phrases = tuple(dict.fromkeys(which_sentences(key) + control_sentences(self.concepts, ANYTIME_COMMANDS)))
            plan = self._which[key] = Plan(grammar=self._checked(phrases) + (UNK,), fallback_open=True, name="which")
        return plan

    def for_expects(self, expects: str, parts: Sequence[str] = (), colours: Iterable[str] = ()) -> Plan:
        """The plan for what the dialogue's last turn expects (utterance, yes_no, demonstration,
        none, or which: then `parts` are the parts the question listed); `colours`: the blocks on
        the table (the request grammar names those, see ``domain``)."""
        value = getattr(expects, "value", expects)
        if value == "which":
            return self.which(parts)
        if value == "slot":
            return self.slot(parts)
        if value == "yes_no":
            return self.yes_no()
        if value == "demonstration":
            return self.demonstration(colours)
        if value in EXPECTS:
            return self.domain(colours)
        raise GrammarPolicyError(f"expects must be one of {', '.join(EXPECTS)}, got {expects!r}")

    def learn(self, names: Iterable[str]) -> bool:
        """Add the words of concept names; True (and the domain grammar is rebuilt) when one is new.
        The names themselves are kept (``concepts``) for the which-part grammar's "forget X"."""
        names = [" ".join(_WORD.findall(str(n).lower().replace("_", " ").replace("-", " "))) for n in names]
        concepts = tuple(sorted(set(self.concepts) | {n for n in names if n}))
        if concepts != self.concepts:
            self.concepts = concepts
            self._which.clear()
        new = [w for w in concept_words(names) if w not in self.learned and w not in all_words()]
        if not new:
            return False
        self.learned = tuple(sorted(set(self.learned) | set(new)))
        self._domains.clear()
        self._demos.clear()
        self._which.clear()
        self._corrections.clear()
        _LOGGER.info("grammar: learned word(s) %s", ", ".join(new))
        return True
