"""Decoding for meaning: of Vosk's n-best hypotheses, the one that makes sense here, and how sure that is.

The recognizer gives up to ``NBEST`` hypotheses with their log-likelihoods (nlu.asr). Each is
parsed (nlu.parse, injected as ``parse(text, expects)``; after "Which part is wrong?", expects
``which``, read as the session reads it: ``read_as``, a command or a ``PartsAnswer`` of
nlu.parts.parse_parts) and scored by what it means in the dialogue's ``Context``:

    total = NBEST_SCALE * (score - best score) + sum of WEIGHTS[f] * feature f

with features that follow from the parse, the dialogue state and the scene, never from a
particular sentence: the parse is not what the state expects (a request while a yes/no is
awaited), nothing could be read, a colour no block on the table has, the same block as
theme and landmark, a count larger than the blocks on the table, a path without the block it
relates to, words neither the lexicon nor the dialogue knows, words no rule of the parser
covers, colours and nouns the meaning does not account for, "[unk]" left undecoded. The
hypothesis with the highest total wins; the hypotheses' softmax shares, summed per meaning,
give the chosen meaning's posterior. ``p_correct`` maps that (and a few more signals) through
a logistic calibration to the probability that the meaning is what was said; the
confirmation gate (nlu.listen) asks "Did you say ...?" below ``CONFIRM_BELOW``.

WEIGHTS, CALIBRATION and CONFIRM_BELOW (and nlu.listen's SECOND_PASS_BELOW) were fitted by
``bench/asr.py --part tuning --second-pass 1.01 --fit`` on the tuning
part of tests/speechgen.py's corpus only (docs/speech.md gives the figures on the held-out
part). ``meaning(parsed)`` is the canonical meaning two parses are compared by: the bench's
"meaning accuracy" is ``meaning(parse(heard)) == meaning(parse(reference))``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from nlu import lexicon as lx
from nlu.asr import NBEST_SCALE, UNK, Alternative, Transcript
from nlu.heard_as import HEARD_AS  # heard -> said, learned from the tuning part by bench/asr.py --learn-heard-as
from nlu.text import normalise

NBEST = 10
"""Hypotheses asked of Vosk per utterance."""

EXPECTED_KINDS: Mapping[str, tuple[str, ...]] = {
    "utterance": ("Request", "Command"),
    "none": ("Request", "Command"),
    "demonstration": ("Move", "Command"),
    "yes_no": ("Answer", "Command"),
    "which": ("PartsAnswer", "Command"),
}
"""The parse kinds that fit what the dialogue expects."""

FEATURES = ("off_kind", "not_understood", "absent_colour", "same_block", "too_many", "no_landmark",
            "unknown_words", "idle_words", "unexplained", "unk", "words", "verb_repaired", "rejected",
            "count_repaired", "heard_as", "stray_answer", "other_mover", "vague_landmark", "mover_repaired",
            "other_form", "form_repaired")
"""The meaning features (see the module docstring); 'words' is the hypothesis' length in words;
'verb_repaired': the reading supplies the request's lost or misheard verb (verb_readings);
'rejected': the person has just turned this meaning down (Context.rejected); 'count_repaired': the
reading puts back the "of" or the count of a goal ("a line up four blocks", count_readings);
'heard_as': the reading replaces a stretch the recognizer is known to hear for a domain word
(heard_as_readings); 'stray_answer': an answer while a yes/no is awaited whose words are no phrase of
the yes/no grammar ("not is right", "not say": the bigrams of other phrases strung together, most
often "that's right" heard "not right ..."); 'other_mover': a demonstration move whose theme names a
block other than the one the demonstration moves (Context.mover; "the violet block behind the blue
block" while the red block is shown moving); 'vague_landmark': a move relative to a block it names by
no colour and no pronoun ("move it to blocks", "to the east of block") while more than two blocks
are on the table, so that no block is meant; 'mover_repaired': the reading puts the moving block's
colour in place of the theme's (mover_readings); 'other_form': a bare direction ("west", "the right": no
count, no block) while the person's last move of this demonstration was said relative to a block
(Context.relative: "to the east of the blue block", "now to its north"), the way "to its west" is heard
when its first words are lost; 'form_repaired': the reading says it relative to the block again
("to its west", form_readings)."""

WEIGHTS: Mapping[str, float] = {
    "off_kind": -3.0, "not_understood": -4.0, "absent_colour": -3.0, "same_block": -3.0, "too_many": -2.0,
    "no_landmark": -2.0, "unknown_words": -1.5, "idle_words": -1.0, "unexplained": -2.0, "unk": -1.0,
    "words": 0.3, "verb_repaired": -2.0, "rejected": -4.0, "count_repaired": -1.0,
    "heard_as": -1.0, "stray_answer": -2.0, "other_mover": -2.0, "vague_landmark": -1.0, "mover_repaired": -1.0,
    "other_form": -2.0, "form_repaired": -1.0,
}
"""Weight of each feature in a hypothesis' total (log-probability units). Fitted by
`bench/asr.py --part tuning --second-pass 1.01 --fit` on the tuning part (641 utterances, 1250
n-best lists): the right meaning chosen for 71.8% of the lists with the starting weights, 73.4%
with these. 'verb_repaired' was chosen on the tuning requests (216, re-read from a dump of
`bench/asr.py --part tuning --dump`): without the readings 57.9% right, with them at -1 58.3%,
-2 59.3%, -3 59.7%; right meanings confirmed 5.6%, 6.3%, 8.6%, 10.1%: -2 keeps confirmation low.
'rejected' (-4) is chosen, not fitted: the bench decodes single utterances, nothing is turned down.
'count_repaired' and 'heard_as' (-1) are chosen, not fitted: re-choosing among the stored n-best lists
of a tuning dump (216 requests), heard_as readings learned from the other families only raised the
right requests from 59.7% to 62.0% (63.0% learned from all), moves 78.5% -> 79.2%. 'stray_answer'
(-2) was chosen by re-choosing the stored tuning n-best lists (306 answers): 0 85.3%, -1 85.9%, -2
86.6%, -3 86.3% right; a refit keeps it at -2. Replayed as the agent decides (second pass below 0.7,
tuning part, 666 utterances), with 'stray_answer' left out of p_correct's penalty (UNCALIBRATED):
answers 85.6% -> 86.9% right, requests and moves unchanged; right meanings confirmed 9.3% -> 9.4%
(answers 4.6% -> 4.9%), wrong ones caught 55.3% -> 54.8%. Counted in the penalty, right answers
were confirmed 6.0% of the time on tuning (12.9% on held-out)."""

REPAIRS = ("verb_repaired", "count_repaired", "heard_as", "mover_repaired", "form_repaired")
"""The features that say which reading of a hypothesis this is (MeaningChooser.hypotheses): 1 on the
reading it names, 0 elsewhere."""

UNCALIBRATED = ("stray_answer",)
"""Features CALIBRATION was not fitted with: they weigh in the choice, not in p_correct's 'penalty'."""

