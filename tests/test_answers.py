"""Tests of nlu/answers.py: yes/no/unknown and corrections (pure, no model)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from nlu.answers import ANSWER_PHRASES, KINDS, interpret_answer

CASES = [
    # yes and its everyday forms
    ("yes", "yes", None),
    ("Yes.", "yes", None),
    ("yeah", "yes", None),
    ("yep", "yes", None),
    ("yup!", "yes", None),
    ("sure", "yes", None),
    ("of course", "yes", None),
    ("right", "yes", None),
    ("correct", "yes", None),
    ("I think so", "yes", None),
    ("that's right", "yes", None),
    ("That’s correct", "yes", None),
    ("absolutely", "yes", None),
    ("uh huh", "yes", None),
    ("mm hmm", "yes", None),
    ("yes it does", "yes", None),
    ("it does", "yes", None),
    ("hmm, yes", "yes", None),
    ("definitely", "yes", None),
    # no
    ("no", "no", None),
    ("No!", "no", None),
    ("nope", "no", None),
    ("not really", "no", None),
    ("no it doesn't", "no", None),
    ("never", "no", None),
    ("wrong", "no", None),
    ("not always", "no", None),
    ("I don't think so", "no", None),
    ("of course not", "no", None),
    ("absolutely not", "no", None),
    ("definitely not", "no", None),
    ("it doesn't", "no", None),
    ("that's not right", "no", None),
    ("no no", "no", None),
    ("sometimes", "no", None),
    ("no it doesn't stay still", "no", None),
    # don't know
    ("I don't know", "unknown", None),
    ("not sure", "unknown", None),
    ("I'm not sure", "unknown", None),
    ("maybe", "unknown", None),
    ("no idea", "unknown", None),
    ("dunno", "unknown", None),
    ("well, I'm not sure", "unknown", None),
    ("I have no idea", "unknown", None),
    ("perhaps", "unknown", None),
    # corrections
    ("no, it moves closer", "no", "it moves closer"),
    ("No. It goes the other way.", "no", "It goes the other way"),
    ("no, but it moves closer", "no", "it moves closer"),
    ("nope — it should touch it", "no", "it should touch it"),
    ("um, no. it goes the other way", "no", "it goes the other way"),
    ("it doesn't, it moves closer", "no", "it moves closer"),
    ("no, it doesn't stay still, it moves", "no", "it moves"),
    ("that's not right, it goes counterclockwise", "no", "it goes counterclockwise"),
    ("yes, but it moves slowly", "yes", "it moves slowly"),
    ("no it goes the other way", "no", "it goes the other way"),  # as a recogniser writes it
    ("no it moves closer", "no", "it moves closer"),
    # restatements are not corrections
    ("no, that's wrong", "no", None),
    ("no that's wrong", "no", None),
    ("no, that's not right", "no", None),
    ("nope, wrong", "no", None),
    ("no, not at all", "no", None),
    ("no, I don't think so", "no", None),
    ("yes, of course", "yes", None),
    ("yeah, that's right", "yes", None),
    ("yes it is", "yes", None),
    ("no it isn't", "no", None),
    # the rest of what people say
    ("skip", "unknown", None),
    ("skip this one", "unknown", None),
    ("pass", "unknown", None),
    ("it depends", "unknown", None),
    ("I guess so", "yes", None),
    ("nah", "no", None),
    # not answers
    ("move the red block", "none", None),
    ("it is red", "none", None),
    ("the green one", "none", None),
    ("", "none", None),
]


@pytest.mark.parametrize("text, kind, correction", CASES)
def test_answers_interpret(text, kind, correction):
    answer = interpret_answer(text)
    assert (answer.kind, answer.correction) == (kind, correction)
    assert answer.text == text


@pytest.mark.parametrize("kind", ["yes", "no", "unknown"])
def test_answers_every_listed_phrase_reads_as_its_kind(kind):
    wrong = [p for p in ANSWER_PHRASES[kind] if interpret_answer(p).kind != kind]
    assert wrong == []
    assert kind in KINDS


@pytest.mark.parametrize("module", ["nlu.answers"])
def test_answers_imports_no_model(module):
    code = f"import sys, {module}; print(sorted({{'spacy', 'vosk', 'zenoh'}} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("text, kind, correction", [
    ("yes it", "yes", None), ("yes it in", "yes", None), ("yeah it it", "yes", None), ("yes it goes", "yes", None),
    ("no it", "no", None), ("no it moves", "no", "it moves"), ("no it stays", "no", "it stays"),
    ("yes it goes slowly", "yes", "it goes slowly"), ("no it goes around it", "no", "it goes around it"),
])
def test_answers_a_remainder_of_pronouns_and_bare_verbs_is_no_correction(text, kind, correction):
    """What a recognizer leaves after "yes it is" in noise ("yes it in", "yes it") restates the answer: only
    a remainder that says what happens is a correction."""
    assert (interpret_answer(text).kind, interpret_answer(text).correction) == (kind, correction)
