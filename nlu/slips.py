"""Typing slips: which known word a typed word that the lexicon lacks was meant to be ('teh' ->
'the', 'aroudn' -> 'around'), by the weighted cost of the slips between them. Understanding,
not wording: nlg.replies says the guess ("Did you mean ...?")."""

from __future__ import annotations

import functools
from collections.abc import Iterable

from nlu import lexicon as lx


@functools.lru_cache(maxsize=1)
def _vocabulary() -> frozenset[str]:
    return frozenset(w for w in lx.all_words() if len(w) > 1 and w.isalpha())


SLIP_COST = {"swap": 0.8, "missing": 0.9, "extra": 0.9, "changed": 1.0}
"""What each typing slip costs: two letters swapped is the commonest slip, then a letter left
out or typed twice, then a wrong letter ('teh' is 'the' sooner than 'ten')."""


def slip_cost(a: str, b: str, limit: float) -> float:
    """The cost of the typing slips from a to b (SLIP_COST; the optimal string alignment
    distance with those weights), or more than `limit` once it is over `limit`."""
    if abs(len(a) - len(b)) * SLIP_COST["missing"] > limit:
        return limit + 1
    c = SLIP_COST
    prev2: list[float] = []
    prev = [j * c["missing"] for j in range(len(b) + 1)]
    for i in range(1, len(a) + 1):
        row = [i * c["extra"]] + [0.0] * len(b)
        for j in range(1, len(b) + 1):
            row[j] = min(prev[j] + c["extra"], row[j - 1] + c["missing"],
                         prev[j - 1] + (c["changed"] if a[i - 1] != b[j - 1] else 0.0))
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                row[j] = min(row[j], prev2[j - 2] + c["swap"])
        if min(row) > limit:
            return limit + 1
        prev2, prev = prev, row
    return prev[-1]


def looks_like(word: str, vocabulary: Iterable[str] | None = None) -> str | None:
    """The one known word that `word` is a typing slip of ('teh' -> 'the', 'aroudn' ->
    'around'): slips costing at most 1 (SLIP_COST) for words up to 5 letters, 2 for longer
    ones; None when there is none, or more than one is as close. `vocabulary`: the known words
    (default: the lexicon's words of two letters or more)."""
    word = word.lower()
    if len(word) < 3 or not word.isalpha():
        return None
    limit = 1.0 if len(word) <= 5 else 2.0
    known = _vocabulary() if vocabulary is None else vocabulary
    scored = [(d, w) for w in known if (d := slip_cost(word, w, limit)) <= limit + 1e-9]
    if not scored:
        return None
    best = min(d for d, _ in scored)
    closest = [w for d, w in scored if abs(d - best) < 1e-9]
    return closest[0] if len(closest) == 1 else None
