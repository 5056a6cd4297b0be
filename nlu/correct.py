"""A person's correction of a misheard request: "no, I said around the green block".

When the agent asks "Did you say: move the red block along the green block?", or takes the
request as heard and asks to be shown what "along" means, a person says what was wrong, not the
whole request again: "no, I said around the green block", "no, the red block", "I said around".
``correction_fragment`` finds the restated part behind the marker ("no", "no I said", "I meant");
``splice`` puts it in place of the part of the misheard request it restates: the stretch of the
heard words that is closest to the fragment (a colour for a colour, a path for a path costs less
than any other change), among the results that still read as a request with its blocks and path.
A fragment that is a whole request on its own replaces the heard one.

``correction_sentences`` are the sentences of the grammar a correction is decoded with
(nlu.grammar.Grammars.correction): the markers before path phrases with a block, before the
blocks alone, and before whole requests.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any

from nlu import lexicon as lx

MARKERS: tuple[str, ...] = (
    "no no i said", "no i said", "no i meant", "no i mean", "no it's", "no it is", "i said", "i meant", "no no",
    "nope", "no",
)
"""How a correction opens, longest first ("no, I said ...")."""

_CLASS: dict[str, str] = {}
for _table, _name in ((lx.COLOURS, "colour"), (lx.PATHS, "path"), (lx.DIRECTIONS, "direction"),
                      (lx.MANNERS, "manner"), (lx.NOUNS, "noun")):
    for _e in _table:
        for _p in _e.phrases:
            for _w in _p.split():
                _CLASS.setdefault(_w, _name)
for _w in ("the", "a", "an", "to", "of", "it", "that", "this"):
    _CLASS.pop(_w, None)


def word_class(word: str) -> str | None:
    """'colour', 'path', 'direction', 'manner' or 'noun' for a lexicon word, else None."""
    return _CLASS.get(word)


def words_of(text: str) -> list[str]:
    """The words of a transcript or a typed line, lower case (what a correction and a question about
    one word are matched on: nlu.slot)."""
    return re.findall(r"[a-z']+", text.lower())


def correction_fragment(text: str) -> str | None:
    """The restated part of a correction ("no, I said around the green block" -> "around the
    green block"), or None when `text` opens with no correction marker or nothing follows it."""
    words = words_of(text)
    for marker in MARKERS:
        m = marker.split()
        if words[:len(m)] == m and len(words) > len(m):
            rest = words[len(m):]
            while rest and rest[0] in ("no", "i", "said", "meant"):
                rest = rest[1:]
            return " ".join(rest) or None
    return None


def _cost(a: Sequence[str], b: Sequence[str]) -> float:
    """Word edit distance; a word for another of the same class (colour for colour) costs 0.5."""
    prev = [float(j) for j in range(len(b) + 1)]
    for i in range(1, len(a) + 1):
        cur = [float(i)] + [0.0] * len(b)
        for j in range(1, len(b) + 1):
            if a[i - 1] == b[j - 1]:
                sub = 0.0
            elif word_class(a[i - 1]) is not None and word_class(a[i - 1]) == word_class(b[j - 1]):
                sub = 0.5
            else:
                sub = 1.0
            cur[j] = min(prev[j] + 1.0, cur[j - 1] + 1.0, prev[j - 1] + sub)
        prev = cur
    return prev[-1]


def _filled(parsed: Any) -> int | None:
    """How many of a request's theme, path and landmark its parse has (None: not a request, or one
    with words the lexicon lacks)."""
    if type(parsed).__name__ != "Request":
        return None
    p = parsed.predicate
    if tuple(p.unknown_words):
        return None
    return sum(x is not None for x in (p.theme, p.path, p.landmark))


def splice(heard: str, fragment: str, parse: Callable[[str, str], Any],
           confidence: Callable[[int], float] | None = None) -> str | None:
    """The request `heard` with `fragment` in place of the stretch it restates, or None when no
    placing reads as a request. `parse(text, expects)` is nlu.parse's; `confidence(i)`: how sure
    the recognizer was of heard word i. Among the readings with the most of theme, path and
    landmark, the one with no word said twice in a row, then the cheapest change, then the one
    replacing the least sure words, then the longest stretch replaced."""
    f = words_of(fragment)
    if not f:
        return None
    whole = " ".join(f)
    if any(w in lx.VERB_FORMS for w in f):  # a request said again, verb and all: it replaces the heard one
        n_whole = _filled(parse(whole, "utterance"))
        return whole if n_whole is not None and n_whole >= 2 else None
    if not any(word_class(w) in ("colour", "path", "direction", "manner") for w in f):
        return None  # "no, the one": nothing that says which block or which way
    x = words_of(heard)
    n_heard = _filled(parse(" ".join(x), "utterance")) or 0
    spans = sorted((_cost(x[i:j], f), j - i, i, j) for i in range(len(x) + 1) for j in range(i, len(x) + 1)
                   if x[:i] + f + x[j:] != x)
    if not spans:
        return None
    least = spans[0][0]
    best: tuple | None = None
    for cost, _, i, j in [s for s in spans if s[0] <= least + 2][:30]:
        cand = x[:i] + f + x[j:]
        n = _filled(parse(" ".join(cand), "utterance"))
        if n is None or n < max(n_heard, 2):
            continue
        sure = sum(confidence(k) for k in range(i, j) if word_class(x[k]) is not None) if confidence else 0.0
        if any(word_class(a) == word_class(b) == "colour" for a, b in zip(cand, cand[1:])):
            continue  # "yellow green block": two blocks in one
        twice = sum(a == b for a, b in zip(cand, cand[1:]))  # "block block": a stretch left over
        key = (-n, twice, cost, sure, i - j)
        if best is None or key < best[0]:
            best = (key, cand)
    return " ".join(best[1]) if best is not None else None


def correction_sentences(colours: Sequence[str]) -> tuple[str, ...]:
    """The sentences of a correction of a request about blocks of `colours` (phrases as said):
    a marker ("no i said", "no", "i meant"...) before a path phrase with a block ("around the
    green block"), before a block alone ("the red block", "the red one"), and, with the
    caller's request sentences, before a whole request."""
    colours = [c for c in colours if c] or [p for e in lx.COLOURS for p in e.phrases]
    markers = [m for m in MARKERS if m not in ("no no i said", "no it's", "no it is")]
    out: list[str] = []
    k = 0
    for e in lx.PATHS:
        for phrase in e.phrases:
            c = colours[k % len(colours)]
            noun = "block" if k % 2 == 0 else "one"
            out.append(f"{markers[k % len(markers)]} {phrase} the {c} {noun}")
            out.append(f"{markers[(k + 3) % len(markers)]} {phrase}")
            k += 1
    for c in colours:
        for noun in ("block", "one"):
            for m in ("no i said", "no", "i said", "no i meant"):
                out.append(f"{m} the {c} {noun}")
    return tuple(dict.fromkeys(out))
