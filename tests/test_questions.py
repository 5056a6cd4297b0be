"""Slot-filled questions and statements from patterns (nlg/questions.py), each wording checked
against its feature on clear yes and no examples (nlg/question_examples.py, docs/questions.md)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from agent.core.concepts import Pattern
from agent.core.patterns import candidates, demo_series, holds
from nlg import question_examples as qe
from nlg.questions import names_for, noun_phrase, question, statement

TL = ("theme", "landmark")
NAMES = names_for({"theme": "red", "landmark": "green"})
DOCS = Path(__file__).resolve().parent.parent / "docs" / "questions.md"


@pytest.mark.parametrize("pattern,text", [
    (Pattern("always", "mos", ("landmark",), "=", "s"), "Is the green block always stationary?"),
    (Pattern("always", "mos", ("theme",), "=", "m"), "Is the red block always moving?"),
    (Pattern("step", "qdc", TL, "="), "Is the red block always about the same distance from the green block?"),
    (Pattern("step", "qtc_c3", TL, "="), "Does the red block always move in the same direction relative to the green block?"),
    (Pattern("step", "qdc", TL, ">="), "Does the red block never get farther from the green block?"),
    (Pattern("start_end", "qdc", TL, ">"), "Does the red block end up closer to the green block than it started?"),
    (Pattern("final", "qdc", TL, "=", "adjacent"), "Is the red block right next to the green block at the end?"),
    (Pattern("always", "qdc", TL, "<=", "close"), "Is the red block always within 3 blocks of the green block?"),
    (Pattern("initial", "qdc", TL, "!=", "close"),
     "Is the red block either right next to the green block or more than 3 blocks from it at the start?"),
    (Pattern("always", "qtc_c3", TL, "=", "-"), "Is the red block always going clockwise round the green block?"),
    (Pattern("always", "cardir", TL, "!=", "n"), "Is the red block never north of the green block?"),
    (Pattern("step", "move_dir", ("theme",), "="), "Does the red block always move in one direction?"),
    (Pattern("final", "align", TL, "=", "face"), "Is the red block straight out from a side of the green block at the end?"),
    # the other block's motion is said with that block as the subject
    (Pattern("initial", "qtc_c2", TL, "=", "-"), "Is the green block moving toward the red block at the start?"),
    (Pattern("step", "mos", ("theme",), "="), "Is the red block either moving the whole time or stationary the whole time?"),
    # a value other than one is the values it admits, one or the other (never "and": a block cannot do both)
    (Pattern("initial", "qtc_c1", TL, "!=", "-"),
     "Is the red block keeping its distance from or moving away from the green block at the start?"),
    (Pattern("always", "turn", ("theme",), "!=", "0"), "Is the red block always turning clockwise or turning "
     "counterclockwise?"),
    (Pattern("step", "align", ("landmark", "theme"), "="),
     "Is the green block either straight out from a side of the red block the whole time or off a corner of it "
     "the whole time?"),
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
    (Pattern("step", "turn", ("theme",), "="), "the red block keeps to one way of turning the whole time: turning "
     "clockwise, turning counterclockwise, or not turning at all"),
])
def test_questions_statements_for_explanations(pattern, text):
    assert statement(pattern, NAMES) == text


ALL = [(f, r) for f, r in [("mos", ("theme",)), ("mos", ("landmark",)), ("move_dir", ("theme",)), ("turn", ("theme",))]]
ALL += [(f, TL) for f in ("cardir", "qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "align", "on")]
ALL += [(f, ("landmark", "theme")) for f in ("cardir", "qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "align", "on")]

INTERNAL = re.compile(r"qtc|qdc|cardir|\bmos\b|move_dir|_|\bstep\b|feature|pattern|[=<>!]|\(that is|without switching"
                      r"|\bin the state\b|compare its|with respect to")


def test_questions_every_candidate_pattern_reads_as_plain_english():
    for p in candidates(ALL):
        q = question(p, NAMES)
        assert q.endswith("?") and q[0].isupper() and "{" not in q and "  " not in q, (p.key, q)
        assert not INTERNAL.search(q), (p.key, q)  # no notation, no learner's words
        assert not re.match(r"(Is|Does) the \w+ block not ", q), (p.key, q)  # no negated question
        assert "the red block" in q and "the green block" in q or "block" in q and len(p.roles) == 1, (p.key, q)
        s = statement(p, NAMES)
        assert not INTERNAL.search(s) and "  " not in s, (p.key, s)
        assert not re.search(r"\b(eithers|keeps? to one ways)\b", s), (p.key, s)


def test_questions_every_form_has_examples_or_a_reason():
    """Every (template, feature, comparison) the learner can mine is a form of the examples."""
    have = {(f.pattern.template, f.pattern.feature, f.pattern.op) for f in qe.forms()}
    want = {(p.template, p.feature, p.op) for p in candidates(ALL[:12])}
    assert want == have


@pytest.fixture(scope="module")
def example_series():
    cache = {}

    def series(name):
        if name not in cache:
            cache[name] = demo_series(qe.demo(name), TL).series
        return cache[name]

    return series


def _fraction(series, p: Pattern) -> float:
    s = series.get((p.feature, tuple(p.roles)))
    return float("nan") if s is None else holds(p, s)[0]


@pytest.mark.parametrize("form", [f for f in qe.forms() if f.never is None], ids=lambda f: f.pattern.key)
def test_questions_each_wording_is_true_on_its_yes_example_and_false_on_its_no(form, example_series):
    """The yes example was made from what the question says, the no example from its
    opposite; the learner's own truth (the pattern's fraction after the noise handling)
    must agree with the words."""
    yes = _fraction(example_series(form.yes), form.pattern)
    no = _fraction(example_series(form.no), form.pattern)
    assert qe.is_yes(form.pattern, yes), f"{question(form.pattern, NAMES)} yes example {form.yes}: {yes:.2f}"
    assert np.isfinite(no) and not qe.is_yes(form.pattern, no), \
        f"{question(form.pattern, NAMES)} no example {form.no}: {no:.2f}"


def test_questions_forms_never_asked_cannot_reach_the_threshold(example_series):
    from agent.core.scoring import DEFAULT_THRESHOLD

    for form in (f for f in qe.forms() if f.never is not None):
        most = max(v for n in qe.SCENARIOS if np.isfinite(v := _fraction(example_series(n), form.pattern)))
        assert most <= 0.5 < DEFAULT_THRESHOLD, (form.pattern.key, most)


def test_questions_the_docs_show_every_form_as_asked():
    """docs/questions.md is written by bench/questions.py; it must say each question as the
    agent asks it now, with its picture."""
    text = DOCS.read_text()
    for form in qe.forms():
        q = question(form.pattern, NAMES)
        assert q in text, f"docs/questions.md is out of date (run bench/questions.py): {q}"
        if form.never is None:
            picture = DOCS.parent / "questions" / f"{form.yes}--{form.no}.png"
            assert picture.exists() and f"questions/{picture.name}" in text, picture
    # the grouped question and its follow-up, as asked now
    from nlg.questions import group_question, which_part

    paper = [Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
             Pattern("step", "qdc", TL, "="), Pattern("step", "qtc_c3", TL, "=")]
    assert f"> {group_question(paper, NAMES, 'around')}" in text and f"> {which_part(paper, NAMES)}" in text


def test_questions_noun_phrases_for_colours_and_names():
    assert noun_phrase("red") == "the red block"
    assert noun_phrase("stella_artois") == "the stella artois block"


def test_a_grouped_question_ends_a_part_that_lists_alternatives_of_its_own():
    """'keeps doing one thing: toward, keeping its distance, or away' comes last among its
    subject's parts: its commas must not run into the next part."""
    from nlg.questions import group_question

    parts = [Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
             Pattern("step", "qtc_c1", TL, "="), Pattern("step", "move_dir", ("theme",), "=")]
    assert group_question(parts, NAMES, "toward") == (
        "So toward means: the green block is always stationary, and the red block is always moving, always moves "
        "in one direction and keeps doing one thing the whole time: moving toward the green block, keeping its "
        "distance from it, or moving away from it. Is that right?")
    assert group_question(parts[2:3] + parts[:1], NAMES).startswith(
        "So: the red block keeps doing one thing the whole time: moving toward the green block, keeping its "
        "distance from it, or moving away from it; and the green block is always stationary.")