CALIBRATION: Mapping[str, float] = {
    "bias": -1.393, "best_alt_share": 2.382, "log_meaning_posterior": 2.787, "penalty": 1.009,
    "second_pass": 0.351, "short": 1.782, "unknown_words": 0.891,
}
"""Logistic regression from a choice's signals to P(meaning correct), fitted with WEIGHTS. Refitted
(2026-12-18) on the whole-sentence grammar's tuning lists with 'stray_answer', WEIGHTS kept: bias
-0.496, best_alt_share 1.932, log_meaning_posterior 2.49, penalty 0.601, second_pass 0.375, short
1.205, unknown_words -0.021, with CONFIRM_BELOW 0.58 by the rule below. Not taken: replayed on the
tuning part it confirms fewer right meanings (7.0% against 10.0%) but lets more wrong ones through
(caught 47% against 57%), and a near tie of two meanings (posterior about 0.5) comes out at 0.59,
above the threshold, so "around" or "past" at even odds would be acted on unasked."""

CONFIRM_BELOW = 0.62
"""A choice whose p_correct is below this is confirmed ("Did you say ...?") before it is acted on:
the highest threshold at which, on the tuning part, at most 6% of the right meanings (and of the
right answers) would be confirmed; there it caught 63% of the 167 wrong meanings."""


CONFIRM_MOVE_BELOW = 0.55
"""The same for a choice that means a demonstration move. Chosen on the tuning part's 144 moves
(`bench/asr.py --part tuning --kinds move --dump`, with Context.mover): below 0.62 the right moves
are confirmed 12.9% of the time, below 0.55 9.5% (the highest threshold at or under 10%), and
either lets 42.9% of the wrong ones through (0.5: 7.8%, 46.4%)."""


CONFIRM_ANSWER_BELOW = 0.55
"""The same for a choice whose meaning is a yes, no or don't-know answer. Chosen on the tuning part
(`bench/asr.py --part tuning --dump`, 306 answers): below 0.62 the right answers are confirmed 6.6% of
the time, below 0.55 5.0%, and either catches 81% of the 47 wrong ones (0.5: 3.5%, 74%). An answer
heard wrong costs one question; asking about a clear one costs a turn every time."""


@dataclass(frozen=True, slots=True)
class Context:
    """What the dialogue and the scene say about what may be said next."""

    expects: str = "utterance"
    """What the agent's last turn expects: utterance, yes_no, demonstration or none."""
    colours: tuple[str, ...] = ()
    """Colours of the blocks on the table (canonical ids); () when not known: no scene prior."""
    words: tuple[str, ...] = ()
    """Words the dialogue knows beyond the lexicon: learned concept names, the word being taught."""
    n_blocks: int | None = None
    """How many blocks are on the table, when known."""
    parts: tuple[str, ...] = ()
    """With expects 'which': the parts of the grouped question, in plain English, in order."""
    rejected: tuple[tuple, ...] = ()
    """Meanings (meaning()) the person has just turned down in this dialogue: answered no to "Did
    you say ...?", or cancelled when the agent acted on them. Said again, the same words are
    less likely to mean that (the recognizer tends to hear a voice the same way twice)."""
    mover: str | None = None
    """While a demonstration is awaited: the colour of the block it moves (the block moved last, or
    the request's theme), when known. A move is most likely about it."""
    relative: bool | None = None
    """While a demonstration is awaited: whether the person said their last move of it relative to a
    block ("to the east of the blue block", "now to its north": True) or as a step of its own ("two
    blocks up": False); None before the first move. People keep the form they started with."""


@dataclass(frozen=True, slots=True)
class PartsAnswer:
    """An answer to "Which part is wrong?" as the session reads it (nlu.parts.parse_parts on the
    text, and a yes, no or don't-know when it names no part)."""

    wrong: frozenset[int] | None
    """The 0-based parts named wrong (empty: none is), None when it names no part."""
    answer: str
    """nlu.answers' kind of the text: yes, no, unknown or none."""
    text: str = ""


def read_parts(text: str, parts: Sequence[str]) -> PartsAnswer:
    """A which-part answer's meaning as the session acts on it (agent.session._verifying)."""
    from nlu.answers import interpret_answer
    from nlu.parts import parse_parts

    wrong = parse_parts(text, list(parts))
    return PartsAnswer(None if wrong is None else frozenset(wrong), interpret_answer(text).kind, text)


