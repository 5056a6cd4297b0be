"""What the agent says about what it sees and what it did: the scene in words, a motion in
words (a demonstration, a performance), and the one-sentence summary of a lesson.

Pure functions from values (positions in metres, patterns) to English. The viewer's
convention is the lexicon's: the person stands at the south edge of the table looking
north, so north is 'at the back', south 'at the front', west 'on the left'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from agent.core.concepts import Pattern
from nlg.questions import DIRECTIONS, clause, noun_phrase

_COUNT = ("no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve")


def _join(items: Sequence[str], word: str = "and") -> str:
    items = list(items)
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def _count(n: int) -> str:
    return _COUNT[n] if n < len(_COUNT) else str(n)


def blocks(d: float) -> str:
    """A distance in block sizes, as a person says it: 'half a block', '2 blocks', '1.5 blocks'."""
    if d < 0.75:
        return "half a block"
    r = round(d * 2) / 2
    text = f"{r:g}"
    return "1 block" if text == "1" else f"{text} blocks"


def direction(dx: float, dy: float) -> str:
    """The compass direction of (dx, dy): 'north', 'southeast', ..."""
    angle = (math.degrees(math.atan2(dx, dy)) + 360.0) % 360.0  # 0 = north, clockwise
    return DIRECTIONS[("n", "ne", "e", "se", "s", "sw", "w", "nw")[int(((angle + 22.5) % 360) // 45)]]


@dataclass(frozen=True, slots=True)
class Seen:
    """One block as the scene description needs it."""

    id: str
    colour: str
    x: float
    y: float


def region(x: float, y: float, table: tuple[float, float]) -> str:
    """Where on the table, in thirds: 'in the middle', 'at the back on the left', 'at the front'."""
    hx, hy = table[0] / 2, table[1] / 2
    col = "on the left" if x < -hx / 3 else "on the right" if x > hx / 3 else ""
    row = "at the front" if y < -hy / 3 else "at the back" if y > hy / 3 else ""
    if not col and not row:
        return "in the middle of the table"
    if not row:
        return f"{col} of the table"
    return f"{row}{' ' + col if col else ''}"


def relation(a: Seen, b: Seen, block: float) -> str:
    """Where `a` is from `b`: 'right next to the green block, on its south side', '2 blocks
    south of the green block'."""
    dx, dy = a.x - b.x, a.y - b.y
    d = math.hypot(dx, dy) / block
    side = direction(dx, dy)
    if d <= 1.2:
        return f"right next to {noun_phrase(b.id)}, on its {side} side"
    return f"{blocks(d)} {side} of {noun_phrase(b.id)}"


def nearest(obj: Seen, scene: Sequence[Seen]) -> Seen | None:
    """The block nearest to `obj` (None when it is alone)."""
    others = [o for o in scene if o.id != obj.id]
    return min(others, key=lambda o: math.hypot(o.x - obj.x, o.y - obj.y)) if others else None


def where(obj: Seen, scene: Sequence[Seen], table: tuple[float, float], block: float,
          relative: bool = True) -> str:
    """'The red block is in the middle of the table, 2 blocks south of the green block.'
    (`relative` False: only where on the table.)"""
    text = f"{noun_phrase(obj.id)[0].upper()}{noun_phrase(obj.id)[1:]} is {region(obj.x, obj.y, table)}"
    near = nearest(obj, scene)
    if near is not None and relative:
        text += f", {relation(obj, near, block)}"
    return text + "."


def scene_words(scene: Sequence[Seen], table: tuple[float, float], block: float) -> str:
    """The whole scene: which blocks there are, where each is on the table and what it is next to."""
    if not scene:
        return "I don't see any blocks on the table."
    colours = [o.colour for o in scene]
    if len(set(colours)) == len(colours):
        head = f"I see {_count(len(scene))} block{'s' if len(scene) != 1 else ''}: " \
               f"{_join([('a ' if c[0] not in 'aeiou' else 'an ') + c for c in colours])} one" \
               + ("" if len(scene) == 1 else "") + "."
        if len(scene) == 1:
            head = f"I see one block, {('a ' if colours[0][0] not in 'aeiou' else 'an ')}{colours[0]} one."
    else:
        counts: dict[str, int] = {}
        for c in colours:
            counts[c] = counts.get(c, 0) + 1
        head = "I see " + _join([f"{_count(n)} {c} block{'s' if n != 1 else ''}" for c, n in counts.items()]) + "."
    # the most central block first, then each block by its nearest neighbour; a pair is said
    # once ("the red block is 2 blocks south of the green block", not then "the green block is
    # 2 blocks north of the red block")
    said: set[tuple[str, str]] = set()
    lines = [head]
    for o in scene:
        near = nearest(o, scene)
        again = near is not None and (near.id, o.id) in said
        if near is not None:
            said.add((o.id, near.id))
        lines.append(where(o, scene, table, block, relative=not again))
    return " ".join(lines) + \
        " (North is at the back of the table, away from you; east is on your right.)"


