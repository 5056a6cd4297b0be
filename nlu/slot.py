"""One word that keeps being misheard: asked about alone, among the words the agent heard.

When a person has said no to "Did you say: move the red block along the green block?" (or put
it right, and the correction was misheard too), a person who listens asks about the one word
in doubt, offering what they heard: "Sorry, I keep mishearing one word: move the red block ...
the green block. Did you say along, below or around?". The answer is one word, decoded with a
grammar of just those candidates (nlu.grammar.Grammars.slot), which is a far smaller search
space than the whole request grammar; the request then goes on with the chosen word.

The candidates come from data only: the hearings of the request (Vosk's n-best readings, the
earlier hearings turned down, the corrections as spliced), weighted by how likely each was
heard, and the words the recognizer is known to hear in place of them (nlu.heard_as, learned
from the tuning audio: "along" is how "around" is often heard). A value the person turned down
in a hearing that differed from the question's frame in that slot alone is left out.

The slots are a request's path and its two blocks (theme: the first colour, landmark: the
second). ``ask`` picks the slot the hearings disagree on most (the smallest share on its most
heard value), the frame (the most likely hearing with that slot), and 2-4 candidates.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

from nlu import lexicon as lx
from nlu.correct import words_of

SLOTS = ("path", "theme", "landmark")
"""The slots a question may be about."""

MAX_CANDIDATES = 4
"""At most this many words are offered (a person keeps three or four in mind)."""

NONE_PHRASES = ("none of those", "none of them", "neither", "none", "no", "not those", "something else")
"""How a person says the word was none of those offered."""

_PATH_BY_WORDS = sorted(((tuple(p.split()), e.id) for e in lx.PATHS for p in e.phrases), key=lambda x: -len(x[0]))
_COLOUR_OF = {p: e.id for e in lx.COLOURS for p in e.phrases if " " not in p}


def slots_of(text: str) -> dict[str, tuple[str, str, int, int]]:
    """The slots of a request as words: slot -> (canonical id, phrase as said, start, end word index).
    The path is the first lexicon path phrase (longest first); the theme the first colour, the landmark
    the second; "the red block along the green one" -> path along (3, 4), theme red (1, 2), landmark
    green (5, 6)."""
    w = words_of(text)
    out: dict[str, tuple[str, str, int, int]] = {}
    colours = [(i, _COLOUR_OF[x]) for i, x in enumerate(w) if x in _COLOUR_OF]
    for name, (i, cid) in zip(("theme", "landmark"), colours):
        out[name] = (cid, w[i], i, i + 1)
    for i in range(len(w)):
        for words, pid in _PATH_BY_WORDS:
            if tuple(w[i:i + len(words)]) == words:
                out["path"] = (pid, " ".join(words), i, i + len(words))
                break
        if "path" in out:
            break
    return out


@dataclass(frozen=True, slots=True)
class Hearing:
    """One reading of the request: its words, how likely (a share), and whether the person turned
    it down ("no" to "Did you say: ...?")."""

    text: str
    weight: float
    rejected: bool = False


@dataclass(frozen=True, slots=True)
class SlotQuestion:
    """A question about one slot of a request."""

    slot: str
    """'path', 'theme' or 'landmark'."""
    frame: str
    """The request as heard, the slot's words included (what the answer is put into)."""
    span: tuple[int, int]
    """The slot's words in the frame (word indices)."""
    candidates: tuple[str, ...]
    """The phrases offered, most heard first ("along", "below", "around")."""
    weights: tuple[float, ...]
    """How much the hearings speak for each candidate (the prior of the answer)."""

    @property
    def before_after(self) -> tuple[str, str]:
        w = words_of(self.frame)
        return " ".join(w[:self.span[0]]), " ".join(w[self.span[1]:])

    def filled(self, phrase: str) -> str:
        """The frame with `phrase` in the slot."""
        a, b = self.before_after
        return " ".join(x for x in (a, phrase, b) if x)

    def without(self, phrase: str) -> "SlotQuestion | None":
        """The question with `phrase` turned down: None when fewer than one candidate is left."""
        keep = [(c, p) for c, p in zip(self.candidates, self.weights) if c != phrase]
        if not keep:
            return None
        return SlotQuestion(self.slot, self.frame, self.span, tuple(c for c, _ in keep), tuple(p for _, p in keep))


def _listed(words: Sequence[str]) -> str:
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def question_text(q: SlotQuestion, again: bool = False) -> str:
    """What the agent says: "Sorry, I keep mishearing one word: move the red block ... the green
    block. Did you say along, below or around?"; asked again: "Please say just one word: along,
    below or around."."""
    if again:
        return f"Please say just one word: {_listed(list(q.candidates))}."
    a, b = q.before_after
    frame = " ".join(x for x in (a, "...", b) if x)
    return f"Sorry, I keep mishearing one word: {frame}. Did you say {_listed(list(q.candidates))}?"


