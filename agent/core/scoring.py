"""Implication between patterns, the question queue and its pruning (DESIGN.md section 3).

Precedence is computed, not listed: p1 implies p2 when every qualitative sequence on
which p1 holds also satisfies p2. Sequences are enumerated exhaustively over the
feature's alphabet (lengths 2 to 4, or 2 to 3 for large alphabets), which is enough
for the five templates: each looks at the first, the last, all, or consecutive values.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from agent.core import features as F
from agent.core.concepts import VALUE_TEMPLATES, Concept, Pattern
from agent.core.implication import corpus_implies
from agent.core.patterns import Mined, compare, domain_of, learn_params

DEFAULT_THRESHOLD = 0.6
"""Patterns with q above this are candidates (the paper's confidence threshold t): a pattern
"gets enqueued at all" only then. Which candidates are asked is decided by the contrasts
(QuestionQueue); 0.4 lets "it ends close to the green block" (q = 0.5) be one."""


@functools.lru_cache(maxsize=None)
def _universe(n_values: int) -> tuple[np.ndarray, np.ndarray]:
    """All sequences of length 2..L over n_values codes, padded: (codes, lengths)."""
    max_len = 4 if n_values <= 5 else 3
    seqs, lens = [], []
    for length in range(2, max_len + 1):
        for combo in itertools.product(range(n_values), repeat=length):
            seqs.append(list(combo) + [combo[-1]] * (max_len - length))
            lens.append(length)
    return np.asarray(seqs, dtype=int), np.asarray(lens, dtype=int)


@functools.lru_cache(maxsize=100_000)
def truth_table(p: Pattern) -> np.ndarray:
    """Whether p holds on each sequence of the universe of its feature, shape (n_seqs,)."""
    feature = F.FEATURES[p.feature]
    seqs, lens = _universe(len(feature.alphabet))
    first = seqs[:, 0]
    last = seqs[np.arange(seqs.shape[0]), lens - 1]
    if p.template in VALUE_TEMPLATES:
        dom = np.zeros(len(feature.alphabet), dtype=bool)
        dom[list(domain_of(feature, p.op, p.value))] = True
        if p.template == "initial":
            return dom[first]
        if p.template == "final":
            return dom[last]
        return dom[seqs].all(axis=1)  # padding repeats the last value, so it is neutral
    if p.template == "start_end":
        return compare(p.op, first, last)
    pairs = compare(p.op, seqs[:, :-1], seqs[:, 1:])
    valid = np.arange(seqs.shape[1] - 1)[None, :] < (lens - 1)[:, None]
    return np.where(valid, pairs, True).all(axis=1)


@functools.lru_cache(maxsize=200_000)
def implies(p1: Pattern, p2: Pattern) -> bool:
    """Whether p1 implies p2: exactly over sequences for one feature and binding,
    on the generated corpus of agent.core.implication across features and bindings."""
    if p1 == p2:
        return True
    if p1.feature == p2.feature and tuple(p1.roles) == tuple(p2.roles):
        t1, t2 = truth_table(p1), truth_table(p2)
        return bool(np.all(~t1 | t2))
    return corpus_implies(p1, p2, learn_params())


def exclusive(p1: Pattern, p2: Pattern) -> bool:
    """Whether p1 and p2 of one feature and binding hold together on no sequence ("stays on the
    same side the whole time" and "ends up on a different side"): a person cannot say yes to both,
    though each held on a demonstration with noise."""
    if p1.feature != p2.feature or tuple(p1.roles) != tuple(p2.roles):
        return False
    return not bool(np.any(truth_table(p1) & truth_table(p2)))


def jointly_imply(p1: Pattern, p2: Pattern, p3: Pattern) -> bool:
    """Whether p1 and p2 together imply p3, all three of one feature and binding (exactly, over
    its sequences): once p3 is known false, p1 and p2 cannot both hold ("ends no closer" and
    "ends at a different distance" after "ends farther" was turned down)."""
    if not (p1.feature == p2.feature == p3.feature and tuple(p1.roles) == tuple(p2.roles) == tuple(p3.roles)):
        return False
    return bool(np.all(~(truth_table(p1) & truth_table(p2)) | truth_table(p3)))


def equivalent(p1: Pattern, p2: Pattern) -> bool:
    return implies(p1, p2) and implies(p2, p1)


def is_tautology(p: Pattern) -> bool:
    """A pattern that admits every sequence says nothing and is never asked."""
    return bool(truth_table(p).all())


def strictly_precedes(p1: Pattern, p2: Pattern) -> bool:
    """p1 comes before p2: p1 implies p2 and not the other way round."""
    return implies(p1, p2) and not implies(p2, p1)


DURATIVE = ("always", "step")
"""Templates judged on every frame: asked before the punctual ones (initial, final,
start_end), which rest on one or two frames per demonstration. No punctual pattern
implies a durative one, so this tiering never contradicts precedence."""


def _rank(m: Mined) -> tuple:
    # ties go to the feature types listed first in the registry (the paper's own: mos,
    # cardir, qdc, QTC) before the ones added since (move_dir, turn, align)
    return (m.pattern.template not in DURATIVE, -round(m.q, 9), F.FEATURES.names().index(m.pattern.feature),
            -m.observations, m.pattern.key)


def order(items: Sequence[Mined]) -> list[Mined]:
    """Queue order: durative patterns first, then by q (then the registry order of
    feature types, then evidence, then key),
    except that a pattern is never asked after one it implies (the more specific
    question comes first)."""
    ranked = sorted(items, key=_rank)
    out: list[Mined] = []
    left = list(ranked)
    while left:
        for i, m in enumerate(left):
            if not any(strictly_precedes(o.pattern, m.pattern) for o in left if o is not m):
                out.append(left.pop(i))
                break
        else:  # unreachable for a strict partial order; keep the rank order anyway
            out.append(left.pop(0))
    return out


def canonical_key(p: Pattern, roles: Sequence[str]) -> tuple:
    """Which of several equivalent patterns to keep: roles in request order, the
    earlier feature type of the registry, the simpler template."""
    order_of = {r: i for i, r in enumerate(roles)}
    names = F.FEATURES.names()
    from agent.core.concepts import TEMPLATES
    return ([order_of.get(r, len(order_of)) for r in p.roles], names.index(p.feature),
            TEMPLATES.index(p.template), p.key)


def distinct(items: Sequence[Mined], roles: Sequence[str]) -> list[Mined]:
    """One pattern per equivalence class (patterns implying each other are one)."""
    kept: list[Mined] = []
    for m in sorted(items, key=lambda m: canonical_key(m.pattern, roles)):
        if not any(equivalent(k.pattern, m.pattern) for k in kept):
            kept.append(m)
    return kept


GROUP_MAX = 4
"""At most this many patterns in one grouped question: a person can judge that many at once."""


@dataclass
class QuestionQueue:
    """The patterns still to ask about, and what the teacher has said so far.

    After yes to p, everything p implies is dropped (now trivially true) and everything that
    cannot hold with p (now known false); after no to p, everything that implies p is dropped
    (now known false); "don't know" drops p.

    With `signatures` (agent.core.contrast), a pattern is asked only when its answer changes
    what the agent does: it held on the demonstrations (`shown`) and fails on some contrast
    (an alternative trajectory that was not shown) which no confirmed pattern rules out yet.
    A yes rules those contrasts out; a no rules nothing out (another pattern may still tell
    them apart); a pattern that fails only on contrasts already ruled out is moot (dropped,
    never asked). The patterns that decide something are asked in the queue's order, what a
    person judges at a glance (FeatureType.glance) before what needs a close look.
    """

    open: list[Mined]
    """Patterns still to ask, in the paper's order (durative first, by q, specific first)."""
    confirmed: list[Mined] = field(default_factory=list)
    rejected: list[Mined] = field(default_factory=list)
    skipped: list[Mined] = field(default_factory=list)
    implied: list[Mined] = field(default_factory=list)
    """Patterns dropped because a confirmed pattern implies them (true, never asked)."""
    moot: list[Mined] = field(default_factory=list)
    """Patterns dropped because their answer would change nothing the agent does."""
    signatures: Mapping[Pattern, np.ndarray] | None = None
    """Per pattern, on which contrasts it fails (bool array); None: every pattern decides and
    the queue is asked in its order (the paper's queue)."""
    shown: Mapping[Pattern, bool] | None = None
    """Per pattern, whether it held on every demonstration (as recognition judges it)."""
    ruled_out: np.ndarray | None = None
    """Contrasts that a confirmed pattern rules out (bool array)."""
    firm: Mapping[Pattern, bool] | None = None
    """Per pattern, whether every key frame of every demonstration kept it (durative patterns:
    the demonstration itself broke it nowhere), read with the features' length thresholds as
    they are and RECOGNITION_MARGIN larger or smaller (agent.core.learner: a pattern that holds
    only by a hair's breadth of a distance band is no firmer evidence than one broken on a key
    frame; on the 40 development recordings this took the lessons from median 3.5 to 3 questions,
    mean 3.9 to 3.5, with recognition among known concepts 0.92/0.05). One that held only within recognition's
    tolerance is weak evidence: on the 40 real development recordings a truthful teacher said
    yes to 2 of 11 such questions, against 342 of 408 for durative patterns kept on every key
    frame (bench/teach.py's lessons: the patterns that decided something at each lesson's start),
    and in a grouped question such a part makes the whole question a no and costs a "which part
    is wrong?". It is not asked: it stays a soft preference (`unasked`, the concept's
    `preferred`). Asking it last and never in one question with firm ones was tried: more
    questions (7 in two typed toward lessons) and no better recognition."""
    followup: list[Pattern] = field(default_factory=list)
    """Parts of a grouped question the teacher said was wrong somewhere, without saying
    where: asked one by one next."""
    n_asked: int = 0
    """Questions put to the teacher so far (a grouped question, and its follow-up "which
    part is wrong?", count once each)."""

    @classmethod
    def build(
        cls,
        mined: Iterable[Mined],
        threshold: float = DEFAULT_THRESHOLD,
        known: Iterable[Pattern] = (),
        known_false: Iterable[Pattern] = (),
        signatures: Mapping[Pattern, np.ndarray] | None = None,
        shown: Mapping[Pattern, bool] | None = None,
        firm: Mapping[Pattern, bool] | None = None,
    ) -> "QuestionQueue":
        """The queue of patterns with q above `threshold`, minus tautologies and what
        `known` patterns (a parent concept's) imply or `known_false` ones refute."""
        known = list(known)
        known_false = list(known_false)
        mined = list(mined)
        roles = list(dict.fromkeys(r for m in mined for r in m.pattern.roles))
        keep = [
            m for m in mined
            if m.q > threshold
            and not is_tautology(m.pattern)
            and not any(implies(k, m.pattern) for k in known)
            and not any(implies(m.pattern, k) for k in known_false)
        ]
        queue = cls(open=order(distinct(keep, roles)), signatures=signatures, shown=shown, firm=firm)
        if signatures is not None:
            n = len(next(iter(signatures.values()))) if signatures else 0
            queue.ruled_out = np.zeros(n, dtype=bool)
            for k in known:  # what a parent concept says rules out what it tells apart
                if k in signatures:
                    queue.ruled_out |= signatures[k]
        return queue

    def still_open(self, p: Pattern) -> np.ndarray | None:
        """The contrasts p would rule out that no confirmed pattern rules out yet (None: no contrasts)."""
        if self.signatures is None:
            return None
        sig = self.signatures.get(p)
        if sig is None or not (self.shown or {}).get(p, False):
            return np.zeros_like(self.ruled_out)
        return sig & ~self.ruled_out

    def decides(self, p: Pattern) -> bool:
        """Whether the answer about p would change what the agent does (see the class), and the
        demonstrations are firm evidence for it (`firm`)."""
        if self.firm is not None and not self.firm.get(p, True):
            return False
        left = self.still_open(p)
        return True if left is None else bool(left.any())

    def _ranked(self) -> list[Mined]:
        """The open patterns that decide something, best question first; the others become moot."""
        if self.signatures is None:
            return list(self.open)
        deciding = [m for m in self.open if self.decides(m.pattern)]
        self.moot.extend(m for m in self.open if m not in deciding)
        self.open = deciding
        # the queue's order (durative first, by q, specific first) with what needs a close look last
        return sorted(deciding, key=lambda m: not F.FEATURES[m.pattern.feature].glance)

    def peek(self) -> Mined | None:
        """The next question: a part of a grouped question the teacher said was wrong
        somewhere first, then the best of the patterns that decide something."""
        while self.followup:
            p = self.followup[0]
            item = next((m for m in self.open if m.pattern == p), None)
            if item is not None and self.decides(p):
                return item
            self.followup.pop(0)
        ranked = self._ranked()
        return ranked[0] if ranked else None

    def group(self, max_parts: int = GROUP_MAX) -> list[Mined]:
        """Patterns to confirm with one question ("So around means: A, B and C. Is that
        right?"): the next question and the following ones that each decide something on their
        own, none implying another and none contradicting another, all judged at a glance or all
        needing a close look, in the paper's order. Fewer than two: [] (ask one at a time)."""
        if self.followup:
            return []
        parts: list[Mined] = []
        for m in self._ranked():
            if len(parts) >= max_parts:
                break
            if parts and F.FEATURES[m.pattern.feature].glance != F.FEATURES[parts[0].pattern.feature].glance:
                break  # what needs a close look is not judged in one breath with what does not
            if any(implies(o.pattern, m.pattern) or implies(m.pattern, o.pattern) or self.incompatible(o.pattern, m.pattern)
                   for o in parts):
                continue
            parts.append(m)
        return sorted(parts, key=_rank) if len(parts) >= 2 else []

    def incompatible(self, p1: Pattern, p2: Pattern) -> bool:
        """Whether p1 and p2 cannot both hold: on no sequence (`exclusive`), or only together with
        a pattern the teacher turned down (`jointly_imply`). Used to drop what an answer makes
        known false, and to keep such parts out of one grouped question: after "it does not have
        to end up closer", "So around means: it ends up at a different distance and no farther
        from it ..." asks the person to confirm what they have just turned down, a question whose
        answer is no before it is asked. (On bench/teach.py's 40 recordings two past lessons ask one
        question more for it, mean 3.3 -> 3.4, where the sure no was resolved by "which part is
        wrong?"; typed lessons in the chat's scene ask one less, 5 -> 4 and 6 -> 5.)"""
        return exclusive(p1, p2) or any(jointly_imply(p1, p2, r.pattern) for r in self.rejected)

    def answer_group(self, patterns: Sequence[Pattern], verdict: bool | None,
                     wrong: Iterable[Pattern] | None = None, skip: bool = False,
                     asked_which: bool | None = None) -> None:
        """Record the answer to a grouped question: yes confirms every part; no with the
        wrong parts named (the follow-up "which part is wrong?") rejects those and confirms
        the rest; no (or don't know) without them leaves the parts to be asked one by one;
        `skip` ("skip", "next question") leaves every part unanswered, as "don't know" to each.
        `asked_which`: whether "which part is wrong?" was asked (a question of its own in
        n_asked); None: when wrong parts are named (a "no" that named them at once, "no, the
        distance changes", asked nothing more: the dialogue says so with False)."""
        self.n_asked += 1 + bool(wrong is not None if asked_which is None else asked_which)
        here = [p for p in patterns if any(m.pattern == p for m in self.open)]
        if skip:
            for p in here:
                self.answer(p, None, asked=False)
            return
        if verdict:
            for p in here:
                if any(m.pattern == p for m in self.open):
                    self.answer(p, True, asked=False)
            return
        if wrong is None:
            self.followup = here
            return
        wrong = set(wrong)
        for p in here:
            if any(m.pattern == p for m in self.open):
                self.answer(p, p not in wrong, asked=False)

    def answer(self, pattern: Pattern, verdict: bool | None, asked: bool = True) -> None:
        """Record yes (True), no (False) or don't know (None) about `pattern`."""
        item = next((m for m in self.open if m.pattern == pattern), None)
        if item is None:
            raise KeyError(f"pattern {pattern.key!r} is not open")
        self.n_asked += asked
        if pattern in self.followup:
            self.followup.remove(pattern)
        self.open.remove(item)
        if verdict is None:
            self.skipped.append(item)
            return
        if verdict:
            self.confirmed.append(item)
            if self.signatures is not None and pattern in self.signatures:
                self.ruled_out |= self.signatures[pattern]
            dropped = [m for m in self.open if implies(pattern, m.pattern)]
            self.implied.extend(dropped)
            dropped += [m for m in self.open if self.incompatible(pattern, m.pattern)]  # now known false
        else:
            self.rejected.append(item)
            dropped = [m for m in self.open if implies(m.pattern, pattern)
                       or any(jointly_imply(c.pattern, m.pattern, pattern) for c in self.confirmed)]
        self.open = [m for m in self.open if m not in dropped]

    def stop(self) -> None:
        """The teacher said enough: nothing more is asked."""
        self.skipped.extend(self.open)
        self.open = []
        self.followup = []

    @property
    def unasked(self) -> list[Mined]:
        """Patterns that held on the demonstrations but were never put to the teacher (moot,
        or left when the teacher stopped): soft preferences for the planner and the evidence
        recognition weighs beside the confirmed patterns."""
        told = {m.pattern for m in self.confirmed + self.rejected + self.implied}
        out = [m for m in self.moot + self.skipped + self.open if m.pattern not in told]
        if self.shown is not None:
            out = [m for m in out if self.shown.get(m.pattern, False)]
        return out


def covers(patterns: Sequence[Pattern], p: Pattern) -> bool:
    """Whether some pattern of `patterns` implies p."""
    return any(implies(k, p) for k in patterns)


def concept_implies(a: Concept, b: Concept) -> bool:
    """Concept a implies concept b when a's confirmed patterns imply each of b's
    (so a is a sub-concept of b: 'around clockwise' under 'around')."""
    if not b.confirmed or set(a.roles) != set(b.roles):
        return False
    return all(covers(a.confirmed, p) for p in b.confirmed)