def read_as(parse: Callable[[str, str | None], Any], text: str, context: Context) -> Any:
    """The parse of `text` when the dialogue expects what `context` says: nlu.parse's, and after
    "Which part is wrong?" a PartsAnswer unless it is a command ("that's enough questions")."""
    if context.expects != "which":
        return parse(text, context.expects)
    parsed = parse(text, "utterance")
    return parsed if type(parsed).__name__ == "Command" else read_parts(text, context.parts)


# --- meaning -------------------------------------------------------------------------------------


def _ref(ref: Any) -> tuple | None:
    if ref is None:
        return None
    noun = None if ref.colours else ref.noun
    det = None if ref.colours else ref.determiner
    return (tuple(ref.colours), ref.pronoun, noun if noun == "one" else None, det in ("that", "this"),
            bool(ref.plural), ref.count, ref.relation, _ref(ref.relatum))


def meaning(parsed: Any) -> tuple:
    """The canonical meaning of a parse (nlu.parse's Request, Command, Answer, Move, Unknown):
    what the agent would do with it. Motion verbs that do not change the concept, articles and
    "one" vs "block" after a colour do not count; colours, paths, manners, counts, the answer
    and whether it carries a correction do."""
    kind = type(parsed).__name__
    if kind == "Request":
        p = parsed.predicate
        goal = None if p.goal is None else (p.goal.shape, p.goal.count, _ref(p.goal.members))
        verb = lx.VERB_BY_LEMMA.get(p.verb)
        own_verb = p.verb if verb is None or verb.concept is not None or verb.goal is not None else None
        return ("request", own_verb, p.concept_name, _ref(p.theme), _ref(p.landmark), p.path, p.manner, goal,
                tuple(p.unknown_words))
    if kind == "Answer":
        return ("answer", parsed.kind, parsed.correction is not None)
    if kind == "Command":
        return ("command", parsed.kind, parsed.concept or parsed.arg)
    if kind == "PartsAnswer":
        if parsed.wrong is not None:
            return ("parts", tuple(sorted(parsed.wrong)))
        return ("answer", parsed.answer, False) if parsed.answer in ("yes", "no", "unknown") else ("unknown",)
    if kind == "Move":
        return ("move", _ref(parsed.theme), parsed.relation, _ref(parsed.landmark), parsed.direction,
                parsed.distance, parsed.is_done)
    return ("unknown",)


def describe(parsed: Any) -> dict[str, Any]:
    """The meaning as JSON (for `showme transcribe --json` and logs)."""
    kind = type(parsed).__name__
    if kind == "Request":
        return {"kind": "request", **parsed.predicate.to_voxml()}
    if kind == "Answer":
        doc: dict[str, Any] = {"kind": "answer", "answer": parsed.kind}
        if parsed.correction:
            doc["correction"] = parsed.correction
        return doc
    if kind == "Command":
        doc = {"kind": "command", "command": parsed.kind}
        if parsed.arg:
            doc["arg"] = parsed.arg
        if parsed.concept:
            doc["concept"] = parsed.concept
        return doc
    if kind == "PartsAnswer":
        if parsed.wrong is not None:
            return {"kind": "parts", "wrong": [k + 1 for k in sorted(parsed.wrong)]}
        return {"kind": "answer", "answer": parsed.answer} if parsed.answer in ("yes", "no", "unknown") else \
            {"kind": "unknown", "reason": "names no part"}
    if kind == "Move":
        doc = {"kind": "move"}
        if parsed.is_done:
            doc["done"] = True
        for name in ("relation", "direction", "distance"):
            if getattr(parsed, name) is not None:
                doc[name] = getattr(parsed, name)
        for name in ("theme", "landmark"):
            if getattr(parsed, name) is not None:
                doc[name] = getattr(parsed, name).to_json()
        return doc
    return {"kind": "unknown", "reason": getattr(parsed, "reason", ""),
            **({"unknown_words": list(parsed.unknown_words)} if getattr(parsed, "unknown_words", ()) else {})}


# --- features -------------------------------------------------------------------------------------


def _refs(parsed: Any) -> list[Any]:
    """Every referring expression of a request or move, restrictions' relata included."""
    kind = type(parsed).__name__
    todo: list[Any] = []
    if kind == "Request":
        p = parsed.predicate
        todo = [p.theme, p.landmark] + ([p.goal.members] if p.goal is not None else [])
    elif kind == "Move":
        todo = [parsed.theme, parsed.landmark]
    out = []
    while todo:
        r = todo.pop()
        if r is not None:
            out.append(r)
            todo.append(r.relatum)
    return out


def _colours_named(parsed: Any) -> list[str]:
    return [c for r in _refs(parsed) for c in r.colours]


_RULE_PHRASES: dict[str, list[tuple[str, ...]]] | None = None


def _rule_phrases() -> dict[str, list[tuple[str, ...]]]:
    """The parser's rule phrases (nlu.parse.RULES) by their first word, longest first."""
    global _RULE_PHRASES
    if _RULE_PHRASES is None:
        from nlu.parse import RULES

        table: dict[str, set[tuple[str, ...]]] = {}
        for rule in RULES:
            words = tuple(normalise(rule.phrase).split())
            if words:
                table.setdefault(words[0], set()).add(words)
        _RULE_PHRASES = {k: sorted(v, key=len, reverse=True) for k, v in table.items()}
    return _RULE_PHRASES


def idle_words(text: str) -> int:
    """Words of a request or move that no phrase of the parser's rules covers: they take no part
    in its meaning ("for" in "a stack of for blocks"; "four" there is a count)."""
    words = normalise(" ".join(w for w in text.split() if w != UNK)).split()
    table = _rule_phrases()
    covered = [False] * len(words)
    for i, w in enumerate(words):
        for phrase in table.get(w, ()):
            if tuple(words[i:i + len(phrase)]) == phrase:
                covered[i:i + len(phrase)] = [True] * len(phrase)
                break
    return sum(not c for c, w in zip(covered, words) if w.isalpha())


