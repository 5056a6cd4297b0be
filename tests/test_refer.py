"""Tests of nlu/refer.py: resolving referring expressions against a scene (pure)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from nlu.refer import (Ambiguous, Missing, RefExpr, ReferError, Resolved, ResolvedSet, SceneObject,
                       resolve, scene_from_json)

# red west of green, blue east of green, yellow north of green (metres)
SCENE = (
    SceneObject("b1", "red", -0.2, 0.0),
    SceneObject("b2", "green", 0.0, 0.0),
    SceneObject("b3", "blue", 0.2, 0.0),
    SceneObject("b4", "yellow", 0.0, 0.25),
)
TWO_REDS = (
    SceneObject("r1", "red", -0.2, 0.0),
    SceneObject("r2", "red", 0.2, 0.0),
    SceneObject("g", "green", 0.0, 0.1),
)


def ref(text, **kw):
    return RefExpr(text=text, **kw)


GREEN_ONE = ref("the green one", colours=("green",), noun="one", determiner="the")

CASES = [
    (ref("the red block", colours=("red",), noun="block", determiner="the"), SCENE, {}, Resolved("b1")),
    (ref("the red one", colours=("red",), noun="one", determiner="the"), SCENE, {}, Resolved("b1")),
    (ref("blue", colours=("blue",)), SCENE, {}, Resolved("b3")),
    (ref("it", pronoun="it"), SCENE, {"last_mentioned": "b3"}, Resolved("b3")),
    (ref("that block", noun="block", determiner="that"), SCENE, {"last_mentioned": "b4"}, Resolved("b4")),
    (ref("the other one", pronoun="other"), SCENE[:2], {"mentioned": ["b1"]}, Resolved("b2")),
    (ref("the block left of the green one", noun="block", determiner="the", relation="left_of", relatum=GREEN_ONE),
     SCENE, {}, Resolved("b1")),
    (ref("the block right of the green one", noun="block", determiner="the", relation="right_of", relatum=GREEN_ONE),
     SCENE, {}, Resolved("b3")),
    (ref("the block behind the green one", noun="block", determiner="the", relation="behind", relatum=GREEN_ONE),
     SCENE, {}, Resolved("b4")),
    (ref("the red one", colours=("red",), noun="one"), TWO_REDS, {}, None),
]


@pytest.mark.parametrize("expr, scene, kw, expected", [c for c in CASES if c[3] is not None])
def test_refer_resolves(expr, scene, kw, expected):
    assert resolve(expr, scene, **kw) == expected


@pytest.mark.parametrize("expr, scene, question", [
    (ref("the block", noun="block", determiner="the"), SCENE[:3],
     "Which block do you mean, the red one, the green one or the blue one?"),
    (ref("it", pronoun="it"), (SCENE[0], SCENE[2]), "Which block do you mean, the red one or the blue one?"),
    (ref("the red one", colours=("red",), noun="one"), TWO_REDS,
     "Which red block do you mean, the one on the left or the one on the right?"),
    (ref("the other one", pronoun="other"), SCENE[:3], "Which block do you mean, the green one or the blue one?"),
])
def test_refer_ambiguous_asks(expr, scene, question):
    out = resolve(expr, scene, mentioned=["b1"] if expr.pronoun == "other" else ())
    assert isinstance(out, Ambiguous)
    assert out.question == question
    assert len(out.candidates) >= 2


@pytest.mark.parametrize("expr, scene, start", [
    (ref("the purple block", colours=("purple",), noun="block"), SCENE, "I don't see a purple block. I see a red, a green, a blue and a yellow block."),
    (ref("the orange one", colours=("orange",), noun="one"), SCENE[:1], "I don't see an orange block. I see a red block."),
    (ref("the block left of the red one", noun="block", relation="left_of",
         relatum=ref("the red one", colours=("red",), noun="one")), SCENE, "I don't see a block left of the red block."),
    (ref("the block left of the purple one", noun="block", relation="left_of",
         relatum=ref("the purple one", colours=("purple",), noun="one")), SCENE, "I don't see a purple block."),
])
def test_refer_missing_says_what_is_there(expr, scene, start):
    out = resolve(expr, scene)
    assert isinstance(out, Missing)
    assert out.question.startswith(start)


@pytest.mark.parametrize("expr, exclude, expected", [
    (ref("the block", noun="block"), ["b1", "b3", "b4"], Resolved("b2")),
    (ref("it", pronoun="it"), ["b2", "b3", "b4"], Resolved("b1")),
])
def test_refer_exclude_removes_candidates(expr, exclude, expected):
    assert resolve(expr, SCENE, exclude=exclude) == expected


@pytest.mark.parametrize("expr, expected", [
    (ref("the blocks", noun="block", plural=True), ResolvedSet(("b1", "b2", "b3", "b4"))),
    (ref("the red and blue blocks", colours=("red", "blue"), noun="block", plural=True), ResolvedSet(("b1", "b3"))),
    (ref("three blocks", noun="block", plural=True, count=3), ResolvedSet(("b1", "b2", "b3", "b4"), count=3)),
])
def test_refer_plural_resolves_a_set(expr, expected):
    assert resolve(expr, SCENE) == expected


@pytest.mark.parametrize("expr", [
    ref("five blocks", noun="block", plural=True, count=5),
    ref("the red and purple blocks", colours=("red", "purple"), noun="block", plural=True),
])
def test_refer_plural_missing(expr):
    assert isinstance(resolve(expr, SCENE), Missing)


@pytest.mark.parametrize("text", [
    "move the block left of the green one around the blue one",
])
def test_refer_parsed_relative_resolves(parser, text):
    pred = parser.parse(text).predicate
    assert resolve(pred.theme, SCENE) == Resolved("b1")
    assert resolve(pred.landmark, SCENE, exclude=["b1"]) == Resolved("b3")


@pytest.mark.parametrize("docs, n", [([{"id": "a", "colour": "red", "position": [0.1, 0.2, 0.025]}], 1)])
def test_refer_scene_from_json(docs, n):
    scene = scene_from_json(docs)
    assert len(scene) == n and scene[0] == SceneObject("a", "red", 0.1, 0.2)


@pytest.mark.parametrize("docs", [[{"id": "a", "colour": "red"}], [{"id": "a", "colour": "red", "position": ["x"]}]])
def test_refer_scene_from_json_rejects(docs):
    with pytest.raises(ReferError, match="scene object 0"):
        scene_from_json(docs)


@pytest.mark.parametrize("expr", [ref("the red block", colours=("red",), noun="block",
                                     relation="left_of", relatum=GREEN_ONE)])
def test_refer_refexpr_json_round_trip(expr):
    assert RefExpr.from_json(expr.to_json()) == expr


@pytest.mark.parametrize("scene", [(SceneObject("a", "red", 0, 0), SceneObject("a", "blue", 1, 0))])
def test_refer_duplicate_ids_rejected(scene):
    with pytest.raises(ReferError, match="unique"):
        resolve(ref("it", pronoun="it"), scene)


@pytest.mark.parametrize("module", ["nlu.refer"])
def test_refer_imports_no_model(module):
    code = f"import sys, {module}; print(sorted({{'spacy', 'vosk', 'zenoh', 'pybullet'}} & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
