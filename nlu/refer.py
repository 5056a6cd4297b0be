"""Referring expressions and their resolution against the current scene (pure).

A `RefExpr` is what the parser read ("the red block", "it", "the other one", "the block
left of the green one"); `resolve` finds the object it means in a list of `SceneObject`s and
answers `Resolved`, `Ambiguous` (with a question to ask) or `Missing` (with what to say).
The viewer convention is the lexicon's: the user stands south of the table looking north,
so "left of" is west (-x) and "behind" north (+y).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from nlu.lexicon import RELATION_CARDIR

_CARDIR_VECTORS: Mapping[str, tuple[float, float]] = {
    "n": (0.0, 1.0), "s": (0.0, -1.0), "e": (1.0, 0.0), "w": (-1.0, 0.0),
    "ne": (math.sqrt(0.5), math.sqrt(0.5)), "nw": (-math.sqrt(0.5), math.sqrt(0.5)),
    "se": (math.sqrt(0.5), -math.sqrt(0.5)), "sw": (-math.sqrt(0.5), -math.sqrt(0.5)),
}

DIRECTION_CONE_DEG = 67.5
"""A directional relation holds when the bearing from the landmark is within this many
degrees of the relation's direction (a generous cone: people say 'left of' loosely)."""

NEAREST_MARGIN = 0.75
"""Among several candidates that satisfy a relation, the nearest one is meant only if it
is closer than this fraction of the second nearest's distance; otherwise ask."""

NEARBY_RELATIONS = frozenset({"next_to", "near", "against", "on", "toward"})
"""Relations whose candidates are ranked by distance to the landmark alone."""


class ReferError(ValueError):
    """A scene or referring expression that is not well formed."""


@dataclass(frozen=True, slots=True)
class RefExpr:
    """A referring expression as read from the text (no scene knowledge)."""

    text: str
    """The words it was read from, e.g. 'the green one'."""
    colours: tuple[str, ...] = ()
    """Canonical colours named: ('red',) or ('red', 'blue') for 'the red and blue blocks'."""
    noun: str | None = None
    """'block' (block, cube, box...), 'one' (anaphoric 'the green one'), or None ('red')."""
    pronoun: str | None = None
    """'it' (it, that, this one), 'other' (the other one), 'them' (them, those), or None."""
    determiner: str | None = None
    """Canonical determiner: 'the', 'a', 'that', 'this', 'all', 'its'..., or None."""
    plural: bool = False
    """Whether it names a set ('blocks', 'them', 'the red and blue blocks')."""
    count: int | None = None
    """A number given with it ('three blocks'), else None."""
    relation: str | None = None
    """A spatial restriction's canonical path ('left_of', 'next_to'), or None."""
    relatum: "RefExpr | None" = None
    """The object of the restriction ('the green one' in 'the block left of the green one')."""

    @property
    def colour(self) -> str | None:
        """The single colour named, or None when none or several are named."""
        return self.colours[0] if len(self.colours) == 1 else None

    @property
    def is_anaphoric(self) -> bool:
        """Whether it points back into the dialogue ('it', 'that block', 'the other one')."""
        return self.pronoun is not None or (self.determiner in ("that", "this") and not self.colours)

    def to_json(self) -> dict[str, Any]:
        doc: dict[str, Any] = {"text": self.text}
        for name in ("noun", "pronoun", "determiner", "count", "relation"):
            value = getattr(self, name)
            if value is not None:
                doc[name] = value
        if self.colours:
            doc["colours"] = list(self.colours)
        if self.plural:
            doc["plural"] = True
        if self.relatum is not None:
            doc["relatum"] = self.relatum.to_json()
        return doc

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> "RefExpr":
        try:
            return cls(
                text=str(doc["text"]), colours=tuple(doc.get("colours", ())), noun=doc.get("noun"),
                pronoun=doc.get("pronoun"), determiner=doc.get("determiner"), plural=bool(doc.get("plural", False)),
                count=doc.get("count"), relation=doc.get("relation"),
                relatum=None if doc.get("relatum") is None else cls.from_json(doc["relatum"]),
            )
        except (KeyError, TypeError) as err:
            raise ReferError(f"not a referring expression document: {err}") from None


@dataclass(frozen=True, slots=True)
class SceneObject:
    """One object of the scene as reference resolution needs it."""

    id: str
    """Object id, as in scene/poses and demonstrations."""
    colour: str
    """Canonical colour (nlu.lexicon.COLOURS ids)."""
    x: float
    """Metres east on the table."""
    y: float
    """Metres north on the table."""


