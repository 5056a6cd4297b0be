"""Tests of nlu/parse.py and nlu/lexicon.py on the real spaCy model (fixture `parser`)."""

from __future__ import annotations

import json

import pytest

from nlu import lexicon
from nlu.answers import Answer
from nlu.parse import RULES, Command, Move, ParseError, Parser, Request, Unknown

# text, verb, theme colours, landmark colours, path, manner, concept name
REQUESTS = [
    ("move the red block around the green block", "move", ("red",), ("green",), "around", None, "around"),
    # a colour before a determiner modifies nothing (speech recognition heard "move" as "blue")
    ("blue the red block around the green block", "move", ("red",), ("green",), "around", None, "around"),
    ("can you slide the red block around the green one clockwise?", "slide", ("red",), ("green",), "around", "clockwise", "around clockwise"),
    ("push the blue cube toward the yellow block", "push", ("blue",), ("yellow",), "toward", None, "toward"),
    ("move the red block away from the green block", "move", ("red",), ("green",), "away_from", None, "away_from"),
    ("put the red block next to the green block", "put", ("red",), ("green",), "next_to", None, "next_to"),
    ("slide red past green", "slide", ("red",), ("green",), "past", None, "past"),
    ("lean the red block against the green block", "lean", ("red",), ("green",), "against", None, "lean against"),
    ("stack the blue block on the red block", "stack", ("blue",), ("red",), "on", None, "on"),
    ("move it behind the green one", "move", (), ("green",), "behind", None, "behind"),
    # the small model reads 'clockwise' as the object of 'around' here
    ("move the red block around the green block clockwise", "move", ("red",), ("green",), "around", "clockwise", "around clockwise"),
    ("move the red block clockwise around the green block", "move", ("red",), ("green",), "around", "clockwise", "around clockwise"),
    ("Please move the red block round the green block counter-clockwise.", "move", ("red",), ("green",), "around", "counterclockwise", "around counterclockwise"),
    ("move red around green anticlockwise", "move", ("red",), ("green",), "around", "counterclockwise", "around counterclockwise"),
    ("let's move the red block around the green block counterclockwise", "move", ("red",), ("green",), "around", "counterclockwise", "around counterclockwise"),
    ("slide the red block around the green block in a clockwise direction", "slide", ("red",), ("green",), "around", "clockwise", "around clockwise"),
    ("Move red block around green block.", "move", ("red",), ("green",), "around", None, "around"),
    ("move the red block so that it goes around the green block", "move", ("red",), ("green",), "around", None, "around"),
    ("move the red block round and round the green block", "move", ("red",), ("green",), "around", None, "around"),
    ("could you please push red towards green", "push", ("red",), ("green",), "toward", None, "toward"),
    # politeness is no new word to learn ("around kindly")
    ("could you kindly move the red block around the green block", "move", ("red",), ("green",), "around", None, "around"),
    ("push the red one towards the green one slowly", "push", ("red",), ("green",), "toward", "slowly", "toward slowly"),
    ("I want you to drag the yellow cube away from the blue one slowly", "drag", ("yellow",), ("blue",), "away_from", "slowly", "away_from slowly"),
    ("can you push the red block away from the blue one, please?", "push", ("red",), ("blue",), "away_from", None, "away_from"),
    ("shove the yellow cube past the red cube", "shove", ("yellow",), ("red",), "past", None, "past"),
    ("move the purple block past the orange block", "move", ("purple",), ("orange",), "past", None, "past"),
    ("now slide the red one past the green one quickly", "slide", ("red",), ("green",), "past", "quickly", "past quickly"),
    ("slide the red block back and forth past the green block", "slide", ("red",), ("green",), "past", "back_and_forth", "past back_and_forth"),
    ("lean red against green", "lean", ("red",), ("green",), "against", None, "lean against"),
    ("push the red block against the blue block", "push", ("red",), ("blue",), "against", None, "against"),
    ("move the red block up against the green block", "move", ("red",), ("green",), "against", None, "against"),
    ("stack blue on red", "stack", ("blue",), ("red",), "on", None, "on"),
    ("place the red block on top of the green block", "place", ("red",), ("green",), "on", None, "on"),
    ("put the yellow one on the red one", "put", ("yellow",), ("red",), "on", None, "on"),
    ("take the red block off the green block", "take", ("red",), ("green",), "off", None, "off"),
    ("set the red block down beside the blue block", "set", ("red",), ("blue",), "next_to", None, "next_to"),
    ("put the red block near the blue block", "put", ("red",), ("blue",), "near", None, "near"),
    ("move the red block in front of the green block", "move", ("red",), ("green",), "in_front_of", None, "in_front_of"),
    ("move the red block to the left of the green block", "move", ("red",), ("green",), "left_of", None, "left_of"),
    ("carry the green block over to the red block", "carry", ("green",), ("red",), "to", None, "to"),
    ("could you move the green cube along the blue cube", "move", ("green",), ("blue",), "along", None, "along"),
    ("put the red block between the green and blue blocks", "put", ("red",), ("green", "blue"), "between", None, "between"),
    ("move that block around the green one", "move", (), ("green",), "around", None, "around"),
    ("slide the other one toward it", "slide", (), (), "toward", None, "toward"),
    ("why don't you move the red block around the green block", "move", ("red",), ("green",), "around", None, "around"),
    ("move the red block towards the green block straight", "move", ("red",), ("green",), "toward", "straight", "toward straight"),
    ("turn the red block clockwise", "turn", ("red",), None, None, "clockwise", "turn clockwise"),
    ("rotate the red block", "rotate", ("red",), None, None, None, "rotate"),
    ("red block around the green block", "move", ("red",), ("green",), "around", None, "around"),
]


