"""Slot-filled questions and statements from patterns (nlg/questions.py)."""

from __future__ import annotations

import pytest

from agent.core.concepts import Pattern
from agent.core.patterns import candidates
from nlg.questions import names_for, noun_phrase, question, statement

TL = ("theme", "landmark")
NAMES = names_for({"theme": "red", "landmark": "green"})


@pytest.mark.parametrize("pattern,text", [
    (Pattern("always", "mos", ("landmark",), "=", "s"), "Is the green block always stationary?"),
    (Pattern("always", "mos", ("theme",), "=", "m"), "Is the red block always moving?"),
    (Pattern("step", "qdc", TL, "="), "Is the red block always about the same distance from the green block?"),
    (Pattern("step", "qtc_c3", TL, "="), "Does the red block always move in the same direction relative to the green block?"),
    (Pattern("step", "qdc", TL, ">="), "Does the red block never get farther from the green block?"),
    (Pattern("start_end", "qdc", TL, ">"), "Does the red block end up closer to the green block than it started?"),
    (Pattern("final", "qdc", TL, "=", "adjacent"), "Is the red block right next to the green block at the end?"),
    (Pattern("always", "qdc", TL, "<=", "close"), "Is the red block always right next to or close to the green block?"),
    (Pattern("always", "qtc_c3", TL, "=", "-"), "Does the red block always move clockwise around the green block?"),
    (Pattern("always", "cardir", TL, "!=", "n"), "Is the red block never north of the green block?"),
    (Pattern("step", "move_dir", ("theme",), "="), "Does the red block always move in one direction?"),
    (Pattern("final", "align", TL, "=", "face"), "Is the red block lined up with a side of the green block at the end?"),
])
def test_questions_paper_wording_and_slots(pattern, text):
    assert question(pattern, NAMES) == text


@pytest.mark.parametrize("pattern,text", [
    (Pattern("always", "mos", ("landmark",), "=", "s"), "the green block is always stationary"),
    (Pattern("step", "qdc", TL, ">="), "the red block never gets farther from the green block"),
    (Pattern("step", "qtc_c3", TL, "="), "the red block always moves in the same direction relative to the green block"),
    (Pattern("start_end", "cardir", TL, "="), "the red block ends up on the same side of the green block as it started"),
    (Pattern("always", "on", ("last_moved", "next_moved"), "=", "under"),
     "the block moved last is always under the next block moved"),
])
def test_questions_statements_for_explanations(pattern, text):
    assert statement(pattern, NAMES) == text


def test_questions_every_candidate_pattern_has_an_english_question():
    bindings = [(f, r) for f, r in [("mos", ("theme",)), ("move_dir", ("theme",)), ("turn", ("theme",))]]
    bindings += [(f, TL) for f in ("cardir", "qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "align", "on")]
    for p in candidates(bindings):
        q = question(p, NAMES)
        assert q.endswith("?") and q[0].isupper() and "{" not in q and "  " not in q, (p.key, q)
        assert "with respect to" not in q and "compare its" not in q, (p.key, q)  # no generic fallback
        assert "the red block" in q or "the green block" in q, (p.key, q)


def test_questions_noun_phrases_for_colours_and_names():
    assert noun_phrase("red") == "the red block"
    assert noun_phrase("stella_artois") == "the stella artois block"