def scene_from_json(objects: Iterable[Mapping[str, Any]]) -> tuple[SceneObject, ...]:
    """Scene objects from scene/poses-style documents: {"id", "colour", "position": [x, y, z]}."""
    out = []
    for i, obj in enumerate(objects):
        try:
            pos = obj["position"]
            out.append(SceneObject(id=str(obj["id"]), colour=str(obj["colour"]), x=float(pos[0]), y=float(pos[1])))
        except (KeyError, IndexError, TypeError, ValueError) as err:
            raise ReferError(f"scene object {i} needs id, colour and position [x, y, ...]: {err!r}") from None
    return tuple(out)


@dataclass(frozen=True, slots=True)
class Resolved:
    """The expression means exactly one object."""

    id: str
    """Its id."""


@dataclass(frozen=True, slots=True)
class ResolvedSet:
    """A plural expression means these objects."""

    ids: tuple[str, ...]
    """Their ids, in scene order."""
    count: int | None = None
    """How many of them the request wants, when it said a number and more fit."""


@dataclass(frozen=True, slots=True)
class Ambiguous:
    """Several objects fit; ask which."""

    candidates: tuple[str, ...]
    """Ids of the objects that fit, in scene order."""
    question: str
    """What to ask, e.g. 'Which block do you mean, the red one or the blue one?'."""


@dataclass(frozen=True, slots=True)
class Missing:
    """No object fits; say so."""

    question: str
    """What to say, e.g. "I don't see a purple block. I see a red, a green and a blue block."."""


Resolution = Resolved | ResolvedSet | Ambiguous | Missing