@pytest.mark.parametrize("text, verb, theme, landmark, path, manner, concept", REQUESTS)
def test_parse_request_predicate(parser, text, verb, theme, landmark, path, manner, concept):
    utt = parser.parse(text)
    assert isinstance(utt, Request), utt
    pred = utt.predicate
    assert pred.verb == verb
    assert pred.theme is not None and pred.theme.colours == theme
    if landmark is None:
        assert pred.landmark is None
    else:
        assert pred.landmark is not None and pred.landmark.colours == landmark
    assert (pred.path, pred.manner, pred.concept_name) == (path, manner, concept)
    assert pred.goal is None
    assert pred.unknown_words == ()


# text, verb, shape, count, member colours (None: no members said), concept name
GOALS = [
    ("build a row of blocks", "build", "row", None, (), "row"),
    ("make a stack of three blocks", "make", "stack", 3, (), "stack"),
    ("stack the blocks", "stack", "stack", None, (), "stack"),
    ("line up the blocks", "line", "row", None, (), "row"),
    ("line the blocks up", "line", "row", None, (), "row"),
    ("put the blocks in a row", "put", "row", None, (), "row"),
    ("build a tower with the red, green and blue blocks", "build", "stack", None, ("red", "green", "blue"), "stack"),
    ("make a row with the red green and blue blocks", "make", "row", None, ("red", "green", "blue"), "row"),
    ("make a stack of three", "make", "stack", 3, None, "stack"),
    ("put three blocks in a row", "put", "row", 3, (), "row"),
    ("arrange the blocks in a line", "arrange", "row", None, (), "row"),
    ("stack the red and blue blocks", "stack", "stack", None, ("red", "blue"), "stack"),
    ("build a tower of four blocks", "build", "stack", 4, (), "stack"),
    ("line up three blocks", "line", "row", 3, (), "row"),
    ("pile up the blocks", "pile", "pile", None, (), "pile"),
]


@pytest.mark.parametrize("text, verb, shape, count, members, concept", GOALS)
def test_parse_goal_predicate(parser, text, verb, shape, count, members, concept):
    utt = parser.parse(text)
    assert isinstance(utt, Request), utt
    pred = utt.predicate
    assert (pred.verb, pred.concept_name, pred.roles) == (verb, concept, ("set",))
    assert pred.theme is None and pred.landmark is None and pred.path is None
    assert pred.goal is not None and (pred.goal.shape, pred.goal.count) == (shape, count)
    if members is None:
        assert pred.goal.members is None
    else:
        assert pred.goal.members is not None and pred.goal.members.plural and pred.goal.members.colours == members


@pytest.mark.parametrize("text, words, concept", [
    ("move the red block zigzag around the green block", ("zigzag",), "around zigzag"),
    ("move the red block in a zigzag toward the green block", ("zigzag",), "toward zigzag"),
    ("push the red one towards the green one slowly and carefully", ("carefully",), "toward slowly carefully"),
])
def test_parse_unknown_words_listed(parser, text, words, concept):
    """Words the lexicon does not know are listed, and end the concept's name after its known
    parts (like a manner): what they add is what a demonstration of that name shows."""
    pred = parser.parse(text).predicate
    assert pred.unknown_words == words and pred.new_words == words
    assert pred.concept_name == concept


@pytest.mark.parametrize("text, verb, concept", [("wiggle the red block", "wiggle", "wiggle"),
                                                 ("wiggle the red block carefully", "wiggle", "wiggle carefully"),
                                                 ("zigzagging the red block toward the green block", "zigzag",
                                                  "zigzag toward")])