# --- motion in words -------------------------------------------------------------------------

def motion_words(theme: str, landmark: str | None, path: np.ndarray, other: np.ndarray | None,
                 block: float) -> str:
    """What a block did, relative to another: 'the red block started 3 blocks east of the
    green block, went counterclockwise round it, about three quarters of the way, and ended
    2 blocks north of it; the green block stayed put'. `path` and `other` are (n, 2) metres."""
    x = noun_phrase(theme)
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) / block
    if landmark is None or other is None:
        d = path[-1] - path[0]
        return f"{x} slid {blocks(float(np.linalg.norm(d)) / block)} {direction(*d)} ({blocks(length)} of path)"
    y = noun_phrase(landmark)
    rel = path - other
    start = Seen(theme, theme, *path[0]), Seen(landmark, landmark, *other[0])
    end = Seen(theme, theme, *path[-1]), Seen(landmark, landmark, *other[-1])
    angle = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    sweep = float(angle[-1] - angle[0])
    d0, d1 = (float(np.linalg.norm(rel[i])) / block for i in (0, -1))
    parts = [f"{x} started {relation(*start, block)}"]
    turns = abs(sweep) / (2 * math.pi)
    if turns >= 0.2:
        way = "counterclockwise" if sweep > 0 else "clockwise"
        amount = ("about a quarter of the way" if turns < 0.375 else "about half way" if turns < 0.625
                  else "about three quarters of the way" if turns < 0.875 else "about once"
                  if turns < 1.25 else f"about {turns:.1f} times")
        parts.append(f"went {way} round it, {amount}")
    elif d1 < 0.8 * d0:
        parts.append("came closer to it")
    elif d1 > 1.25 * d0:
        parts.append("moved away from it")
    else:
        parts.append("went past it" if abs(sweep) > math.radians(45) else "moved beside it")
    parts.append(f"and ended {relation(*end, block).replace(' ' + y, ' it')}")
    moved = float(np.linalg.norm(other[-1] - other[0])) / block
    tail = f"{y} stayed put" if moved < 0.5 else f"{y} moved too, {blocks(moved)}"
    return f"{', '.join(parts)}; {tail}"


# --- the lesson's summary --------------------------------------------------------------------

_SHORT: Mapping[tuple[str, str, str, str | None], str] = {
    ("always", "mos", "=", "s"): "stays put",
    ("always", "mos", "=", "m"): "keeps moving",
    ("step", "qdc", "=", None): "stays about the same distance from {y}",
    ("step", "qdc", ">=", None): "never gets farther from {y}",
    ("step", "qdc", "<=", None): "never gets closer to {y}",
    ("step", "qtc_c1", "=", None): "keeps doing one thing relative to {y} (coming closer, keeping its distance or moving away)",
    ("step", "move_dir", "=", None): "keeps heading the same way",
    ("start_end", "qdc", ">", None): "ends closer to {y} than it started",
    ("start_end", "qdc", "<", None): "ends farther from {y} than it started",
    ("start_end", "qdc", "=", None): "ends about as far from {y} as it started",
    ("start_end", "cardir", "=", None): "ends on the side of {y} it started on",
    ("start_end", "cardir", "!=", None): "ends on another side of {y}",
    ("start_end", "qtc_c1", "=", None): "does the same at the end as at the start (coming closer to {y}, keeping "
                                        "its distance or moving away)",
    ("start_end", "qtc_c1", "!=", None): "does something else at the end than at the start (coming closer to {y}, "
                                         "keeping its distance or moving away)",
    ("start_end", "qtc_c3", "=", None): "goes round {y} the same way at the end as at the start",
    ("start_end", "qtc_c3", "!=", None): "goes round {y} another way at the end than at the start",
    ("start_end", "move_dir", "=", None): "heads the same way at the end as at the start",
    ("start_end", "move_dir", "!=", None): "heads another way at the end than at the start",
    ("final", "qdc", "=", "adjacent"): "ends right next to {y}",
}