def _join(items: Sequence[str], word: str) -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def _article(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


_COUNT_WORDS = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten")


def _inventory(scene: Sequence[SceneObject]) -> str:
    """'I see a red, a green and a blue block.' / 'I see two red blocks and a green block.'"""
    if not scene:
        return "I don't see any blocks."
    colours: dict[str, int] = {}
    for obj in scene:
        colours[obj.colour] = colours.get(obj.colour, 0) + 1
    if all(n == 1 for n in colours.values()):
        return f"I see {_join([f'{_article(c)} {c}' for c in colours], 'and')} block."
    parts = [f"{_article(c)} {c} block" if n == 1 else f"{_COUNT_WORDS[n] if n < len(_COUNT_WORDS) else n} {c} blocks"
             for c, n in colours.items()]
    return f"I see {_join(parts, 'and')}."


def describe(ref: RefExpr) -> str:
    """A short English rendering of what was asked for, e.g. 'a purple block'."""
    if ref.relation is not None and ref.relatum is not None:
        head = describe(RefExpr(text="", colours=ref.colours, noun=ref.noun))
        relation = ref.relation.replace("_", " ")
        return f"{head} {relation} {describe(ref.relatum).replace('a ', 'the ', 1)}"
    colour = " and ".join(ref.colours)
    noun = "blocks" if ref.plural else "block"
    if ref.count:
        return f"{ref.count} {colour + ' ' if colour else ''}{noun}"
    if colour:
        return f"{_article(colour)} {colour} {noun}" if not ref.plural else f"{colour} {noun}"
    return f"a {noun}" if not ref.plural else noun


def _position_words(objs: Sequence[SceneObject]) -> list[str] | None:
    """'the one on the left' / 'the one on the right' (or front/back) for two objects."""
    if len(objs) != 2:
        return None
    a, b = objs
    if abs(a.x - b.x) >= abs(a.y - b.y):
        return ["the one on the left", "the one on the right"] if a.x < b.x else ["the one on the right", "the one on the left"]
    return ["the one in front", "the one at the back"] if a.y < b.y else ["the one at the back", "the one in front"]


def _which(objs: Sequence[SceneObject], plural_noun: str = "block") -> Ambiguous:
    ids = tuple(o.id for o in objs)
    colours = [o.colour for o in objs]
    if len(set(colours)) == len(colours):
        options = [f"the {c} one" for c in colours]
        return Ambiguous(ids, f"Which {plural_noun} do you mean, {_join(options, 'or')}?")
    if len(set(colours)) == 1:
        where = _position_words(objs)
        if where is not None:
            return Ambiguous(ids, f"Which {colours[0]} {plural_noun} do you mean, {_join(where, 'or')}?")
        return Ambiguous(ids, f"Which {colours[0]} {plural_noun} do you mean? I see {len(objs)} of them.")
    counts: dict[str, int] = {}
    for c in colours:
        counts[c] = counts.get(c, 0) + 1
    options = [f"the {c} one" if n == 1 else f"one of the {c} ones" for c, n in counts.items()]
    return Ambiguous(ids, f"Which {plural_noun} do you mean, {_join(options, 'or')}?")


def _by_colour(ref: RefExpr, scene: Sequence[SceneObject]) -> list[SceneObject]:
    if not ref.colours:
        return list(scene)
    return [o for o in scene if o.colour in ref.colours]


def _satisfies(relation: str, obj: SceneObject, landmark: SceneObject) -> bool:
    dx, dy = obj.x - landmark.x, obj.y - landmark.y
    dist = math.hypot(dx, dy)
    if dist == 0.0:
        return relation in ("on", "near", "next_to", "against")
    cardir = RELATION_CARDIR.get(relation)
    if cardir is not None:
        ux, uy = _CARDIR_VECTORS[cardir]
        return (dx * ux + dy * uy) / dist >= math.cos(math.radians(DIRECTION_CONE_DEG))
    return True


def _pick_nearest(cands: list[SceneObject], landmark: SceneObject) -> SceneObject | None:
    ranked = sorted(cands, key=lambda o: math.hypot(o.x - landmark.x, o.y - landmark.y))
    if len(ranked) == 1:
        return ranked[0]
    d0 = math.hypot(ranked[0].x - landmark.x, ranked[0].y - landmark.y)
    d1 = math.hypot(ranked[1].x - landmark.x, ranked[1].y - landmark.y)
    return ranked[0] if d0 < NEAREST_MARGIN * d1 else None


def resolve(
    ref: RefExpr,
    scene: Sequence[SceneObject],
    last_mentioned: str | None = None,
    mentioned: Sequence[str] = (),
    exclude: Sequence[str] = (),
) -> Resolution:
    """The object (or, for a plural expression, the objects) `ref` means in `scene`.

    `last_mentioned` is the id 'it' and 'that block' mean; `mentioned` the ids already
    talked about, which 'the other one' excludes; `exclude` ids that cannot be meant (the
    theme, when resolving the landmark of the same request).
    """
    ids = [o.id for o in scene]
    if len(set(ids)) != len(ids):
        raise ReferError(f"scene object ids must be unique, got {ids}")
    pool = [o for o in scene if o.id not in set(exclude)]
    if ref.plural:
        return _resolve_set(ref, pool, scene)
    if ref.pronoun == "it" or (ref.is_anaphoric and ref.pronoun is None):
        by_id = {o.id: o for o in pool}
        if last_mentioned in by_id and (not ref.colours or by_id[last_mentioned].colour in ref.colours):
            return Resolved(last_mentioned)
        cands = _by_colour(ref, pool)
        if len(cands) == 1:
            return Resolved(cands[0].id)
        if not cands:
            return Missing(f"I don't see {describe(ref)}. {_inventory(scene)}")
        return _which(cands)
    if ref.pronoun == "other":
        cands = [o for o in _by_colour(ref, pool) if o.id not in set(mentioned)]
        if len(cands) == 1:
            return Resolved(cands[0].id)
        if not cands:
            return Missing(f"I don't see another block. {_inventory(scene)}")
        return _which(cands)
    cands = _by_colour(ref, pool)
    if ref.relation is not None and ref.relatum is not None:
        anchor = resolve(ref.relatum, scene, last_mentioned, mentioned)
        if not isinstance(anchor, Resolved):
            return anchor
        landmark = next(o for o in scene if o.id == anchor.id)
        cands = [o for o in cands if o.id != landmark.id and _satisfies(ref.relation, o, landmark)]
        if not cands:
            return Missing(f"I don't see {describe(ref)}. {_inventory(scene)}")
        if len(cands) > 1:
            nearest = _pick_nearest(cands, landmark)
            if nearest is not None:
                return Resolved(nearest.id)
            return _which(cands)
        return Resolved(cands[0].id)
    if not cands:
        return Missing(f"I don't see {describe(ref)}. {_inventory(scene)}")
    if len(cands) == 1:
        return Resolved(cands[0].id)
    return _which(cands)


def _resolve_set(ref: RefExpr, pool: list[SceneObject], scene: Sequence[SceneObject]) -> Resolution:
    if ref.colours:
        missing = [c for c in ref.colours if not any(o.colour == c for o in pool)]
        if missing:
            return Missing(f"I don't see {_article(missing[0])} {missing[0]} block. {_inventory(scene)}")
    cands = _by_colour(ref, pool)
    if not cands:
        return Missing(f"I don't see any blocks. {_inventory(scene)}")
    if ref.count is not None:
        if ref.count > len(cands):
            return Missing(f"I see only {len(cands)} {'block' if len(cands) == 1 else 'blocks'} like that. {_inventory(scene)}")
        if ref.count < len(cands):
            return ResolvedSet(tuple(o.id for o in cands), count=ref.count)
    return ResolvedSet(tuple(o.id for o in cands))