def test_parse_unknown_verb_names_new_concept(parser, text, verb, concept):
    pred = parser.parse(text).predicate
    assert pred.verb == verb and pred.concept_name == concept and pred.unknown_words[0].startswith(verb)
    assert verb not in pred.new_words


@pytest.mark.parametrize("text, concept", [("what does toward zigzag mean", "toward zigzag"),
                                           ("forget wiggle carefully", "wiggle carefully"),
                                           ("what does around clockwise mean", "around clockwise")])
def test_parse_commands_name_concepts_with_new_words(parser, text, concept):
    assert parser.parse(text).concept == concept


@pytest.mark.parametrize("text", ["move the red block around the green block clockwise"])
def test_parse_rules_fix_model_misparse(parser, nlp, text):
    deps = {t.text: t.dep_ for t in nlp(text)}
    # The pinned model's own reading, which the rule layer exists to overrule.
    assert deps["clockwise"] == "pobj"
    pred = parser.parse(text).predicate
    assert (pred.path, pred.manner, pred.landmark.colours) == ("around", "clockwise", ("green",))
    assert pred.landmark.text == "the green block"


@pytest.mark.parametrize("text, theme_relation, relatum", [
    ("move the block left of the green one around the blue one", "left_of", ("green",)),
    ("move the one that is next to the red block toward the blue block", "next_to", ("red",)),
])
def test_parse_relative_theme(parser, text, theme_relation, relatum):
    pred = parser.parse(text).predicate
    assert pred.theme.relation == theme_relation and pred.theme.relatum.colours == relatum
    assert pred.landmark.colours == ("blue",)


@pytest.mark.parametrize("text", ["can you slide the red block around the green one clockwise?"])
def test_parse_voxml_is_json(parser, text):
    doc = parser.parse(text).predicate.to_voxml()
    assert json.loads(json.dumps(doc)) == doc
    assert doc["pred"] == "slide" and doc["concept"] == "around clockwise"
    assert doc["path"] == "around" and doc["manner"] == "clockwise"
    assert [a["role"] for a in doc["args"]] == ["theme", "landmark"]
    assert doc["args"][0]["colours"] == ["red"] and doc["args"][1]["noun"] == "one"


# text, expects, relation, landmark colours or pronoun, direction, distance, theme given
MOVES = [
    ("move the red block to the north of the green block", None, "north_of", ("green",), None, None, True),
    ("now to its east", None, "east_of", "it", None, None, False),
    ("put it next to the blue one", "demonstration", "next_to", ("blue",), None, None, True),
    ("now next to the green block", None, "next_to", ("green",), None, None, False),  # 'next' is not a filler here
    ("move it left", None, None, None, "w", None, True),
    ("move it two blocks to the left", None, None, None, "w", 2, True),
    ("then to the left of it", None, "left_of", "it", None, None, False),
    ("move the red block north", None, None, None, "n", None, True),
    ("to the south of the green block", None, "south_of", ("green",), None, None, False),
    ("right", "demonstration", None, None, "e", None, False),
    ("move the red block to the left of the green block", "demonstration", "left_of", ("green",), None, None, True),
]


@pytest.mark.parametrize("text, expects, relation, landmark, direction, distance, has_theme", MOVES)
def test_parse_move_step(parser, text, expects, relation, landmark, direction, distance, has_theme):
    utt = parser.parse(text, expects=expects)
    assert isinstance(utt, Move), utt
    assert (utt.relation, utt.direction, utt.distance, utt.is_done) == (relation, direction, distance, False)
    assert (utt.theme is not None) == has_theme
    if landmark is None:
        assert utt.landmark is None
    elif landmark == "it":
        assert utt.landmark.pronoun == "it"
    else:
        assert utt.landmark.colours == landmark


@pytest.mark.parametrize("text, cardir", [("move it left", "w"), ("now to its east", "e"), ("put it behind the green one", "n")])
def test_parse_move_cardir(parser, text, cardir):
    assert parser.parse(text, expects="demonstration").cardir == cardir


@pytest.mark.parametrize("text, expects, kind", [
    ("done", "demonstration", Move), ("done", None, Command), ("put it next to the blue one", None, Request),
    ("right", None, Answer), ("right", "yes_no", Answer), ("move it right", None, Move),
    ("no, it moves closer", "yes_no", Answer), ("move the red block around the green block", "demonstration", Request),
])
def test_parse_expectation_decides(parser, text, expects, kind):
    utt = parser.parse(text, expects=expects)
    assert isinstance(utt, kind), utt
    if kind is Move and text == "done":
        assert utt.is_done