_FREE: frozenset[str] | None = None


def _free_words() -> frozenset[str]:
    """Words a request or a move may have outside its referring expressions: verb forms, paths,
    manners, directions, shapes, numbers and fillers (not colours, nouns, determiners, pronouns)."""
    global _FREE
    if _FREE is None:
        words: set[str] = set()
        for verb in lx.VERBS:
            for form in verb.forms:
                words.update(form.split())
        for table in (lx.PATHS, lx.MANNERS, lx.DIRECTIONS, lx.SHAPES):
            for entry in table:
                for phrase in entry.phrases:
                    words.update(normalise(phrase).split())
        for phrase in tuple(lx.NUMBERS) + tuple(lx.FILLERS):
            words.update(normalise(phrase).split())
        _FREE = frozenset(words)
    return _FREE


_COMPASS: frozenset[str] | None = None


def _compass_words() -> frozenset[str]:
    """The one-word compass directions of the lexicon ("east", "northwards", "southeast"): words
    that mean a direction wherever they come (unlike "right", "up" or "forward")."""
    global _COMPASS
    if _COMPASS is None:
        points = ("north", "south", "east", "west")
        _COMPASS = frozenset(p for e in lx.DIRECTIONS for p in e.phrases
                             if " " not in p and any(p.startswith(x) for x in points))
    return _COMPASS


def _idle_compass(parsed: Any, text: str) -> int:
    """Compass words of a move beyond the directions its meaning has (a relative direction or a
    relation named by a compass point, in each step): "east" in "move it to blocks east", heard for
    "move it two blocks east", takes no part in its meaning; and the same for the other one-word
    directions ("up", "left", "right", "forward") outside the path and filler phrases that hold them
    ("right next to", "to the left of", "all right"), against the directions and the relations named
    by a direction: "up" in "move it to blocks up", "right" in "to the right on the red block"."""
    compass = _compass_words()
    words = normalise(" ".join(w for w in text.split() if w != UNK)).split()
    said = sum(w in compass for w in words)
    used = 0
    for m in (parsed,) + tuple(parsed.more):
        used += m.direction is not None
        used += m.relation is not None and any(c in m.relation for c in ("north", "south", "east", "west"))
    idle = max(0, said - used)
    others = [w for w in _outside_phrases(words) if w in _other_direction_words()]
    if others:
        used_all = sum((m.direction is not None) + (m.relation in lx.RELATION_CARDIR)
                       for m in (parsed,) + tuple(parsed.more))
        idle = max(idle, len(others) + said - used_all)
    return idle


_OTHER_DIRECTIONS: frozenset[str] | None = None
_HOLDING: list[tuple[str, ...]] | None = None


def _other_direction_words() -> frozenset[str]:
    """The one-word directions of the lexicon that are no compass point ("up", "left", "forward")."""
    global _OTHER_DIRECTIONS
    if _OTHER_DIRECTIONS is None:
        _OTHER_DIRECTIONS = frozenset(p for e in lx.DIRECTIONS for p in e.phrases if " " not in p) - _compass_words()
    return _OTHER_DIRECTIONS


def _outside_phrases(words: Sequence[str]) -> list[str]:
    """`words` without the path and filler phrases of the lexicon that hold a direction word
    ("right next to", "to the left of", "all right")."""
    global _HOLDING
    if _HOLDING is None:
        dirs = _other_direction_words()
        phrases = {tuple(normalise(p).split()) for e in lx.PATHS for p in e.phrases}
        phrases |= {tuple(normalise(p).split()) for p in lx.FILLERS}
        _HOLDING = sorted((p for p in phrases if len(p) > 1 and any(w in dirs for w in p)), key=len, reverse=True)
    out, i = [], 0
    while i < len(words):
        n = next((len(p) for p in _HOLDING if tuple(words[i:i + len(p)]) == p), 0)
        if n:
            i += n
        else:
            out.append(words[i])
            i += 1
    return out


def unexplained(parsed: Any, text: str) -> int:
    """Words of a request or move that its meaning does not account for: colours, nouns and
    the like beyond those of the blocks it names ("block one" after "the purple block"; the
    second "yellow" of "the red block yellow the yellow block"), and a move's compass words
    beyond its directions (_idle_compass)."""
    from collections import Counter

    explained: Counter = Counter()
    if type(parsed).__name__ == "Move" and parsed.distance is not None:
        explained.update(("block", "blocks"))  # "three blocks to the left": a distance, not a block
    for r in _refs(parsed):
        explained.update(normalise(r.text).split())
    free = _free_words()
    said = Counter(w for w in normalise(" ".join(w for w in text.split() if w != UNK)).split() if w not in free)
    idle = _idle_compass(parsed, text) if type(parsed).__name__ == "Move" else 0
    return idle + _idle_counts(parsed, text) + sum(max(0, n - explained[w]) for w, n in said.items())


_COUNT_WORDS = frozenset(w for w in lx.NUMBERS if " " not in w and w not in ("one", "both"))
"""Number words that can only be a count ("one" is also "the red one")."""


def _idle_counts(parsed: Any, text: str) -> int:
    """Count words of a request beyond the counts its meaning holds: "four" in "make a line on four
    blocks" (heard for "of four blocks", read as a line with no count) takes no part in its meaning."""
    if type(parsed).__name__ != "Request":
        return 0
    said = sum(w in _COUNT_WORDS for w in normalise(" ".join(w for w in text.split() if w != UNK)).split())
    return max(0, said - _counts_held(parsed)) if said else 0


