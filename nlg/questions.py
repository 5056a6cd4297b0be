"""Questions and statements from patterns by slot filling (paper section 3.3).

A pattern becomes a clause (auxiliary, subject, predicate) from its feature, operator,
value and roles; the template adds the time adverbial ("always", "at the start",
"at the end") and the mood (a yes/no question, or a statement for explanations).
The paper's scenario reads as in the paper: "Is the green block always stationary?"
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from agent.core.concepts import Pattern

COLOURS = frozenset("red green blue yellow orange purple black white pink brown grey gray cyan magenta".split())

DIRECTIONS = {"n": "north", "ne": "northeast", "e": "east", "se": "southeast", "s": "south",
              "sw": "southwest", "w": "west", "nw": "northwest"}

DISTANCES = {"adjacent": "right next to", "close": "close to", "far": "far from", "very_far": "very far from"}

ROLE_NAMES = {"last_moved": "the block moved last", "next_moved": "the next block moved",
              "theme": "the moving block", "landmark": "the other block"}


def noun_phrase(obj: str) -> str:
    """How to refer to an object id: 'red' -> 'the red block', 'Shell' -> 'the Shell block'."""
    word = obj.replace("_", " ").strip()
    if word.lower() in COLOURS:
        return f"the {word.lower()} block"
    return f"the {word} block"


def names_for(binding: Mapping[str, str]) -> dict[str, str]:
    """Noun phrases per role from a demo binding (role -> object id)."""
    out = dict(ROLE_NAMES)
    out.update({role: noun_phrase(obj) for role, obj in binding.items()})
    return out


@dataclass(frozen=True, slots=True)
class Clause:
    """A proposition about one or two objects, ready for question or statement form."""

    aux: str
    """'is' (a state) or 'does' (an action, predicate in the base form)."""
    subject: str
    predicate: str
    """'stationary', 'move toward the green block', 'never north of the green block'."""
    adverb: bool = True
    """Whether 'always' fits (step/always templates), false when the predicate says 'never'."""


def _third_person(vp: str) -> str:
    verb, _, rest = vp.partition(" ")
    verb = verb + ("es" if verb.endswith(("sh", "ch", "s", "x")) else "s")
    return f"{verb} {rest}".strip()


# -- feature phrases: value states -------------------------------------------

def _value_state(feature: str, op: str, value: str, x: str, y: str) -> tuple[str, str]:
    """(aux, predicate) saying that feature(x, y) op value holds at a moment."""
    neg = op == "!="
    if feature == "mos":
        word = {"m": "moving", "s": "stationary"}[value]
        return "is", ("not " if neg else "") + word
    if feature == "qdc":
        labels = list(DISTANCES)
        v = labels.index(value) if value in labels else 0
        admitted = {"=": [v], "!=": [i for i in range(len(labels)) if i != v], "<": list(range(v)),
                    "<=": list(range(v + 1)), ">": list(range(v + 1, len(labels))),
                    ">=": list(range(v, len(labels)))}[op]
        words = [DISTANCES[labels[i]] for i in admitted]
        if op == "!=":
            return "is", f"not {DISTANCES[labels[v]]} {y}"
        return "is", (" or ".join(words) if len(words) < 3 else ", ".join(words[:-1]) + " or " + words[-1]) + f" {y}"
    if feature == "cardir":
        if value == "eq":
            return "is", f"{'not ' if neg else ''}at the same place as {y}"
        return "is", f"{'not ' if neg else ''}{DIRECTIONS[value]} of {y}"
    if feature in ("qtc_c1", "qtc_c2"):
        k, l = (x, y) if feature == "qtc_c1" else (y, x)
        word = {"-": f"move toward {l}", "0": f"keep its distance from {l}", "+": f"move away from {l}"}[value]
        return "does", ("not " if neg else "") + word + ("" if k == x else f" (that is, {k})")
    if feature in ("qtc_c3", "qtc_c4"):
        k, l = (x, y) if feature == "qtc_c3" else (y, x)
        word = {"-": f"move clockwise around {l}", "0": f"move straight, neither way around {l}",
                "+": f"move counterclockwise around {l}"}[value]
        return "does", ("not " if neg else "") + word + ("" if k == x else f" (that is, {k})")
    if feature == "move_dir":
        if value == "none":
            return "is", ("moving" if neg else "stationary")
        return "does", ("not " if neg else "") + f"move {DIRECTIONS[value]}"
    if feature == "turn":
        word = {"-": "turn clockwise", "0": "keep its orientation", "+": "turn counterclockwise"}[value]
        return "does", ("not " if neg else "") + word
    if feature == "align":
        word = {"face": f"lined up with a side of {y}", "corner": f"off a corner of {y}"}[value]
        return "is", ("not " if neg else "") + word
    if feature == "on":
        word = {"on": f"on top of {y}", "under": f"under {y}", "off": f"apart from {y}, neither on it nor under it"}[value]
        return "is", ("not " if neg else "") + word
    return "is", f"{'not ' if neg else ''}{feature} {op} {value} with respect to {y}"


def value_phrase(feature: str, value: str, x: str, y: str) -> str:
    """What `feature` of x (with respect to y) having `value` says at one moment, as a short
    predicate: 'stationary', 'close to the green block', 'moves clockwise around the green block'
    (the browser page's timeline labels)."""
    aux, predicate = _value_state(feature, "=", value, x, y)
    return predicate if aux == "is" else _third_person(predicate)


# -- feature phrases: relations between frames --------------------------------

_STEP = {
    ("mos", "="): ("does", "keep moving or keep still, without switching"),
    ("mos", "!="): ("does", "switch between moving and stopping at every step"),
    ("qdc", "="): ("is", "about the same distance from {y}"),
    ("qdc", "!="): ("does", "change its distance from {y} at every step"),
    ("qdc", ">="): ("does", "never get farther from {y}"),
    ("qdc", "<="): ("does", "never get closer to {y}"),
    ("qdc", ">"): ("does", "get closer to {y} at every step"),
    ("qdc", "<"): ("does", "get farther from {y} at every step"),
    ("cardir", "="): ("does", "stay on the same side of {y}"),
    ("cardir", "!="): ("does", "change sides of {y} at every step"),
    ("qtc_c1", "="): ("does", "keep moving toward or away from {y} in the same way"),
    ("qtc_c1", "!="): ("does", "switch between approaching and leaving {y} at every step"),
    ("qtc_c2", "="): ("does", "see {y} keep moving toward or away from it in the same way"),
    ("qtc_c2", "!="): ("does", "see {y} switch between approaching and leaving it at every step"),
    ("qtc_c3", "="): ("does", "move in the same direction relative to {y}"),
    ("qtc_c3", "!="): ("does", "switch its direction around {y} at every step"),
    ("qtc_c4", "="): ("does", "see {y} move in the same direction around it"),
    ("qtc_c4", "!="): ("does", "see {y} switch its direction around it at every step"),
    ("move_dir", "="): ("does", "move in one direction"),
    ("move_dir", "!="): ("does", "change its direction of motion at every step"),
    ("turn", "="): ("does", "keep turning the same way"),
    ("align", "="): ("does", "stay lined up with a side of {y} or off a corner of it, without switching"),
    ("align", "!="): ("does", "switch between a side and a corner of {y} at every step"),
    ("turn", "!="): ("does", "change the way it turns at every step"),
    ("on", "="): ("does", "stay on top of {y}, under it or apart from it as it was, without switching"),
    ("on", "!="): ("does", "switch between being on top of {y}, under it and apart from it at every step"),
}

_START_END = {
    ("mos", "="): ("does", "end up moving or still just as it started"),
    ("mos", "!="): ("does", "end up moving if it started still, or still if it started moving"),
    ("qdc", "="): ("does", "end up about as far from {y} as it started"),
    ("qdc", "!="): ("does", "end up at a different distance from {y} than it started"),
    ("qdc", ">"): ("does", "end up closer to {y} than it started"),
    ("qdc", "<"): ("does", "end up farther from {y} than it started"),
    ("qdc", ">="): ("does", "end up no farther from {y} than it started"),
    ("qdc", "<="): ("does", "end up no closer to {y} than it started"),
    ("cardir", "="): ("does", "end up on the same side of {y} as it started"),
    ("cardir", "!="): ("does", "end up on a different side of {y} than it started"),
    ("qtc_c1", "="): ("does", "move toward or away from {y} at the end as it did at the start"),
    ("qtc_c1", "!="): ("does", "change between approaching and leaving {y} from start to end"),
    ("qtc_c2", "="): ("does", "see {y} move toward or away from it at the end as it did at the start"),
    ("qtc_c2", "!="): ("does", "see {y} change between approaching and leaving it from start to end"),
    ("qtc_c4", "="): ("does", "see {y} go around it the same way at the end as at the start"),
    ("qtc_c4", "!="): ("does", "see {y} go around it the other way at the end than at the start"),
    ("qtc_c3", "="): ("does", "go around {y} the same way at the end as at the start"),
    ("qtc_c3", "!="): ("does", "go around {y} the other way at the end than at the start"),
    ("move_dir", "="): ("does", "move in the same direction at the end as at the start"),
    ("move_dir", "!="): ("does", "move in a different direction at the end than at the start"),
    ("turn", "="): ("does", "turn the same way at the end as at the start"),
    ("align", "="): ("does", "end up lined up with {y} as it started"),
    ("align", "!="): ("does", "end up lined up with {y} differently than it started"),
    ("turn", "!="): ("does", "turn differently at the end than at the start"),
    ("on", "="): ("does", "end up on top of {y}, under it or apart from it just as it started"),
    ("on", "!="): ("does", "end up on top of {y}, under it or apart from it differently than it started"),
}


def clause(p: Pattern, names: Mapping[str, str]) -> Clause:
    """The clause a pattern asserts, with roles filled in from `names`."""
    x = names.get(p.roles[0], p.roles[0])
    y = names.get(p.roles[1], p.roles[1]) if len(p.roles) > 1 else ""
    if p.template in ("initial", "final", "always"):
        aux, pred = _value_state(p.feature, p.op, p.value, x, y)
        if p.template == "always" and pred.startswith("not "):
            return Clause(aux, x, "never " + pred[4:] if aux == "is" else "never " + pred[4:], adverb=False)
        return Clause(aux, x, pred)
    table = _STEP if p.template == "step" else _START_END
    aux, pred = table.get((p.feature, p.op), ("does", f"compare its {p.feature} with {{y}} by {p.op}"))
    pred = pred.format(y=y)
    if p.feature in ("qtc_c2", "qtc_c4") and p.template == "step":
        return Clause(aux, x, pred)
    return Clause(aux, x, pred, adverb=p.template == "step")


def _when(p: Pattern) -> str:
    return {"initial": " at the start", "final": " at the end"}.get(p.template, "")


def question(p: Pattern, names: Mapping[str, str]) -> str:
    """The yes/no question asking whether the teacher intended p."""
    c = clause(p, names)
    adverb = " always" if c.adverb and p.template in ("always", "step") else ""
    pred = c.predicate
    if c.aux == "is" and pred.startswith("never "):
        return f"Is {c.subject} {pred}{_when(p)}?"
    if c.aux == "does" and pred.startswith("never "):
        return f"Does {c.subject} {pred}{_when(p)}?"
    return f"{c.aux.capitalize()} {c.subject}{adverb} {pred}{_when(p)}?"


def statement(p: Pattern, names: Mapping[str, str], negative: bool = False) -> str:
    """A plain-English sentence saying p (or, with negative, that p is not so)."""
    c = clause(p, names)
    adverb = "always " if c.adverb and p.template in ("always", "step") else ""
    when = _when(p)
    if c.aux == "is" and c.predicate.startswith("never "):
        return f"{c.subject} is {'sometimes ' + c.predicate[6:] if negative else c.predicate}{when}"
    if c.aux == "is":
        if negative:
            return f"{c.subject} is not {adverb}{c.predicate}{when}"
        return f"{c.subject} is {adverb}{c.predicate}{when}"
    if c.predicate.startswith("never "):
        if negative:
            return f"{c.subject} sometimes {_third_person(c.predicate[6:])}{when}"
        return f"{c.subject} never {_third_person(c.predicate[6:])}{when}"
    if negative:
        return f"{c.subject} does not {adverb}{c.predicate}{when}"
    return f"{c.subject} {adverb}{_third_person(c.predicate)}{when}"