COMMANDS = [
    ("show it again", "again", None, None),
    ("can you show it again?", "again", None, None),
    ("Now do it in a new scene.", "again", "do", None),  # what a newcomer said after the first performance
    ("try it in a new scene", "again", "do", None),
    ("that's enough questions", "enough", None, None),
    ("That's enough.", "enough", None, None),
    ("forget around", "forget", "around", "around"),
    ("forget around clockwise", "forget", "around clockwise", "around clockwise"),
    ("cancel", "cancel", None, None),
    ("never mind", "cancel", None, None),
    ("forget it", "cancel", None, None),
    ("what does around mean", "explain", "around", "around"),
    ("What does slide around clockwise mean?", "explain", "slide around clockwise", "around clockwise"),
    ("what do you know about rows", "explain", "rows", "row"),
    ("what do you know", "list", None, None),
    ("what have you learned?", "list", None, None),
    ("done", "done", None, None),
    ("I'm done", "done", None, None),
    ("help", "help", None, None),
    ("/help", "help", None, None),
    ("how do I show you?", "help", None, None),
    ("ok, stop asking questions", "enough", None, None),
    ("hello", "greet", None, None),
    ("Hi there!", "greet", None, None),
    ("what blocks are there?", "scene", None, None),
    ("What do you see?", "scene", None, None),
    ("what did you do?", "recap", None, None),
    ("what do you mean?", "clarify", None, None),
    ("what does that mean", "clarify", None, None),
    ("huh?", "clarify", None, None),
    ("I don't understand the question", "clarify", None, None),
]


@pytest.mark.parametrize("text, colours", [("where is the red block?", ("red",)), ("where is it", ()),
                                           ("where are the blue and green blocks", ("blue", "green"))])
def test_parse_where_is_names_the_block(parser, text, colours):
    utt = parser.parse(text, expects="demonstration")
    assert isinstance(utt, Command) and utt.kind == "scene" and utt.ref is not None and utt.ref.colours == colours


# the moves of a typed demonstration, as newcomers type them (issue 13)
@pytest.mark.parametrize("text, direction, distance, relation, via, turn, n_more", [
    ("now 2 blocks up", "n", 2, None, None, None, 0),
    ("then 4 blocks to the left", "w", 4, None, None, None, 0),
    ("move it 4 more blocks to the left", "w", 4, None, None, None, 0),
    ("move it up 3", "n", 3, None, None, None, 0),
    ("move it a block to the left", "w", 1, None, None, None, 0),
    ("move it left by 2 blocks", "w", 2, None, None, None, 0),
    ("a bit to the left", "w", 1, None, None, None, 0),
    ("nudge it a little bit up", "n", 1, None, None, None, 0),
    ("move it up and to the left", "nw", None, None, None, None, 0),
    ("move it 3 blocks to the left of the green block", None, 3, "left_of", None, None, 0),
    ("move it round to its north", None, None, "north_of", "around", None, 0),
    ("now around to the west of the green block", None, None, "west_of", "around", None, 0),
    ("move it clockwise to its west", None, None, "west_of", None, "clockwise", 0),
    ("then to its north, then to its west", None, None, "north_of", None, None, 1),
    ("move the red block to the left of the green block and then up", None, None, "left_of", None, None, 1),
    # each direction with its own count: one move after the other, not one diagonal that lost a count
    ("now 2 blocks east and 1 block north", "e", 2, None, None, None, 1),
    ("3 blocks left, 2 blocks up", "w", 3, None, None, None, 1),
    ("move it 2 blocks up and to the left", "nw", 2, None, None, None, 0),
])
def test_parse_typed_moves_as_newcomers_type_them(parser, text, direction, distance, relation, via, turn, n_more):
    utt = parser.parse(text, expects="demonstration")
    assert isinstance(utt, Move) and utt.problem is None, utt
    assert (utt.direction, utt.distance, utt.relation, utt.via, utt.turn, len(utt.more)) == \
        (direction, distance, relation, via, turn, n_more)


def test_parse_a_move_that_contradicts_itself_says_so(parser):
    utt = parser.parse("move it left and right", expects="demonstration")
    assert isinstance(utt, Move) and utt.problem == "it cannot go both west and east"


@pytest.mark.parametrize("text, kind, arg, concept", COMMANDS)
def test_parse_command(parser, text, kind, arg, concept):
    utt = parser.parse(text)
    assert isinstance(utt, Command), utt
    assert (utt.kind, utt.arg, utt.concept) == (kind, arg, concept)