def _counts_held(parsed: Any) -> int:
    """How many counts a request's meaning holds (its goal's and its blocks')."""
    if type(parsed).__name__ != "Request":
        return 0
    p = parsed.predicate
    held = sum(r.count is not None for r in _refs(parsed))
    return held + (p.goal is not None and p.goal.count is not None
                   and (p.goal.members is None or p.goal.members.count is None))


_WHICH: dict[tuple[str, ...], tuple[frozenset[str], frozenset[str]]] = {}


def _which(parts: Sequence[str]) -> tuple[frozenset[str], frozenset[str]]:
    """(the phrases, the words) of the "which part is wrong?" grammar for these parts
    (nlu.grammar.which_sentences), the parts' own words included."""
    key = tuple(parts)
    if key not in _WHICH:
        from nlu.grammar import which_sentences

        if len(_WHICH) > 16:
            _WHICH.clear()
        phrases = frozenset(which_sentences(key))
        _WHICH[key] = phrases, frozenset(w for p in phrases for w in p.split()) | frozenset(
            w for part in key for w in normalise(part).split())
    return _WHICH[key]


def _which_words(parts: Sequence[str]) -> frozenset[str]:
    return _which(parts)[1]


_ANSWER_WORDS: frozenset[str] | None = None


def _answer_words() -> frozenset[str]:
    """The words of the yes/no grammar's phrases (nlu.grammar): known words while a yes/no is awaited
    ("goes" of "no it goes the other way", "doesn't")."""
    global _ANSWER_WORDS
    if _ANSWER_WORDS is None:
        _ANSWER_WORDS = frozenset(w for p in _answer_phrases() for w in p.split()) - {UNK}
    return _ANSWER_WORDS


def features(parsed: Any, text: str, context: Context) -> dict[str, float]:
    """The meaning features of one hypothesis (FEATURES)."""
    kind = type(parsed).__name__
    words = [w for w in text.split()]
    f = dict.fromkeys(FEATURES, 0.0)
    f["words"] = float(len(words))
    f["unk"] = float(sum(w == UNK for w in words))
    known = set(context.words) | (_which_words(context.parts) if context.expects == "which" else set()) | (
        _answer_words() if context.expects == "yes_no" else set())
    f["unknown_words"] = float(sum(1 for w in words if w != UNK and not lx.is_known_word(w) and w not in known))
    if kind == "Unknown" or (kind == "PartsAnswer" and meaning(parsed) == ("unknown",)):
        f["not_understood"] = 1.0
    elif kind not in EXPECTED_KINDS.get(context.expects, ()):
        f["off_kind"] = 1.0
    if context.colours:
        f["absent_colour"] = float(sum(c not in context.colours for c in _colours_named(parsed)))
    if context.rejected and meaning(parsed) in context.rejected:
        f["rejected"] = 1.0
    if kind == "Answer" and context.expects == "yes_no":
        f["stray_answer"] = 0.0 if " ".join(w for w in words if w != UNK) in _answer_phrases() else 1.0
    if kind == "PartsAnswer":  # a word sequence that is none of the grammar's phrases ("the all of them")
        f["idle_words"] = 0.0 if " ".join(w for w in words if w != UNK) in _which(context.parts)[0] else 1.0
    if kind == "Request" or (kind == "Move" and not parsed.is_done):  # "i'm done" is a command's words
        f["idle_words"] = float(idle_words(text))
        f["unexplained"] = float(unexplained(parsed, text))
    if kind == "Request":
        p = parsed.predicate
        if p.theme is not None and p.landmark is not None and p.theme.colour and p.theme.colour == p.landmark.colour:
            f["same_block"] = 1.0
        if p.path is not None and p.goal is None and len(p.landmarks) < (2 if p.path in lx.PAIR_PATHS else 1):
            f["no_landmark"] = 1.0  # no block named, or one where the path needs two ("between")
        n = context.n_blocks if context.n_blocks is not None else (len(context.colours) or None)
        if p.goal is not None and p.goal.count is not None and n is not None and p.goal.count > n:
            f["too_many"] = 1.0
    elif kind == "Move":
        if parsed.theme is not None and parsed.landmark is not None and parsed.theme.colour \
                and parsed.theme.colour == parsed.landmark.colour:
            f["same_block"] = 1.0
        n = context.n_blocks if context.n_blocks is not None else len(context.colours)
        for step in (parsed,) + tuple(parsed.more):
            if context.mover and step.theme is not None and step.theme.colours \
                    and context.mover not in step.theme.colours:
                f["other_mover"] += 1.0
            if context.relative and _bare_direction(step):
                f["other_form"] += 1.0
            lm = step.landmark
            if lm is not None and not lm.colours and lm.pronoun is None and lm.determiner not in ("that", "this") \
                    and n > 2:
                f["vague_landmark"] += 1.0
    return f


_COLOUR_OF = {p: e.id for e in lx.COLOURS for p in e.phrases}


def mover_readings(parsed: Any, spoken: str, mover: str | None) -> list[str]:
    """Readings of a heard demonstration move whose theme names another block than the one the
    demonstration moves (`mover`, a colour id): that block's colour in place of the theme's
    ("the violet block behind the blue block" -> "the red block behind the blue block" while the red
    block is shown moving). The recognizer hears one colour for another; the block moving is known."""
    if not mover or type(parsed).__name__ != "Move" or parsed.theme is None or not parsed.theme.colours \
            or mover in parsed.theme.colours or mover in _colours_named(parsed):
        return []
    words = spoken.split()
    theme_words = normalise(parsed.theme.text).split()
    for i in range(len(words)):
        if words[i:i + len(theme_words)] == theme_words:
            span = [mover if _COLOUR_OF.get(w) in parsed.theme.colours else w for w in theme_words]
            if span != theme_words:
                return [" ".join(words[:i] + span + words[i + len(theme_words):])]
    return []


