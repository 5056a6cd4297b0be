"""Normalising typed and recognised text before it is matched against the lexicon and the answer tables (pure)."""

from __future__ import annotations

import re
from collections.abc import Mapping

CONTRACTIONS: Mapping[str, str] = {
    "n't": " not", "won't": "will not", "can't": "can not", "cannot": "can not", "shan't": "shall not",
    "ain't": "is not", "i'm": "i am", "'re": " are", "'ve": " have", "'ll": " will", "'d": " would",
    "let's": "let us", "that's": "that is", "it's": "it is", "what's": "what is", "there's": "there is",
    "here's": "here is", "he's": "he is", "she's": "she is", "who's": "who is", "how's": "how is",
    "dunno": "do not know", "gonna": "going to", "wanna": "want to", "kinda": "kind of",
}
"""Contractions expanded by `normalise` (the apostrophe forms of ASR and typed text)."""

_WORD = re.compile(r"[a-z0-9]+(?:['\u2019][a-z]+)?|[a-z]+-[a-z]+")


def normalise(text: str) -> str:
    """Lower case, curly quotes straightened, contractions expanded, punctuation dropped.

    "That's enough questions!" -> "that is enough questions"; "I don't know" -> "i do not know".
    """
    words = []
    for raw in _WORD.findall(text.lower().replace("\u2019", "'")):
        words.append(expand(raw))
    return " ".join(" ".join(words).split())


def expand(word: str) -> str:
    """One lower-case word with its contraction expanded ("don't" -> "do not")."""
    if word in CONTRACTIONS:
        return CONTRACTIONS[word]
    if word.endswith("n't"):
        stem = word[:-3]
        return {"ca": "can", "wo": "will", "sha": "shall"}.get(stem, stem) + " not"
    for suffix in ("'re", "'ve", "'ll", "'d", "'m"):
        if word.endswith(suffix):
            return word[: -len(suffix)] + {"'m": " am"}.get(suffix, CONTRACTIONS.get(suffix, ""))
    if word.endswith("'s"):
        return word[:-2]
    return word
