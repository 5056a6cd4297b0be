"""Which parts of a grouped question a person says are wrong (nlu/parts.py)."""

import pytest

from nlu.parts import parse_parts

PARTS = ["the green block is always stationary", "the red block is always moving",
         "the red block is always about the same distance from the green block",
         "the red block always moves in the same direction relative to the green block"]


@pytest.mark.parametrize("text,wrong", [
    ("the second", {1}), ("2", {1}), ("2 and 3", {1, 2}), ("number two and four", {1, 3}), ("three", {2}),
    ("the first two", {0, 1}), ("the last two", {2, 3}), ("the last one", {3}), ("the third and the last", {2, 3}),
    ("all of them", {0, 1, 2, 3}), ("none", set()), ("none of them", set()),
    ("the for", {3}), ("to", {1}),
    ("one", {0}), ("one and three", {0, 2}), ("three and one", {0, 2}), ("part one", {0}), ("the first one", {0}),
    ("the distance one", {2}), ("the one about the direction", {3}),
    ("the distance changes", {2}), ("no it does not keep the same distance", {2}),
])
def test_parts_named_by_number_order_or_words(text, wrong):
    assert parse_parts(text, PARTS) == wrong


@pytest.mark.parametrize("text", ["I do not know", "the red block", "hmm", ""])
def test_parts_not_named_is_none(text):
    assert parse_parts(text, PARTS) is None


@pytest.mark.parametrize("text,wrong", [("none of them are right", {0, 1, 2, 3}), ("nothing is right", {0, 1, 2, 3}),
                                        ("none of them", set()), ("none of them is wrong", set()),
                                        ("all but the first", {1, 2, 3}), ("everything except 2 and 3", {0, 3}),
                                        ("all except the distance", {0, 1, 3}), ("not the first", None)])
def test_none_right_all_but_and_not_say_what_a_person_means(text, wrong):
    parts = ["the green block is stationary", "the red block is moving", "the distance stays the same",
             "it goes the same way"]
    assert parse_parts(text, parts) == wrong