def _bare_direction(step: Any) -> bool:
    """A move step that is a direction alone: no count, no block, no relation ("west", "the right")."""
    return step.direction is not None and step.relation is None and step.landmark is None \
        and step.distance is None and not step.is_done and not step.setup


_DIRECTION_SAID = frozenset(w for e in lx.DIRECTIONS for p in e.phrases for w in p.split() if len(p.split()) == 1)


def form_readings(parsed: Any, spoken: str, relative: bool | None) -> list[str]:
    """Readings of a heard bare direction ("west", "and now the right") while the person's last move
    was said relative to a block (`relative`): the same direction said of that block ("and now to its
    west"), as "to its west" is heard when "to its" is lost."""
    if not relative or type(parsed).__name__ != "Move" or parsed.more or not _bare_direction(parsed):
        return []
    words = spoken.split()
    at = max((i for i, w in enumerate(words) if w in _DIRECTION_SAID), default=None)
    if at is None:
        return []
    head = words[:at]
    while head and head[-1] in ("the", "to", "its", "it", "of", "on"):
        head.pop()
    return [" ".join(head + ["to", "its", words[at]] + words[at + 1:])]


_ANSWER_PHRASES: frozenset[str] | None = None


def _answer_phrases() -> frozenset[str]:
    """The phrases of the yes/no grammar (nlu.grammar), as the recognizer writes them."""
    global _ANSWER_PHRASES
    if _ANSWER_PHRASES is None:
        from nlu.grammar import answer_sentences, yes_no_phrases

        _ANSWER_PHRASES = frozenset(answer_sentences()) | frozenset(yes_no_phrases())
    return _ANSWER_PHRASES


_FILLER_PHRASES: list[tuple[str, ...]] | None = None


def _filler_phrases() -> list[tuple[str, ...]]:
    """The lexicon's fillers as word tuples, longest first."""
    global _FILLER_PHRASES
    if _FILLER_PHRASES is None:
        _FILLER_PHRASES = sorted({tuple(normalise(p).split()) for p in lx.FILLERS} - {()}, key=len, reverse=True)
    return _FILLER_PHRASES


def _after_fillers(words: Sequence[str]) -> int:
    """The index of the first word after the fillers ("okay", "can you please") that open `words`."""
    i = 0
    while i < len(words):
        n = next((len(f) for f in _filler_phrases() if tuple(words[i:i + len(f)]) == f), 0)
        if not n:
            return i
        i += n
    return i


def verb_readings(spoken: str, new_words: Iterable[str] = ()) -> list[str]:
    """Readings of a heard request whose verb was lost or misheard: the verb is the first word after
    silence and the one the recognizer most often gets wrong ("the yellow block next to the red
    block", "black the orange block next to the blue one" for "drag the orange block ..."). When
    the first word after any fillers is no verb form: "move" put before it, and "move" in its place
    when a determiner or pronoun follows it. Only a word of the lexicon is read so: a word it does
    not know (or `new_words`, the word being taught) may be a new verb ("wiggle the red block ...").
    The motion verbs all mean the same to the agent, so "move" stands for any of them; a reading is
    only worth anything if it parses as a request."""
    words = spoken.split()
    i = _after_fillers(words)
    if i >= len(words) or words[i] in lx.VERB_FORMS or _may_be_new(words[i], new_words):
        return []
    head, rest = words[:i], words[i:]
    out = [" ".join(head + ["move"] + rest)]
    if len(rest) > 2 and (rest[1] in lx.DETERMINERS or rest[1] in lx.PRONOUNS):
        out.append(" ".join(head + ["move"] + rest[1:]))
    return out


def heard_as_readings(spoken: str, table: Mapping[tuple[str, ...], Sequence[tuple[str, ...]]] | None = None) -> list[str]:
    """Readings of a hypothesis with one stretch the recognizer is known to hear for something else
    replaced by what was said (nlu.heard_as.HEARD_AS, learned from the tuning part: "line" for
    "clockwise", "lot" for "block"). The chooser keeps a reading only when it makes more sense than
    the hypothesis it came from (fewer or lighter meaning penalties)."""
    table = HEARD_AS if table is None else table
    if not table:
        return []
    words = spoken.split()
    out: list[str] = []
    for i in range(len(words)):
        for n in (3, 2, 1):
            key = tuple(words[i:i + n])
            if len(key) == n and key in table:
                out += [" ".join(words[:i] + list(said) + words[i + n:]) for said in table[key]]
    return list(dict.fromkeys(out))


_AND_SOUNDS = ("on", "in", "an")
"""Words the recognizer hears for an unstressed "and" ("between the red block on the green block":
espeak-ng's en-gb voices; "... in the green block": piper)."""


_PAIR_PHRASES = frozenset(tuple(ph.split()) for e in lx.PATHS if e.id in lx.PAIR_PATHS for ph in e.phrases)
"""The words of each phrase of a path of two grounds ("between", "in between")."""


def ground_readings(spoken: str) -> list[str]:
    """Readings of a request whose path needs two blocks ("between") with the word after its first
    block heard as something that sounds like "and" (_AND_SOUNDS): "between the red block on the
    green block" -> "between the red block and the green block". The chooser keeps the reading
    only when it names both blocks (with one, the path misses a block: 'no_landmark')."""
    words = spoken.split()
    out: list[str] = []
    for i in range(len(words)):
        for ph in _PAIR_PHRASES:
            j = i + len(ph)
            # PATH the COLOUR (block|one) SOUND the ...
            if tuple(words[i:j]) == ph and j + 4 < len(words) and words[j] == "the" \
                    and words[j + 2] in ("block", "one") and words[j + 3] in _AND_SOUNDS and words[j + 4] == "the":
                out.append(" ".join(words[:j + 3] + ["and"] + words[j + 4:]))
    return list(dict.fromkeys(out))