SUMMARY_NAMES = {"theme": "X", "landmark": "Y", "landmark2": "Z"}


def _predicate(p: Pattern, names: Mapping[str, str]) -> tuple[str, str]:
    """(subject, verb phrase in the third person) of one confirmed pattern, short where a
    short form is known ('stays put'), else the statement's own words."""
    from nlg.questions import statement

    x = names.get(p.roles[0], p.roles[0])
    y = names.get(p.roles[1], p.roles[1]) if len(p.roles) > 1 else ""
    short = _SHORT.get((p.template, p.feature, p.op, p.value if p.template in ("initial", "final", "always") else None))
    if short is not None:
        subject = x
        if p.feature in ("qtc_c2", "qtc_c4"):
            subject = y
        return subject, short.format(y=y)
    subject = clause(p, names).subject
    text = statement(p, names)
    vp = text[len(subject):].strip() if text.startswith(subject) else text
    # 'is within 3 blocks of Y at the end' -> 'ends within 3 blocks of Y'
    for when, verb in ((" at the end", "ends"), (" at the start", "starts")):
        if vp.endswith(when) and vp.startswith("is ") and not vp.startswith(("is not ", "is never ")):
            return subject, f"{verb} {vp[3:-len(when)]}"
    return subject, vp


ROUND_SWEEP = math.pi
"""A demonstration whose mover went at least this far round the other block (radians) 'goes round' it."""


def summary(action: str, confirmed: Sequence[Pattern], names: Mapping[str, str] | None = None,
            sweep: float | None = None) -> str:
    """The lesson in one sentence: 'Now I know: to slide X around Y, Y stays put, and X keeps
    moving, stays about the same distance from Y and goes round Y the same way all along.'

    `action` is the request with X and Y for its blocks ('slide X around Y'); every confirmed
    pattern is said (a person hears all they confirmed, as 'what does around mean?' lists it),
    each as short as it can be said, grouped by the block it is about: what holds the whole time
    first, then where it ends, then the start against the end. `sweep` is how far round the
    other block the demonstrations went (Concept.extent['sweep']): past ROUND_SWEEP, keeping
    the same direction relative to it is said as going round it."""
    names = {**SUMMARY_NAMES, **(names or {})}
    if not confirmed:
        return f"Now I know the word, but nothing about how to {action} yet."
    order = {"always": 0, "step": 1, "final": 2, "start_end": 3, "initial": 4}
    ranked = sorted(confirmed, key=lambda p: order.get(p.template, 5))
    groups: dict[str, list[str]] = {}
    for p in ranked:
        subject, vp = _predicate(p, names)
        if (p.template, p.feature, p.op) == ("step", "qtc_c3", "=") and sweep is not None and sweep >= ROUND_SWEEP:
            vp = f"goes round {names.get(p.roles[1], p.roles[1])} the same way all along"
        said = groups.setdefault(subject, [])
        if vp in said:
            continue
        # 'starts stationary' and 'ends stationary' are said once: 'is stationary at the start and at the end'
        for mine, other in (("starts ", "ends "), ("ends ", "starts ")):
            twin = other + vp[len(mine):]
            if vp.startswith(mine) and twin in said:
                said[said.index(twin)] = f"is {vp[len(mine):]} at the start and at the end"
                break
        else:
            said.append(vp)
    # the block that stays put first, as a person sets the scene before the motion
    subjects = sorted(groups, key=lambda s: 0 if s == names.get("landmark") else 1)
    clauses = [f"{s} {_join(groups[s])}" for s in subjects]
    # 'Y stays put and X keeps moving, ...'; a subject said with several things ends with a semicolon
    plain = len(clauses) < 3 and all(len(groups[s]) == 1 for s in subjects[:-1])
    return f"Now I know: to {action}, {_join(clauses, 'and') if plain else '; '.join(clauses)}."