@pytest.mark.parametrize("text, kind, correction", [
    ("yes", "yes", None), ("no, it moves closer", "no", "it moves closer"), ("I don't know", "unknown", None),
])
def test_parse_delegates_answers(parser, text, kind, correction):
    utt = parser.parse(text)
    assert isinstance(utt, Answer) and (utt.kind, utt.correction) == (kind, correction)


@pytest.mark.parametrize("text, reason", [("", "empty"), ("good grief", "not understood"), ("the red one", "no action verb")])
def test_parse_unknown(parser, text, reason):
    utt = parser.parse(text)
    assert isinstance(utt, Unknown) and utt.reason == reason


@pytest.mark.parametrize("text, colours, pronoun", [
    ("the red one", ("red",), None), ("the other one", (), "other"), ("it", (), "it"), ("blue", ("blue",), None),
])
def test_parse_reference(parser, text, colours, pronoun):
    ref = parser.reference(text)
    assert ref is not None and (ref.colours, ref.pronoun) == (colours, pronoun)


@pytest.mark.parametrize("text", ["move the red block around the green block and then dance"])
def test_parse_reference_rejects_a_sentence(parser, text):
    assert parser.reference(text) is None


@pytest.mark.parametrize("expects", ["maybe", "YES_NO"])
def test_parse_rejects_unknown_expectation(parser, expects):
    with pytest.raises(ParseError, match="expects must be one of"):
        parser.parse("yes", expects=expects)


@pytest.mark.parametrize("text", ["move the red block"])
def test_parse_closed_parser_raises(nlp, text):
    p = Parser(nlp=nlp)
    with pytest.raises(ParseError, match="closed"):
        p.parse(text)
    with p:
        assert isinstance(p.parse(text), Request)
    with pytest.raises(ParseError, match="closed"):
        p.parse(text)


@pytest.mark.parametrize("label", ["VERB", "PATH", "MANNER", "COLOUR", "NOUN", "SHAPE", "DIR", "FILLER"])
def test_parse_rule_table_covers_lexicon(label):
    labels = {r.label for r in RULES}
    assert label in labels
    assert len({(r.label, r.phrase) for r in RULES}) == len(RULES)


@pytest.mark.parametrize("word", ["clockwise", "counter", "anticlockwise", "around", "towards", "row", "stack",
                                  "red", "cube", "enough", "forget", "yes", "nope", "dunno", "between", "lean"])
def test_lexicon_all_words_has_vocabulary(word):
    words = lexicon.all_words()
    assert word in words
    assert all(w == w.lower() and " " not in w for w in words)


@pytest.mark.parametrize("text, expected", [
    ("That's enough questions!", "that is enough questions"),
    ("I don't know", "i do not know"),
    ("I’m done", "i am done"),
    ("can't", "can not"),
])
def test_text_normalise(text, expected):
    from nlu.text import normalise

    assert normalise(text) == expected


@pytest.mark.parametrize("entries", [
    (lexicon.Entry("a", ("x",)), lexicon.Entry("a", ("y",))),
    (lexicon.Entry("a", ("x",)), lexicon.Entry("b", ("x",))),
])
def test_lexicon_duplicate_fails(entries):
    with pytest.raises(lexicon.LexiconError):
        lexicon._check_unique("test", entries)


def test_parse_colours_coordinate_only_with_and_or_a_comma(parser):
    (theme,) = [parser.parse("move the red and the blue blocks next to the green block").predicate.theme]
    assert theme.colours == ("red", "blue") and theme.plural
    theme = parser.parse("move red the blue block past the green block").predicate.theme
    assert theme.colours == ("blue",) and not theme.plural


def test_parse_between_names_two_grounds(parser):
    """A path of two grounds keeps both ("between the red block and the green block" kept only the
    red block), in a request and in a typed step; one named block stays one."""
    for text in ["move the blue block between the red block and the green block",
                 "put the blue block between the red and green blocks", "slide the blue one between red and green"]:
        pred = parser.parse(text).predicate
        assert pred.roles == ("theme", "landmark", "landmark2"), text
        assert [r.colour for r in pred.landmarks] == ["red", "green"], text
        assert [a["role"] for a in pred.to_voxml()["args"]] == ["theme", "landmark", "landmark2"]
    pred = parser.parse("move the blue block between the red block").predicate
    assert pred.roles == ("theme", "landmark") and [r.colour for r in pred.landmarks] == ["red"]
    assert parser.parse("move the red block around the green block and the blue block").predicate.roles == \
        ("theme", "landmark")
    move = parser.parse("now between the red block and the green block", expects="demonstration")
    assert isinstance(move, Move) and move.relation == "between", move
    assert [r.colour for r in move.landmarks] == ["red", "green"]