_NUMBER_SOUNDS = {"for": "four", "to": "two", "too": "two"}
"""Words that sound like a count word: where a count must come ("a stack of for blocks"), the count."""


def count_readings(spoken: str) -> list[str]:
    """Readings of a heard goal request whose count took no part in its meaning (_idle_counts):
    the goal sentences say "a SHAPE of N blocks", and the small word between the shape and the
    count is the one heard wrong or lost ("make a line up four blocks", "a stack on four blocks",
    "a column four blocks"); a word that sounds like a count just before the blocks is the count
    ("a stack of for blocks"). Only a reading that holds the count is worth anything."""
    words = spoken.split()
    shapes = lx.SHAPE_PHRASES
    plural = set(lx.PLURAL_NOUNS)
    out: list[str] = []
    for i, w in enumerate(words):
        nxt = words[i + 1] if i + 1 < len(words) else ""
        if w in _NUMBER_SOUNDS and nxt in plural and i >= 1 and (words[i - 1] == "of" or words[i - 1] in shapes):
            out.append(" ".join(words[:i] + [_NUMBER_SOUNDS[w]] + words[i + 1:]))
        if w not in _COUNT_WORDS:
            continue
        if i >= 1 and words[i - 1] in shapes:
            out.append(" ".join(words[:i] + ["of"] + words[i:]))
        elif i >= 2 and words[i - 2] in shapes and words[i - 1] != "of":
            out.append(" ".join(words[:i - 1] + ["of"] + words[i:]))
    return list(dict.fromkeys(out))


def _may_be_new(word: str, new_words: Iterable[str] = ()) -> bool:
    """Whether `word` may be a verb the agent does not know: "[unk]", outside the lexicon, or `new_words`."""
    return word == UNK or not lx.is_known_word(word) or word in set(new_words)


def _first_word_new(text: str, new_words: Iterable[str] = ()) -> bool:
    """Whether the first word after any fillers may be a new verb (_may_be_new)."""
    words = text.split()
    i = _after_fillers(words)
    return i < len(words) and _may_be_new(words[i], new_words)


# --- the choice --------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Hypothesis:
    """One n-best hypothesis, read for meaning."""

    text: str
    """Its words ("[unk]" included when it was not decoded further)."""
    log_prob: float
    """NBEST_SCALE * (its score - the best score): the recognizer's view, 0 for the best."""
    parsed: Any
    """The parse (nlu.parse)."""
    meaning: tuple
    """meaning(parsed)."""
    features: Mapping[str, float]
    """features(parsed, text, context)."""
    total: float
    """log_prob + the weighted features."""
    alternative: Alternative | None = None
    """The recognizer's hypothesis it came from."""


@dataclass(frozen=True, slots=True)
class Choice:
    """The hypothesis that makes most sense, and how sure the agent may be of its meaning."""

    best: Hypothesis
    """The chosen hypothesis."""
    hypotheses: tuple[Hypothesis, ...]
    """Every hypothesis, best total first."""
    meaning_posterior: float
    """Share of the hypotheses (softmax of their totals) that mean what `best` means."""
    p_correct: float
    """Calibrated probability that `best.meaning` is what was said."""
    signals: Mapping[str, float] = field(default_factory=dict)
    """The inputs of the calibration."""

    @property
    def text(self) -> str:
        return " ".join(w for w in self.best.text.split() if w != UNK)

    def others(self) -> list[Hypothesis]:
        """The best hypothesis of each other meaning, most likely first (for a second guess)."""
        seen = {self.best.meaning}
        out = []
        for h in self.hypotheses:
            if h.meaning not in seen and h.meaning != ("unknown",):
                seen.add(h.meaning)
                out.append(h)
        return out


def _penalty(f: Mapping[str, float], weights: Mapping[str, float]) -> float:
    """How much sense a reading makes: its weighted features but its length and whether the person
    turned its meaning down (a meaning turned down is no reason to read other words into what was
    heard); higher is better."""
    return sum(weights.get(k, 0.0) * v for k, v in f.items() if k not in ("words", "rejected"))


def _softmax(values: Sequence[float]) -> list[float]:
    top = max(values)
    e = [math.exp(v - top) for v in values]
    s = sum(e)
    return [x / s for x in e]


def calibrate(signals: Mapping[str, float], calibration: Mapping[str, float] = CALIBRATION) -> float:
    """P(correct) from a choice's signals (logistic)."""
    z = calibration.get("bias", 0.0) + sum(calibration.get(k, 0.0) * v for k, v in signals.items())
    return 1.0 / (1.0 + math.exp(-max(-30.0, min(30.0, z))))