def _said_for(heard: str, kind: str, table: Mapping) -> list[str]:
    """The phrases of class `kind` that the recognizer is known to hear as `heard` (nlu.heard_as)."""
    out = []
    for said in table.get(tuple(heard.split()), ()):
        for k in range(len(said)):
            for n in range(len(said) - k, 0, -1):
                phrase = " ".join(said[k:k + n])
                if (kind == "path" and phrase in lx.PATH_PHRASES) or (kind != "path" and phrase in _COLOUR_OF):
                    out.append(phrase)
                    break
    return out


def ask(hearings: Iterable[Hearing], heard_as: Mapping | None = None, colours: Sequence[str] = (),
        skip: Sequence[str] = ()) -> SlotQuestion | None:
    """The question about the slot the hearings disagree on, or None when there is nothing to ask
    (no hearing with a path and a block, or no candidate left; with one, the caller asks "Did you
    say: <the frame with it>?"). `colours`: the blocks on
    the table (a block that is not there is not offered); `heard_as`: heard -> said phrases
    (default nlu.heard_as.HEARD_AS); `skip`: slots settled already (asked about)."""
    if heard_as is None:
        from nlu.heard_as import HEARD_AS as heard_as
    hs = [h for h in hearings if h.text and h.weight > 0]
    read = [(h, slots_of(h.text)) for h in hs]
    read = [(h, s) for h, s in read if "path" in s and "theme" in s]
    if not read:
        return None
    total = sum(h.weight for h, _ in read)
    on_table = {c for c in colours if c}
    best: tuple | None = None
    for slot in (x for x in SLOTS if x not in skip):
        votes: dict[str, float] = {}
        phrase_of: dict[str, str] = {}
        for h, s in read:
            if slot in s:
                cid, phrase = s[slot][:2]
                votes[cid] = votes.get(cid, 0.0) + h.weight
                phrase_of.setdefault(cid, phrase)
        if not votes:
            continue
        top = max(votes.values()) / total
        if best is None or top < best[0]:
            best = (top, slot, votes, phrase_of)
    if best is None:
        return None
    _, slot, votes, phrase_of = best
    # the frame: the most likely hearing that has the slot, the one asked about first on a tie
    frame_h, frame_s = max(((h, s) for h, s in read if slot in s), key=lambda x: x[0].weight)
    # a value turned down in a hearing that differs from the frame in this slot alone is out
    out: set[str] = set()
    for h, s in read:
        if h.rejected and slot in s and all(s.get(o, (None,))[0] == frame_s.get(o, (None,))[0]
                                            for o in SLOTS if o != slot):
            out.add(s[slot][0])
    weights = dict(votes)
    for cid in list(votes):  # what these hearings are known to be heard for
        for said in _said_for(phrase_of[cid], slot, heard_as):
            sid = lx.PATH_PHRASES.get(said) if slot == "path" else _COLOUR_OF.get(said)
            if sid is not None:
                weights[sid] = weights.get(sid, 0.0) + 0.5 * votes[cid]
                phrase_of.setdefault(sid, said)
    if slot != "path" and on_table:
        weights = {c: p for c, p in weights.items() if c in on_table}
    if slot == "landmark" and "theme" in frame_s:
        weights.pop(frame_s["theme"][0], None)
    if slot == "theme" and "landmark" in frame_s:
        weights.pop(frame_s["landmark"][0], None)
    ranked = sorted((c for c in weights if c not in out), key=lambda c: -weights[c])[:MAX_CANDIDATES]
    if not ranked:
        return None
    return SlotQuestion(slot, frame_h.text, frame_s[slot][2:4], tuple(phrase_of[c] for c in ranked),
                        tuple(weights[c] for c in ranked))


def read_answer(alternatives: Sequence[tuple[str, float]], q: SlotQuestion) -> tuple[str | None, float]:
    """The answer in Vosk's n-best (text, posterior) of a reply to `q`: (the candidate said, its
    share) or ("none", share) for none of those, (None, 0) when no reading holds either."""
    share: dict[str, float] = {}
    for text, p in alternatives:
        t = " ".join(x for x in words_of(text) if x != "unk")
        t = re.sub(r"^i said ", "", t).strip()
        key = "none" if t in NONE_PHRASES else next((c for c in q.candidates if t == c), None)
        if key is None:
            key = next((c for c in q.candidates if re.search(rf"\b{re.escape(c)}\b", t)), None)
        if key is not None:
            share[key] = share.get(key, 0.0) + p
    if not share:
        return None, 0.0
    s = sum(share.values())
    key = max(share, key=share.get)
    return key, share[key] / s if s > 0 else 0.0
