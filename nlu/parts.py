"""Which parts of a grouped question a person says are wrong: "the second", "2 and 3",
"the first two", "the last one", "all of them", "none", or words that name one part only
("the distance" when one part is about the distance)."""

from __future__ import annotations

import re
from collections.abc import Sequence

_NUMBERS = {"one": 1, "two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "first": 1, "second": 2,
            "third": 3, "fourth": 4, "fifth": 5, "sixth": 6, "1st": 1, "2nd": 2, "3rd": 3, "4th": 4}

_HEARD_AS = {"for": 4, "fore": 4, "to": 2, "too": 2, "won": 1, "tree": 3, "sex": 6}
"""Number words as a speech recogniser may write them: in a short answer to "which part is
wrong?", "the for" is the fourth part."""

_ALL = ("all of them", "all", "every one", "everything", "each of them", "both")
_NONE = ("none", "none of them", "nothing", "no part", "it is all right", "all right", "all correct")

_NONE_RIGHT = re.compile(r"\b(?:none|nothing|no part|neither)\b.*\b(?:right|correct|true|fine|ok|okay|good)\b")
"""What a person says when every part is wrong ("none of them are right"), not none."""

_ALL_BUT = re.compile(r"^(?:it is |it's |they are )?(?:all|every one|everything|all of them)\s+(?:but|except|apart from|"
                      r"other than|besides)\s+(.+)$")
"""'all but the first': the parts after it are the right ones."""

_SKIP = frozenset("""a an the is are was it its it's of to from and or but not no yes that this part parts one
ones wrong right block blocks always at end start does do i think so about same as than with be
""".split())


_NUMBER_BEFORE = frozenset(("part", "number", "numbers", "and", "or", "just", "only", "is", "then", "maybe"))
"""Words after which "one" is the number ("one and three", "part one", "three and one"); after
others ("the first one", "that one", "the distance one") it is a pronoun."""


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9']+", text.lower())


def parse_parts(text: str, parts: Sequence[str]) -> set[int] | None:
    """The 0-based indices of the parts named as wrong, set() for "none", or None when the
    text names no part (the caller then asks again or goes through the parts one by one)."""
    n = len(parts)
    norm = " ".join(_words(text))
    if _NONE_RIGHT.search(norm):  # "none of them is right": every part is wrong
        return set(range(n))
    if norm.startswith(("not ", "but not ")):  # "not the first": which ones, then? ask part by part
        return None
    but = _ALL_BUT.match(norm)
    if but:  # "all but the first", "everything except 2 and 3": the others are wrong
        kept = parse_parts(but.group(1), parts)
        if kept is not None and len(kept) < n:
            return set(range(n)) - kept
    if any(re.search(rf"\b{re.escape(w)}\b", norm) for w in _NONE):
        return set()
    words = norm.split()
    if len(words) <= 3:
        words = [str(_HEARD_AS[w]) if w in _HEARD_AS else w for w in words]
    found: set[int] = set()
    ordinals = ("first", "second", "third", "fourth", "fifth", "sixth")
    k = 0
    while k < len(words):
        w, nxt = words[k], (words[k + 1] if k + 1 < len(words) else "")
        count = _NUMBERS.get(nxt) if nxt not in ordinals else None
        if w in ("first", "last") and count:  # "the first two", "the last two": a count
            found.update(range(min(count, n)) if w == "first" else range(max(n - count, 0), n))
            k += 2
            continue
        if w == "last":
            found.add(n - 1)
        elif w.isdigit() and 1 <= int(w) <= n:
            found.add(int(w) - 1)
        elif w == "one" and k and words[k - 1] not in _NUMBER_BEFORE:
            pass  # "the last one", "that one", "the distance one": a pronoun, not the number
        elif w in _NUMBERS and _NUMBERS[w] <= n:
            found.add(_NUMBERS[w] - 1)
        k += 1
    if found:
        return found
    if any(re.search(rf"\b{re.escape(w)}\b", norm) for w in _ALL):
        return set(range(n))
    # words that name one part only ("the distance", "it doesn't keep moving")
    where = naming_words(parts)
    hits = {where[w.rstrip("s")] for w in words if w.rstrip("s") in where}
    return hits or None


def naming_words(parts: Sequence[str]) -> dict[str, int]:
    """The words (a final s dropped) that name one part only, each with that part's 0-based
    index: what an answer may say instead of a number ("the distance one")."""
    where: dict[str, set[int]] = {}
    for k, part in enumerate(parts):
        for w in _words(part):
            if w not in _SKIP and len(w) > 2:
                where.setdefault(w.rstrip("s"), set()).add(k)
    return {w: next(iter(ks)) for w, ks in where.items() if len(ks) == 1}