class MeaningChooser:
    """Reads each hypothesis with `parse` and chooses by meaning in context (see the module docstring)."""

    def __init__(self, parse: Callable[[str, str | None], Any], *, weights: Mapping[str, float] = WEIGHTS,
                 calibration: Mapping[str, float] = CALIBRATION, scale: float = NBEST_SCALE) -> None:
        self.parse = parse
        """parse(text, expects) -> nlu.parse utterance."""
        self.weights = dict(weights)
        self.calibration = dict(calibration)
        self.scale = scale

    def _parse(self, text: str, context: Context) -> Any:
        return read_as(self.parse, text, context)

    def hypotheses(self, candidates: Iterable[tuple[str, float, Alternative | None]], context: Context,
                   parsed_of: dict[str, Any] | None = None) -> list[Hypothesis]:
        """(text, log-likelihood, alternative) candidates -> scored hypotheses, best total first.
        `parsed_of` (text -> parse), when given, is read and filled: the texts of one utterance
        in the same context are parsed once over both passes."""
        cands = [(t, s, a) for t, s, a in candidates if t.strip()]
        if not cands:
            return []
        top = max(s for _, s, _ in cands)
        # A verb lost or misheard is read as "move" (verb_readings) unless some hypothesis has a word
        # outside the lexicon where the verb comes: then a new verb may have been said.
        repair = context.expects in ("utterance", "none") and not any(
            _first_word_new(t, context.words) for t, _, _ in cands)
        parsed_of = {} if parsed_of is None else parsed_of
        out = []
        seen: set[str] = set()
        heard = {t for t, _, _ in cands}  # a reading never stands in for a hypothesis the recognizer gave

        def parse(said: str) -> Any:
            """The parse of `said`, once per utterance."""
            if said not in parsed_of:
                parsed_of[said] = self._parse(said, context)
            return parsed_of[said]

        def taken(said: str, skip: set[str] | frozenset[str] = frozenset()) -> Any:
            """A reading not read before (now marked as read) and its parse, else None."""
            if said in seen or said in skip:
                return None
            seen.add(said)
            return parse(said)

        for text, score, alt in cands:
            if text in seen:
                continue
            seen.add(text)
            spoken = " ".join(w for w in text.split() if w != UNK)
            if spoken not in parsed_of:
                parsed_of[spoken] = self._parse(spoken, context) if spoken else None
            parsed = parsed_of[spoken]
            if parsed is None:
                continue
            lp = self.scale * (score - top)
            readings = [(text, parsed, "")]
            if repair and type(parsed).__name__ != "Command":
                for repaired in verb_readings(spoken, context.words):
                    got = taken(repaired)
                    if got is not None and type(got).__name__ == "Request":
                        readings.append((repaired, got, "verb_repaired"))
            if context.expects in ("utterance", "none") and type(parsed).__name__ in ("Request", "Unknown"):
                for repaired in count_readings(spoken):
                    got = taken(repaired)
                    if got is not None and type(got).__name__ == "Request" and _counts_held(got) > _counts_held(parsed):
                        readings.append((repaired, got, "count_repaired"))
            if context.expects in ("utterance", "none") and type(parsed).__name__ == "Request":
                for repaired in ground_readings(spoken):
                    got = taken(repaired, heard)
                    if got is not None and type(got).__name__ == "Request" and len(got.predicate.landmarks) == 2:
                        readings.append((repaired, got, "heard_as"))
            base_penalty = _penalty(features(parsed, spoken, context), self.weights)
            for repaired in heard_as_readings(spoken):
                if repaired in seen:
                    continue
                got = parse(repaired)
                if type(got).__name__ in EXPECTED_KINDS.get(context.expects, ()) and \
                        _penalty(features(got, repaired, context), self.weights) > base_penalty:
                    seen.add(repaired)
                    readings.append((repaired, got, "heard_as"))
            for repaired in mover_readings(parsed, spoken, context.mover):
                got = taken(repaired, heard)
                if got is not None and type(got).__name__ == "Move":
                    readings.append((repaired, got, "mover_repaired"))
            for repaired in form_readings(parsed, spoken, context.relative):
                got = taken(repaired, heard)
                if got is not None and type(got).__name__ == "Move" and got.landmark is not None:
                    readings.append((repaired, got, "form_repaired"))
            if context.expects == "yes_no" and type(parsed).__name__ == "Unknown":
                # An answer with one word too many in front ("is it does", "so it does"): the recognizer
                # heard a word where the person said none, or said one it could not make into a yes/no.
                tail = " ".join(spoken.split()[1:])
                if tail and tail not in seen and type(parse(tail)).__name__ == "Answer":
                    seen.add(tail)
                    readings.append((tail, parse(tail), "heard_as"))
            for said, reading, repaired in readings:
                f = features(reading, said, context)
                for label in REPAIRS:
                    f[label] = 1.0 if repaired == label else 0.0
                total = lp + sum(self.weights.get(k, 0.0) * v for k, v in f.items())
                out.append(Hypothesis(said, lp, reading, meaning(reading), f, total, alt))
        out.sort(key=lambda h: -h.total)
        return out

    def choose(self, transcript: Transcript, context: Context,
               extra: Iterable[tuple[str, float, Alternative | None]] = (),
               parsed_of: dict[str, Any] | None = None) -> Choice | None:
        """The choice among a transcript's alternatives (or its one text), or None when nothing was said."""
        if transcript.alternatives:
            cands = [(a.text, a.score, a) for a in transcript.alternatives]
        else:
            cands = [(transcript.text, 0.0, None)]
        hyps = self.hypotheses(list(cands) + list(extra), context, parsed_of)
        if not hyps:
            return None
        return self.summarise(hyps)

    def summarise(self, hyps: list[Hypothesis], second_pass: bool = False) -> Choice:
        share = _softmax([h.total for h in hyps])
        best = hyps[0]
        post = sum(p for h, p in zip(hyps, share) if h.meaning == best.meaning)
        alt_share = best.alternative.posterior if best.alternative is not None else 1.0
        # the calibration was fitted without 'stray_answer': it steers the choice, not the confidence
        penalty = sum(self.weights.get(k, 0.0) * v for k, v in best.features.items() if k not in UNCALIBRATED)
        signals = {
            "log_meaning_posterior": math.log(max(post, 1e-6)),
            "best_alt_share": alt_share,
            "penalty": penalty,
            "unknown_words": best.features.get("unknown_words", 0.0) + best.features.get("unk", 0.0),
            "short": 1.0 if best.features.get("words", 0.0) <= 1 else 0.0,
            "second_pass": 1.0 if second_pass else 0.0,
        }
        return Choice(best=best, hypotheses=tuple(hyps), meaning_posterior=post,
                      p_correct=calibrate(signals, self.calibration), signals=signals)
