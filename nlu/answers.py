"""Reading a reply to a yes/no question: yes, no, don't know, or not an answer (pure).

`interpret_answer("no, it moves closer")` -> Answer(kind="no", correction="it moves closer").
The answer phrase must open the reply (after fillers such as "um", "well"); the longest
phrase wins, so "not sure" is unknown although "sure" is yes, and "I don't think so" is no
although "I think so" is yes. What follows a yes or no is a correction unless it only
restates the answer ("no it doesn't", "yes it does", "definitely", "no, that's wrong":
a remainder that is itself only an answer is a restatement, not a correction, and so is one of
pronouns, articles and bare verbs only: "yes it", "yes it goes"). "skip" and
"pass" are "don't know": the question is left open.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass

from nlu.text import expand

KINDS = ("yes", "no", "unknown", "none")
"""Answer kinds; 'none' means the text is not an answer to a yes/no question."""

ANSWER_PHRASES: Mapping[str, tuple[str, ...]] = {
    "yes": (
        "yes", "yeah", "yea", "yep", "yup", "ya", "yes please", "sure", "sure thing", "of course", "right",
        "correct", "that is correct", "that is right", "i think so", "i believe so", "i guess so",
        "absolutely", "uh huh", "mm hmm", "mhm", "definitely", "exactly", "indeed", "true", "that is true",
        "affirmative", "certainly", "it does", "it is", "they do", "they are", "it does yes", "ok", "okay",
        "always", "you got it", "you are right", "that is it exactly", "probably", "i would say so",
        "precisely", "totally", "yes it does", "yes indeed", "yes that is right", "right on",
        "i guess", "i suppose so", "i suppose", "yeah sure", "sure does", "it sure does", "yes sir",
    ),
    "no": (
        "no", "nope", "nah", "no way", "not really", "not at all", "not always", "not quite", "not exactly",
        "never", "wrong", "that is wrong", "that is not right", "that is not correct", "that is not true",
        "incorrect", "false", "negative", "uh uh", "nuh uh", "i do not think so", "i do not believe so",
        "of course not", "absolutely not", "definitely not", "certainly not", "not necessarily",
        "it does not", "it is not", "they do not", "they are not", "it does not have to", "sometimes",
        "not", "no it does not", "you are wrong", "not right", "not true", "not correct", "i would not say so",
        "hardly", "no no", "not really no",
    ),
    "unknown": (
        "i do not know", "i dont know", "do not know", "not sure", "i am not sure", "i am not really sure",
        "maybe", "perhaps", "no idea", "i have no idea", "no clue", "i have no clue", "who knows",
        "hard to say", "i can not tell", "i can not say", "i could not say", "i do not remember",
        "it depends", "possibly", "i am unsure", "unsure", "not certain", "i am not certain", "beats me",
        "good question", "i do not really know", "i really do not know", "no idea at all", "i forget",
        *(SKIP := ("skip", "skip it", "skip this one", "skip that", "skip that one", "skip this question",
                   "skip this", "pass", "next question")), "kind of", "sort of", "mostly", "i can not say for sure", "not sure really",
    ),
}
"""Answer phrases on normalised text (contractions expanded: "don't" -> "do not")."""

SKIP_PHRASES = frozenset(SKIP)
"""The "don't know" phrases that ask to leave the question (`skips`): to a grouped question they
leave every part, where "I don't know" asks about each part on its own."""

FILLERS = ("um", "uh", "er", "erm", "hmm", "hm", "well", "oh", "ah", "so", "i mean", "like", "okay so", "ok so", "actually")
"""Words before the answer that carry nothing."""

ECHO = re.compile(
    r"^(?:(?:it|they|that|this|he|she|the \w+ block|the \w+ one)\s+)?"
    r"(?:(?:do|does|did|is|are|was|were|will|would|can|could|should|has|have)(?: not)?"
    r"|always|never|definitely|certainly|absolutely|really|indeed|sir|please|thanks|thank you|i think|"
    r"of course|at all|not at all|yes|no|right|correct|exactly|sure|not|so)"
    r"(?:\s+(?:not|at all|really|always|definitely|so|indeed|yes|no|please|thanks|of course|i think))*$"
)
"""A remainder that only restates the answer ("it doesn't", "yes it does", "not at all")."""

_CORRECTION_LEAD = ("but", "and", "actually", "instead", "rather", "i mean", "because")

_EMPTY_WORDS = frozenset((
    "it", "they", "them", "that", "this", "he", "she", "you", "i", "we", "the", "a", "an", "in", "on", "at", "of",
    "to", "for", "with", "do", "does", "did", "is", "are", "was", "were", "be", "has", "have", "go", "goes",
    "one",
))
"""Words that say nothing on their own after a yes or no: a remainder made of these only ("yes it",
"yes it in", "yeah it it", "yes it goes", often a recognizer's leftover of "yes it is") restates the
answer; a correction says what happens ("it goes the other way", "it moves closer", "it stays")."""

_TOKEN = re.compile(r"[A-Za-z0-9]+(?:['\u2019][A-Za-z]+)?")


@dataclass(frozen=True, slots=True)
class Answer:
    """A reply to a yes/no question."""

    kind: str
    """One of KINDS: 'yes', 'no', 'unknown', or 'none' (not an answer)."""
    correction: str | None = None
    """What the teacher added after the answer, in their words ('it moves closer'), or None."""
    text: str = ""
    """The reply as given."""


def skips(answer: "Answer") -> bool:
    """Whether a "don't know" answer asks to skip the question ("skip", "next question")."""
    if answer.kind != "unknown":
        return False
    words = " ".join(_words(answer.text)[0])
    return any(words == p or words.startswith(p + " ") for p in SKIP_PHRASES)


def _phrase_table() -> dict[tuple[str, ...], str]:
    table: dict[tuple[str, ...], str] = {}
    for kind, phrases in ANSWER_PHRASES.items():
        for phrase in phrases:
            key = tuple(phrase.split())
            if key in table and table[key] != kind:
                raise ValueError(f"answer phrase {phrase!r} is listed under {table[key]!r} and {kind!r}")
            table[key] = kind
    return table


_TABLE = _phrase_table()
_MAX_LEN = max(len(k) for k in _TABLE)
_FILLER_KEYS = sorted((tuple(f.split()) for f in FILLERS), key=len, reverse=True)


def _words(text: str) -> tuple[list[str], list[int]]:
    """Normalised words and, for each, the character offset just past its source token."""
    words: list[str] = []
    ends: list[int] = []
    for match in _TOKEN.finditer(text):
        raw = match.group(0).lower().replace("\u2019", "'")
        for word in expand(raw).split():
            words.append(word)
            ends.append(match.end())
    return words, ends


def interpret_answer(text: str) -> Answer:
    """Read `text` as a reply to a yes/no question (see the module docstring)."""
    words, ends = _words(text)
    i = 0
    while i < len(words):
        found = _match_at(text, words, ends, i)
        if found is not None:
            return found
        for key in _FILLER_KEYS:
            if tuple(words[i : i + len(key)]) == key:
                i += len(key)
                break
        else:
            break
    return Answer(kind="none", text=text)


def _match_at(text: str, words: list[str], ends: list[int], i: int) -> Answer | None:
    """The longest answer phrase starting at word i, with its correction, or None."""
    for n in range(min(_MAX_LEN, len(words) - i), 0, -1):
        kind = _TABLE.get(tuple(words[i : i + n]))
        if kind is None:
            continue
        # "it is red" is a statement, not "it is" = yes: the pronoun-verb echoes count only alone,
        # before a restatement, or closed by punctuation ("it doesn't, it moves closer").
        rest_words = words[i + n :]
        offset = ends[i + n - 1]
        if (kind in ("yes", "no") and words[i] in ("it", "they") and rest_words
                and not ECHO.match(" ".join(rest_words)) and not re.match(r"\s*[,.;:!\-]", text[offset:])):
            continue
        restates = n >= 2 and words[i + n - 1] == "not" and words[i + n - 2] in ("does", "do", "is", "are")
        return Answer(kind=kind, correction=_correction(text, offset, rest_words, restates), text=text)
    return None


def _correction(text: str, offset: int, rest_words: list[str], restates: bool = False) -> str | None:
    """The words after the answer phrase (from `offset` in `text`), unless they only restate it.

    After a negated echo ("no it doesn't stay still, it moves") the first clause restates
    the question and only what follows the clause boundary is the correction.
    """
    rest = " ".join(rest_words)
    if not rest or ECHO.match(rest) or all(w in _EMPTY_WORDS for w in rest_words):
        return None
    tail = text[offset:].strip()
    if restates and not re.match(r"[,.;:!\-]", tail):
        boundary = re.search(r"[,.;:!]|\bbut\b", tail)
        if boundary is None:
            return None
        tail = tail[boundary.start():]
    # Strip leading punctuation, a repeated answer word and a connective: "no, but it moves" -> "it moves".
    changed = True
    while changed and tail:
        changed = False
        stripped = tail.lstrip(" ,.;:!-\u2014").strip()
        if stripped != tail:
            tail, changed = stripped, True
        lowered = tail.lower()
        for lead in (*_CORRECTION_LEAD, "no", "nope", "yes", "yeah", "it does not", "it doesn't", "it does"):
            if lowered == lead or re.match(rf"{re.escape(lead)}\b[\s,.;:!-]", lowered):
                rest_after = tail[len(lead):]
                if lead.startswith("it do") and not re.match(r"\s*[,.;:!-]", rest_after):
                    continue  # "it doesn't stay" is the content, not an echo to strip
                tail, changed = rest_after, True
                break
    tail = tail.strip(" ,.;:!?-\u2014")
    if not tail or ECHO.match(" ".join(_words(tail)[0])):
        return None
    again = interpret_answer(tail)
    if again.kind in ("yes", "no", "unknown") and again.correction is None:
        return None  # only the answer again, in other words: "no, that's wrong", "yes, of course"
    return tail
