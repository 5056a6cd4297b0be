"""Questions and statements from patterns by slot filling (paper section 3.3).

A pattern becomes a clause (auxiliary, subject, predicate) from its feature, operator,
value and roles; the template adds the time adverbial ("always", "at the start", "at the
end", "the whole time") and the mood (a yes/no question, or a statement for
explanations). The paper's scenario reads as in the paper: "Is the green block always
stationary?"

Every wording says something a person can see in the demonstration: distances in blocks
("within 3 blocks of"), which way a block goes round another, whether it stays put. No
feature names, no "at every step" (a key frame is the learner's, not the person's), no
negated questions ("Is it not ...?" cannot be answered with a plain yes or no): a negated
value is said as the values it admits ("moving away from or keeping its distance from").
Each wording is tested against its feature on clear positive and negative examples
(tests/test_questions.py, docs/questions.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from agent.core.concepts import Pattern

COLOURS = frozenset("red green blue yellow orange purple black white pink brown grey gray cyan magenta".split())

DIRECTIONS = {"n": "north", "ne": "northeast", "e": "east", "se": "southeast", "s": "south",
              "sw": "southwest", "w": "west", "nw": "northwest"}

DISTANCES = {"adjacent": "right next to", "close": "close to", "far": "far from", "very_far": "very far from"}

QDC_BOUNDS = (1.2, 3.0, 6.0)
"""qdc's default bounds in block sizes (agent/core/features.py): how the distance words are
said in blocks, so that a person can judge them by looking."""

ROLE_NAMES = {"last_moved": "the block moved last", "next_moved": "the next block moved",
              "theme": "the moving block", "landmark": "the other block", "landmark2": "the third block"}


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
    """Whether 'always' fits (step/always templates), false when the predicate says 'never'
    or carries its own time words ('the whole time')."""


def _third_person(vp: str) -> str:
    verb, _, rest = vp.partition(" ")
    verb = {"have": "has"}.get(verb) or verb + ("es" if verb.endswith(("sh", "ch", "s", "x", "o")) else "s")
    return f"{verb} {rest}".strip()


def _join(items: list[str], word: str = "or") -> str:
    if len(items) <= 1:
        return "".join(items)
    return ", ".join(items[:-1]) + f" {word} " + items[-1]


def _blocks(n: float) -> str:
    text = f"{n:g}"
    return f"{text} block" if text == "1" else f"{text} blocks"


# -- value states: what holds at a moment ------------------------------------------------

_QTC_DIST = {"-": "moving toward {o}", "0": "keeping its distance from {o}", "+": "moving away from {o}"}
_QTC_SIDE = {"-": "going clockwise round {o}", "0": "going neither way round {o}",
             "+": "going counterclockwise round {o}"}
_TURN = {"-": "turning clockwise", "0": "keeping its orientation", "+": "turning counterclockwise"}
_ALIGN = {"face": "straight out from a side of {o}", "corner": "off a corner of {o}"}
_ON = {"on": "on top of {o}", "under": "under {o}", "off": "off {o}, neither on it nor under it"}
"""(the words after a comma are dropped when two values are said together)"""


def _qdc_words(admitted: list[int], y: str) -> str:
    """A set of distance classes in words a person can check by looking ('within 3 blocks of
    the green block', 'either right next to the green block or more than 3 blocks from it')."""
    b = QDC_BOUNDS
    n = len(DISTANCES)
    runs: list[list[int]] = []
    for i in admitted:
        if runs and runs[-1][-1] == i - 1:
            runs[-1].append(i)
        else:
            runs.append([i])

    def run_words(run: list[int], obj: str) -> str:
        lo, hi = run[0], run[-1]
        if lo == hi == 0:
            return f"right next to {obj}"
        if lo == 0:
            return f"within {_blocks(b[hi])} of {obj}"
        if hi == n - 1:
            return f"more than {_blocks(b[lo - 1])} from {obj}"
        return f"{b[lo - 1]:g} to {_blocks(b[hi])} from {obj}"

    if len(runs) == 1:
        return run_words(runs[0], y)
    return "either " + " or ".join(run_words(r, y if k == 0 else "it") for k, r in enumerate(runs))


def _side_words(feature: str, op: str, value: str, o: str) -> str | None:
    """qtc_c3/qtc_c4 with '!=': 'going counterclockwise round B, or not round it at all'."""
    if op != "!=":
        return None
    if value == "0":
        return f"going round {o}, one way or the other"
    other = "counterclockwise" if value == "-" else "clockwise"
    return f"going {other} round {o}, or not round it at all"


def _value_state(feature: str, op: str, value: str, x: str, y: str) -> tuple[str, str, str, str | None]:
    """(subject, aux, predicate, never) saying that feature(x, y) op value holds at a moment.

    `predicate` names the values the pattern admits; `never` (or None) is the value it
    excludes, for 'never ...' under 'always' when that reads better than the admitted list."""
    from agent.core.features import FEATURES  # the alphabets (a light import: numpy only)
    alphabet = list(FEATURES[feature].alphabet)
    v = alphabet.index(value) if value in alphabet else 0
    admitted = {"=": [v], "!=": [i for i in range(len(alphabet)) if i != v], "<": list(range(v)),
                "<=": list(range(v + 1)), ">": list(range(v + 1, len(alphabet))),
                ">=": list(range(v, len(alphabet)))}[op]
    values = [alphabet[i] for i in admitted]
    subject, other = x, y
    if feature in ("qtc_c2", "qtc_c4"):  # the second block's motion seen from the first
        subject, other = y, x
    if feature == "mos":
        words = {"m": "moving", "s": "stationary"}
        return subject, "is", _join([words[w] for w in values]), words[value] if op == "!=" else None
    if feature == "qdc":
        excluded = None
        if op == "!=":
            excluded = _qdc_words([v], other)
        return subject, "is", _qdc_words(admitted, other), excluded
    if feature == "cardir":
        def side(w: str) -> str:
            return f"at the same place as {other}" if w == "eq" else f"{DIRECTIONS[w]} of {other}"
        if op == "!=":
            return subject, "is", f"anywhere but {side(value)}", side(value)
        return subject, "is", _join([side(w) for w in values]), None
    if feature == "move_dir":
        def going(w: str) -> str:
            return "stationary" if w == "none" else f"moving {DIRECTIONS[w]}"
        if op == "!=":
            if value == "none":
                return subject, "is", "moving", "stationary"
            return subject, "is", f"stationary or moving any way but {DIRECTIONS[value]}", going(value)
        return subject, "is", going(value), None
    table = {"qtc_c1": _QTC_DIST, "qtc_c2": _QTC_DIST, "qtc_c3": _QTC_SIDE, "qtc_c4": _QTC_SIDE,
             "turn": _TURN, "align": _ALIGN, "on": _ON}.get(feature)
    if table is None:
        return subject, "is", f"in the state {value} of {feature}", None
    if feature in ("qtc_c3", "qtc_c4") and op == "!=":
        return subject, "is", _side_words(feature, op, value, other), table[value].format(o=other)
    words = [table[w].format(o=other) for w in values]
    if len(words) == 2:  # 'moving toward or keeping its distance from the green block'
        words = _share_object(words, other)
    # 'never keeping its orientation', 'never off the green block' read worse than what is admitted
    never = table[value].format(o=other) if op == "!=" and feature not in ("turn", "on") else None
    return subject, "is", _join(words), never


_PRESENT = {"moving": "moves", "going": "goes", "keeping": "keeps", "turning": "turns"}


def value_phrase(feature: str, value: str, x: str, y: str) -> str:
    """What `feature` of x (with respect to y) having `value` says at one moment, as a short
    predicate: 'stationary', 'within 3 blocks of the green block', 'goes clockwise round the
    green block'; the other block's motion names it ('the green block moves toward the red
    block'). The browser page's timeline labels."""
    subject, _, predicate, _ = _value_state(feature, "=", value, x, y)
    head, _, rest = predicate.partition(" ")
    if head in _PRESENT:
        predicate = f"{_PRESENT[head]} {rest}".strip()
    return predicate if subject == x else f"{subject} {predicate}"


def _share_object(words: list[str], obj: str) -> list[str]:
    """['moving toward B', 'moving away from B'] -> ['moving toward', 'moving away from B']."""
    words = [w.split(",")[0] for w in words]  # 'off B, neither on it nor under it' -> 'off B'
    if obj and all(w.endswith(" " + obj) for w in words):
        return [w[: -len(obj) - 1] for w in words[:-1]] + [words[-1]]
    return words


# -- relations between moments: the whole time, from start to end -----------------------

# (subject role 'x' or 'y', aux, predicate, takes 'always'); {x} and {y} are the two blocks.
_STEP: Mapping[tuple[str, str], tuple[str, str, str, bool]] = {
    ("mos", "="): ("x", "is", "either moving the whole time or stationary the whole time", False),
    ("mos", "!="): ("x", "does", "keep starting and stopping, again and again", False),
    ("qdc", "="): ("x", "is", "about the same distance from {y}", True),
    ("qdc", "!="): ("x", "does", "keep changing its distance from {y}, all the time", False),
    ("qdc", ">="): ("x", "does", "never get farther from {y}", False),
    ("qdc", "<="): ("x", "does", "never get closer to {y}", False),
    ("qdc", ">"): ("x", "does", "keep getting closer to {y} all the time, without a pause", False),
    ("qdc", "<"): ("x", "does", "keep getting farther from {y} all the time, without a pause", False),
    ("cardir", "="): ("x", "does", "stay on the same side of {y} the whole time", False),
    ("cardir", "!="): ("x", "does", "keep changing sides of {y}, all the time", False),
    ("qtc_c1", "="): ("x", "does", "keep doing one thing the whole time: moving toward {y}, keeping its "
                      "distance from it, or moving away from it", False),
    ("qtc_c1", "!="): ("x", "does", "keep switching between moving toward {y}, keeping its distance and "
                       "moving away from it", False),
    ("qtc_c2", "="): ("y", "does", "keep doing one thing the whole time: moving toward {x}, keeping its "
                      "distance from it, or moving away from it", False),
    ("qtc_c2", "!="): ("y", "does", "keep switching between moving toward {x}, keeping its distance and "
                       "moving away from it", False),
    ("qtc_c3", "="): ("x", "does", "move in the same direction relative to {y}", True),
    ("qtc_c3", "!="): ("x", "does", "keep switching between going clockwise and counterclockwise round {y}",
                       False),
    ("qtc_c4", "="): ("y", "does", "move in the same direction relative to {x}", True),
    ("qtc_c4", "!="): ("y", "does", "keep switching between going clockwise and counterclockwise round {x}",
                       False),
    ("move_dir", "="): ("x", "does", "move in one direction", True),
    ("move_dir", "!="): ("x", "does", "keep changing its direction, all the time", False),
    ("turn", "="): ("x", "does", "keep to one way of turning the whole time: turning clockwise, turning "
                    "counterclockwise, or not turning at all", False),
    ("turn", "!="): ("x", "does", "keep switching between turning one way, turning the other way and not "
                     "turning", False),
    ("align", "="): ("x", "is", "either straight out from a side of {y} the whole time or off a corner of "
                     "it the whole time", False),
    ("align", "!="): ("x", "does", "keep switching between being straight out from a side of {y} and off a "
                      "corner of it", False),
    ("on", "="): ("x", "does", "stay as it was the whole time: on top of {y}, under it, or off it", False),
    ("on", "!="): ("x", "does", "keep switching between being on top of {y}, under it and off it", False),
}

_START_END: Mapping[tuple[str, str], tuple[str, str, str]] = {
    ("mos", "="): ("x", "is", "doing the same at the end as at the start: moving at both, or stationary at both"),
    ("mos", "!="): ("x", "is", "doing something different at the end than at the start: moving at one and "
                    "stationary at the other"),
    ("qdc", "="): ("x", "does", "end up about as far from {y} as it started"),
    ("qdc", "!="): ("x", "does", "end up at a different distance from {y} than it started"),
    ("qdc", ">"): ("x", "does", "end up closer to {y} than it started"),
    ("qdc", "<"): ("x", "does", "end up farther from {y} than it started"),
    ("qdc", ">="): ("x", "does", "end up no farther from {y} than it started"),
    ("qdc", "<="): ("x", "does", "end up no closer to {y} than it started"),
    ("cardir", "="): ("x", "does", "end up on the same side of {y} as it started"),
    ("cardir", "!="): ("x", "does", "end up on a different side of {y} than it started"),
    ("qtc_c1", "="): ("x", "is", "doing the same at the end as at the start: moving toward {y} at both, "
                      "keeping its distance at both, or moving away from it at both"),
    ("qtc_c1", "!="): ("x", "does", "change between the start and the end in whether it moves toward {y}, "
                       "keeps its distance or moves away from it (for example toward it at first, away from it at "
                       "the end)"),
    ("qtc_c2", "="): ("y", "is", "doing the same at the end as at the start: moving toward {x} at both, "
                      "keeping its distance at both, or moving away from it at both"),
    ("qtc_c2", "!="): ("y", "does", "change between the start and the end in whether it moves toward {x}, "
                       "keeps its distance or moves away from it (for example toward it at first, away from it at "
                       "the end)"),
    ("qtc_c3", "="): ("x", "does", "go round {y} the same way at the end as at the start (or neither way at both)"),
    ("qtc_c3", "!="): ("x", "does", "go round {y} a different way at the end than at the start"),
    ("qtc_c4", "="): ("y", "does", "go round {x} the same way at the end as at the start (or neither way at both)"),
    ("qtc_c4", "!="): ("y", "does", "go round {x} a different way at the end than at the start"),
    ("move_dir", "="): ("x", "does", "move in the same direction at the end as at the start"),
    ("move_dir", "!="): ("x", "does", "move in a different direction at the end than at the start"),
    ("turn", "="): ("x", "does", "turn the same way at the end as at the start"),
    ("turn", "!="): ("x", "does", "turn differently at the end than at the start"),
    ("align", "="): ("x", "is", "placed the same way beside {y} at the end as at the start: straight out "
                     "from a side at both, or off a corner at both"),
    ("align", "!="): ("x", "is", "placed differently beside {y} at the end than at the start: straight out "
                      "from a side at one, and off a corner at the other"),
    ("on", "="): ("x", "does", "end up on top of {y}, under it or off it just as it started"),
    ("on", "!="): ("x", "does", "end up on top of {y}, under it or off it differently than it started"),
}


_GLOSS: Mapping[tuple[str, str, str], str] = {
    ("step", "mos", "="): "{x} never stops and starts again: it keeps going from start to end, or it stays put",
    ("step", "qdc", "="): "{x} stays in one band of distance from {y} all along: up to 1.2 blocks, 1.2 to 3 blocks, "
                          "3 to 6 blocks, or more than 6 blocks away",
    ("step", "qdc", ">="): "{x} may come closer to {y} or keep its distance, but it never goes farther away",
    ("step", "qdc", "<="): "{x} may go farther from {y} or keep its distance, but it never comes closer",
    ("step", "cardir", "="): "if {x} starts north of {y}, it is still north of it at the end, and the same for "
                             "every other compass side; it never passes round to another side",
    ("step", "qtc_c1", "="): "{x} never switches between coming closer to {y} and going farther from it",
    ("step", "qtc_c2", "="): "{y} never switches between coming closer to {x} and going farther from it",
    ("step", "qtc_c3", "="): "seen from {y}, {x} sweeps one way only: always clockwise, always counterclockwise, or "
                             "straight at or away from it; it never turns back the other way",
    ("step", "qtc_c4", "="): "seen from {x}, {y} sweeps one way only; it never turns back the other way",
    ("step", "move_dir", "="): "{x} heads the same compass direction all the way, as along a straight line, "
                               "without turning",
    ("step", "align", "="): "{x} stays straight out from one side of {y}, or stays off one of its corners, "
                            "from start to end",
    ("step", "turn", "="): "{x} does not turn one way and then the other",
}
"""What the wordings that need a moment's thought mean, said another way (the answer to
'what do you mean?'); the other wordings say what to look at already."""


def gloss(p: Pattern, names: Mapping[str, str]) -> str | None:
    """The pattern said another way, with what to look for, or None when its wording says it plainly."""
    text = _GLOSS.get((p.template, p.feature, p.op))
    if text is None:
        return None
    x = names.get(p.roles[0], p.roles[0])
    y = names.get(p.roles[1], p.roles[1]) if len(p.roles) > 1 else ""
    return text.format(x=x, y=y)


def clause(p: Pattern, names: Mapping[str, str]) -> Clause:
    """The clause a pattern asserts, with roles filled in from `names`."""
    x = names.get(p.roles[0], p.roles[0])
    y = names.get(p.roles[1], p.roles[1]) if len(p.roles) > 1 else ""
    if p.template in ("initial", "final", "always"):
        subject, aux, pred, never = _value_state(p.feature, p.op, p.value, x, y)
        if p.template == "always" and never is not None:
            return Clause(aux, subject, "never " + never, adverb=False)
        return Clause(aux, subject, pred)
    if p.template == "step":
        who, aux, pred, adverb = _STEP.get((p.feature, p.op), ("x", "does", f"keep its {p.feature} {p.op}", False))
        return Clause(aux, x if who == "x" else y, pred.format(x=x, y=y), adverb=adverb)
    who, aux, pred = _START_END.get((p.feature, p.op), ("x", "does", f"end with its {p.feature} {p.op}"))
    return Clause(aux, x if who == "x" else y, pred.format(x=x, y=y), adverb=False)


def _when(p: Pattern) -> str:
    return {"initial": " at the start", "final": " at the end"}.get(p.template, "")


def question(p: Pattern, names: Mapping[str, str]) -> str:
    """The yes/no question asking whether the teacher intended p."""
    c = clause(p, names)
    adverb = " always" if c.adverb and p.template in ("always", "step") else ""
    pred = c.predicate
    if pred.startswith("never "):
        return f"{c.aux.capitalize()} {c.subject} {pred}{_when(p)}?"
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


def not_needed(p: Pattern, names: Mapping[str, str]) -> str:
    """What a "no" to p tells the agent, as a sentence: p is not part of the action ('the red
    block does not have to be within 3 blocks of the green block all the time'), not that its
    opposite always holds (`statement(negative=True)`: 'is not always within 3 blocks', what a
    check found)."""
    c = clause(p, names)
    when = _when(p)
    always = c.adverb and p.template in ("always", "step")
    pred = c.predicate
    if pred.startswith("never "):  # 'is never north of B' -> 'may sometimes be north of B'
        rest = pred[6:]
        return f"{c.subject} may {'sometimes be ' if c.aux == 'is' else ''}{rest}{when}"
    if pred.startswith("end up no "):  # 'ends up no closer to B' -> 'may end up closer to B'
        return f"{c.subject} may end up {pred[len('end up no '):]}{when}"
    if c.aux == "is":
        return f"{c.subject} does not have to be {pred}{' all the time' if always else ''}{when}"
    return f"{c.subject} does not have to {'always ' if always else ''}{pred}{when}"


# -- several patterns at once --------------------------------------------------

def summary_order(patterns: list[Pattern], names: Mapping[str, str]) -> list[int]:
    """The order `summary` says the patterns in (indices into `patterns`): the patterns of one
    subject together, in their order, a part that lists alternatives of its own last among its
    subject's. "Which part is wrong?" numbers the parts in this order, so that "the third" is the
    third part the person heard."""
    groups: list[tuple[str, list[int]]] = []
    for k, p in enumerate(patterns):
        subject = clause(p, names).subject
        if groups and groups[-1][0] == subject:
            groups[-1][1].append(k)
        else:
            groups.append((subject, [k]))
    return [k for _, ks in groups for k in sorted(ks, key=lambda k: _lists(_predicate(patterns[k], names)))]


def _predicate(p: Pattern, names: Mapping[str, str]) -> str:
    """A pattern's statement without its subject ('is always moving')."""
    subject, text = clause(p, names).subject, statement(p, names)
    return text[len(subject) + 1:] if text.startswith(subject + " ") else text


def _groups(patterns: list[Pattern], names: Mapping[str, str]) -> list[tuple[str, list[tuple[str, list[int]]]]]:
    """The sentence's subjects in order, each with its parts: (predicate, indices of the
    patterns it says). Two patterns that differ only in 'at the start' and 'at the end' are one
    part, 'is stationary at the start and at the end' (said once, numbered once)."""
    groups: list[tuple[str, list[tuple[str, list[int]]]]] = []
    for k in summary_order(patterns, names):  # the plain parts first, in their order
        subject = clause(patterns[k], names).subject
        rest = _predicate(patterns[k], names)
        if not (groups and groups[-1][0] == subject):
            groups.append((subject, []))
        preds = groups[-1][1]
        base, _, when = rest.rpartition(" at the ")
        other = {"start": "end", "end": "start"}.get(when)
        twin = next((part for part in preds if base and other and len(part[1]) == 1
                     and part[0] == f"{base} at the {other}"), None)
        if twin is not None:
            preds[preds.index(twin)] = (f"{base} at the start and at the end", twin[1] + [k])
        else:
            preds.append((rest, [k]))
    return groups


def spoken_parts(patterns: list[Pattern], names: Mapping[str, str]) -> list[tuple[str, tuple[int, ...]]]:
    """The parts of a grouped question as its sentence says them, in order: each part's
    statement and the indices (into `patterns`) of the patterns it says. "Which part is wrong?"
    numbers these, so that the numbers a person says are the parts they heard; a part said
    'at the start and at the end' says two patterns."""
    return [(f"{subject} {rest}", tuple(ks)) for subject, preds in _groups(patterns, names) for rest, ks in preds]


def summary(patterns: list[Pattern], names: Mapping[str, str]) -> str:
    """The patterns as one sentence, each subject named once: 'the green block is always
    stationary, and the red block is always moving and is always about the same distance
    from the green block'. A part that lists alternatives of its own ('keeps doing one thing
    the whole time: moving toward it, keeping its distance, or moving away') comes last among
    its subject's, so that its commas end the list instead of running into the next part; a
    subject after such a list follows a semicolon (summary_order: the order of the parts;
    spoken_parts: the parts)."""
    out = ""
    groups = _groups(patterns, names)
    for k, (subject, preds) in enumerate(groups):
        if k:
            out += "; and " if _lists([rest for rest, _ in groups[k - 1][1]]) else ", and "
        out += f"{subject} {_join([rest for rest, _ in preds], 'and')}"
    return out


def _lists(text: str | list[str]) -> bool:
    """Whether a part (or any of several) has commas or a colon of its own."""
    return any(_lists(t) for t in text) if isinstance(text, list) else ("," in text or ":" in text)


def group_question(patterns: list[Pattern], names: Mapping[str, str], concept: str | None = None) -> str:
    """One question confirming several patterns: 'So around means: ... Is that right?'"""
    head = f"So {concept.replace('_', ' ')} means: " if concept else "So: "
    return head + summary(patterns, names) + ". Is that right?"


def which_part(patterns: list[Pattern], names: Mapping[str, str]) -> str:
    """The follow-up of a grouped question answered no: the parts, numbered."""
    parts = "; ".join(f"{k}: {text}" for k, (text, _) in enumerate(spoken_parts(patterns, names), start=1))
    return f"Which part is wrong? {parts}. Say the numbers of the wrong parts, or 'I don't know'."
