"""Typed demonstrations (agent/typed.py, typed moves in agent/session.py): each typed move is a
slide along a natural path at a hand's pace, sampled like the tracker, and typed words mean
what the person says."""

import math

import numpy as np
import pytest

from agent.core.learner import start_lesson
from agent.core.patterns import demo_series, holds
from agent.core.concepts import Pattern
from agent.core.preprocess import unobserved_fraction
from agent.dialogue import State
from agent.typed import (
    CLEARANCE_BLOCKS,
    FPS,
    SPEED_BLOCKS_S,
    Slide,
    Square,
    Typist,
    TypedMoveError,
    beside,
    overlap,
)
from sim.scene import scene_from_json

B = 0.05
TL = ("theme", "landmark")


def typist(*blocks, table=(1.2, 0.9)):
    return Typist([Square(i, x, y, yaw, B) for i, x, y, yaw in blocks], table, B)


def clean(t, slides, binding=None):
    """The demonstration of the slides without the tracker's jitter, and the typist."""
    for s in slides:
        t.add(s)
    import agent.typed as typed

    jitter, typed.JITTER_BLOCKS = typed.JITTER_BLOCKS, 0.0
    try:
        return t.demonstration(binding or {"theme": slides[0].mover}, source="test")
    finally:
        typed.JITTER_BLOCKS = jitter


def test_straight_slide_at_a_hands_pace():
    t = typist(("red", 0.0, -0.1, 0.0), ("green", 0.3, 0.3, 0.0))
    demo = clean(t, [Slide("red", (0.2, -0.1))])
    red = demo.pos[:, demo.index("red")]
    assert np.allclose(np.diff(demo.t), 1 / FPS)
    assert np.allclose(red[:, 1], -0.1)  # a straight line
    speed = np.linalg.norm(np.diff(red, axis=0), axis=1) * FPS / B  # block sizes per second
    assert speed[:3].max() < 0.5 and speed[-3:].max() < 0.5  # it starts and ends at rest
    assert 1.3 * SPEED_BLOCKS_S < speed.max() < 1.7 * SPEED_BLOCKS_S  # smoothstep: peak 1.5x the mean
    moving = demo.t[1:][speed > 0.01]
    assert moving[-1] - moving[0] == pytest.approx(4 / SPEED_BLOCKS_S, abs=0.1)  # 4 blocks at the mean speed
    # a hand speeds up and slows down: the noise handling does not take it for an interpolated gap
    assert unobserved_fraction(demo) == 0.0


def test_a_block_in_the_way_is_gone_round_the_shorter_way_and_never_touched():
    t = typist(("red", -0.2, 0.01, 0.0), ("green", 0.0, 0.0, 0.4), ("blue", 0.3, 0.3, 0.0))
    demo = clean(t, [Slide("red", (0.2, 0.0))])
    red, green = demo.pos[:, demo.index("red")], demo.pos[0, demo.index("green")]
    me, other = Square("red", 0, 0, 0.0, B), Square("green", *green, 0.4, B)
    assert all(overlap(me, *p, other) <= 1e-4 for p in red)
    assert np.linalg.norm(red - green, axis=1).min() == pytest.approx(CLEARANCE_BLOCKS * B, rel=0.05)
    assert red[:, 1].max() > 0.05  # green was a little south of the line: round its north side


def test_to_the_far_side_goes_round_the_same_way_as_before():
    # east of green, then west of it (through green: round it), then east again
    t = typist(("red", 0.0, -0.1, 0.0), ("green", 0.0, 0.0, 0.0))
    demo = clean(t, [Slide("red", (0.1, 0.0)), Slide("red", (-0.1, 0.0)), Slide("red", (0.1, 0.0))])
    rel = demo.pos[:, 0] - demo.pos[:, 1]
    angle = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    steps = np.diff(angle)
    assert np.all(steps >= -1e-3)  # always counter-clockwise, the way it began
    assert angle[-1] - angle[0] > 2 * math.pi  # once round and more
    me, green = Square("red", 0, 0, 0.0, B), Square("green", 0.0, 0.0, 0.0, B)
    assert all(overlap(me, *p, green) <= 1e-4 for p in rel)  # never into the green block
    far_side = rel[np.abs(rel[:, 0]) < 0.01]  # passing north and south of it
    assert np.linalg.norm(far_side, axis=1).min() >= CLEARANCE_BLOCKS * B * 0.99


def test_past_one_block_in_the_way_and_round_the_next():
    """The chat's default scene: 'move the red block around the blue block', 'it moves to the
    north of the blue block'. The straight line passes the green block, the way round it the
    blue one: the hand goes round both (it was refused: "the green block is in the way")."""
    t = typist(("red", 0.0, -0.1, 0.0), ("green", 0.0, 0.0, 0.0), ("blue", 0.3, 0.2, 0.0))
    demo = clean(t, [Slide("red", (0.3, 0.3))])
    red = demo.pos[:, demo.index("red")]
    assert np.linalg.norm(red[-1] - (0.3, 0.3)) < 1e-6
    for other in ("green", "blue"):
        centre = demo.pos[0, demo.index(other)]
        assert np.linalg.norm(red - centre, axis=1).min() >= CLEARANCE_BLOCKS * B * 0.96, other
    length = np.linalg.norm(np.diff(red, axis=0), axis=1).sum()
    assert length < 1.25 * np.linalg.norm(np.subtract((0.3, 0.3), (0.0, -0.1)))  # no long way round


def test_a_row_of_blocks_across_the_table_cannot_be_passed():
    t = typist(("red", 0.0, -0.2, 0.0), ("a", -0.1, 0.0, 0.0), ("b", 0.0, 0.0, 0.0), ("c", 0.1, 0.0, 0.0),
               table=(0.3, 0.9))
    with pytest.raises(TypedMoveError, match="is in the way of the red block"):
        t.add(Slide("red", (0.0, 0.2)))
    assert t.slides == []


def test_round_to_its_north_follows_the_circle():
    t = typist(("red", 0.1, 0.0, 0.0), ("green", 0.0, 0.0, 0.0))
    demo = clean(t, [Slide("red", (0.0, 0.1), around="green"), Slide("red", (0.0, -0.1), around="green", turn=-1)])
    rel = demo.pos[:, 0] - demo.pos[:, 1]
    assert np.allclose(np.linalg.norm(rel, axis=1), 0.1, atol=1e-4)  # a circle, 2 blocks out
    angle = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
    assert angle.max() == pytest.approx(math.pi / 2, abs=0.01)  # north, then clockwise back to the south
    assert angle[-1] == pytest.approx(-math.pi / 2, abs=0.01)


def test_two_blocks_in_the_way_are_gone_round_in_turn(make_session):
    # the chat scene: red two blocks south of green, blue to the north-east. To the north of blue
    # the straight way passes green and then blue itself: round green, then round blue. Before,
    # the way round green still ran into blue, the way round blue into green, and the move was
    # refused ("the green block is in the way"): the lesson began at the west of blue instead.
    s = make_session()
    s.handle_text("move the red block around the blue block")
    said = s.handle_text("it moves to the north of the blue block").texts
    assert said[0].startswith("OK, the red block slides to the north of the blue block"), said
    for line in ("now to its west", "now to its south", "now to its east"):
        assert s.handle_text(line).texts[0].startswith("OK"), line
    t = s.typist
    path = t.paths[0]
    me = Square("red", 0, 0, 0.0, B)
    for other in ("green", "blue"):
        assert all(overlap(me, *p, t.square_at(other)) <= 1e-4 for p in path), other
    assert np.allclose(path[-1], t.positions["blue"] + [0.0, 2 * B], atol=1e-6)
    gaps = [np.linalg.norm(path - t.positions[o], axis=1).min() / B for o in ("green", "blue")]
    assert gaps == pytest.approx([CLEARANCE_BLOCKS, CLEARANCE_BLOCKS], rel=0.02)  # round each, as a hand


@pytest.mark.parametrize("slide, reason", [
    (Slide("red", (0.3, 0.0)), "no room for the red block there: the green block is in the way"),
    (Slide("red", (0.7, 0.0)), "off the table"),
    (Slide("red", (-0.2, 0.0)), "is there already"),
])
def test_moves_that_cannot_be_made_say_why(slide, reason):
    t = typist(("red", -0.2, 0.0, 0.0), ("green", 0.3, 0.01, 0.0))
    with pytest.raises(TypedMoveError, match=reason):
        t.add(slide)
    assert t.slides == []


@pytest.mark.parametrize("yaw, adjacent", [(0.0, True), (0.3, True), (math.pi / 4, False)])
def test_next_to_is_face_to_face(yaw, adjacent):
    lm = Square("green", 0.0, 0.0, yaw, B)
    mover = Square("red", 0.0, 0.0, 0.0, B)
    p = beside(mover, np.array([0.3, 0.1]), lm, np.array([0.0, 0.0]))
    normal = p / np.linalg.norm(p)
    assert overlap(mover, *p, lm) < 0  # apart, not touching ...
    assert overlap(mover, *(p - normal * 0.11 * B), lm) > 0  # ... by at most a tenth of a block
    # straight out from a face of the landmark, in its own frame
    local = np.array([[math.cos(yaw), math.sin(yaw)], [-math.sin(yaw), math.cos(yaw)]]) @ p
    assert min(abs(local[0]), abs(local[1])) < 1e-9 and local[0] > 0
    # adjacent in qdc's bounds (1.2 blocks) unless a straight block cannot come that close to a turned one
    assert (np.linalg.norm(p) <= 1.2 * B) == adjacent


# --- typed moves in the session ---------------------------------------------------------------

def pattern(key):
    """'step qtc_c3(theme,landmark) =' -> the Pattern."""
    template, rest = key.split(" ", 1)
    feature, rest = rest.split("(", 1)
    roles, rest = rest.split(")", 1)
    op, *value = rest.split()
    return Pattern(template, feature, tuple(roles.split(",")), op, value[0] if value else None)


def say(s, *lines):
    return [s.handle_text(line) for line in lines]


def test_it_on_the_first_move_is_the_block_the_request_moves(make_session):
    s = make_session()
    _, r = say(s, "push the blue one toward the green one", "move it 2 blocks to the left")
    assert r.texts == ["OK, the blue block slides 2 blocks west (1 move so far). What next? Say 'done' when you "
                       "have finished."]
    assert np.allclose(s.typist.positions["blue"], [0.2, 0.2]) and np.allclose(s.typist.positions["green"], [0, 0])


@pytest.mark.parametrize("line, blocks, direction", [
    ("now 2 blocks up", 2, (0, 1)), ("then 4 blocks to the left", 4, (-1, 0)),
    ("move it 4 more blocks to the left", 4, (-1, 0)), ("nudge it one block right", 1, (1, 0)),
    ("move it down 3", 3, (0, -1)), ("slide it a block to the right", 1, (1, 0)),
])
def test_a_count_is_kept(make_session, line, blocks, direction):
    s = make_session()
    say(s, "push the blue block toward the green block", "move it 2 blocks down")
    before = s.typist.positions["blue"].copy()
    (r,) = say(s, line)
    assert s.state is State.RECORDING and len(s.typist.slides) == 2, r.texts
    assert np.allclose(s.typist.positions["blue"] - before, np.array(direction) * blocks * B)
    assert f"{blocks} block{'s' if blocks > 1 else ''}" in r.texts[0]


@pytest.mark.parametrize("request_, line, blocks, sign", [
    ("move the red block toward the blue block", "it moves 3 blocks closer to the blue block", 3, -1),
    ("move the red block toward the blue block", "now 2 blocks nearer to it", 2, -1),
    ("move the red block away from the blue block", "it moves 4 blocks farther from the blue block", 4, 1),
    ("move the red block away from the blue block", "move it 2 blocks away from the blue block", 2, 1),
])
def test_closer_to_or_farther_from_with_a_count_is_a_place(make_session, request_, line, blocks, sign):
    """How a person types a demonstration of toward or away from in the chat's default scene: a
    count makes the path word a place, straight along the line to or from the block (it was
    refused: 'That is what I am asking you to show me')."""
    s = make_session()
    _, r = say(s, request_, line)
    assert s.state is State.RECORDING and len(s.typist.slides) == 1, r.texts
    word = "closer to" if sign < 0 else "farther from"
    assert r.texts[0].startswith(f"OK, the red block slides {blocks} blocks {word} the blue block"), r.texts
    start, end, blue = s.typist.start["red"], s.typist.positions["red"], s.typist.positions["blue"]
    gap = np.linalg.norm(start - blue)
    assert np.linalg.norm(end - blue) == pytest.approx(gap + sign * blocks * B)
    (dx, dy), (bx, by) = end - start, blue - start
    assert abs(dx * by - dy * bx) < 1e-9  # on the line through the blue block


def test_closer_than_the_blocks_are_apart_and_no_count_are_refused_with_a_way_to_say_it(make_session):
    s = make_session()
    _, r = say(s, "move the red block toward the blue block", "it moves closer to the blue block")
    assert "'now 2 blocks closer to the blue block'" in r.texts[0], r.texts
    (r,) = say(s, "it moves 9 blocks closer to the blue block")
    assert r.texts[0] == ("I can't make that move: the red block is only 8.5 blocks from the blue block (centre to "
                          "centre), so it would run into it; say fewer blocks, or 'next to the blue block'.")
    assert s.typist is None or not s.typist.slides


def test_a_default_distance_is_said(make_session):
    s = make_session()
    _, r = say(s, "push the blue block toward the green block", "move it left")
    assert r.texts[0].startswith("OK, the blue block slides 2 blocks west")


def test_several_moves_in_one_line_all_or_none(make_session):
    s = make_session()
    _, r = say(s, "move the red block around the green block",
               "move it to the east of the green block and then to its north, then to its west")
    assert len(s.typist.slides) == 3 and "(3 moves so far)" in r.texts[0]
    (r,) = say(s, "now to its south and then 30 blocks to the left")
    assert len(s.typist.slides) == 3 and r.texts[0].startswith("I can't make that move: ")  # nothing added
    assert np.allclose(s.typist.positions["red"], [-0.1, 0.0])


def test_a_whole_request_of_another_action_before_any_move_is_taken_instead(make_session):
    """Asked to show "past" (misheard, or the person changed their mind), "move the red block around
    the green block" is the request now: the agent asks to be shown around, and the moves that follow
    teach around. It used to answer 'I can't follow "around" in a typed move' and keep waiting for
    past. With "it", or of the action being taught, it is still a move that cannot be typed."""
    s = make_session()
    (r,) = say(s, "move the red block past the green block")
    assert r.texts == ["Can you show me what past means?"]
    (r,) = say(s, "move the red block past the green block")
    assert s.pending.concept == "past" and "That is what I am asking you to show me" in r.texts[0], r.texts
    (r,) = say(s, "move it around the green block")
    assert s.pending.concept == "past" and "I can't follow" in r.texts[0], r.texts
    (r,) = say(s, "move the red block around the green block")
    assert r.texts == ["Can you show me what around means?"] and s.pending.concept == "around"
    assert s.state is State.AWAIT_DEMO
    said = say(s, "move it to the east of the green block", "now to its north", "now to its west", "now to its south",
               "done")
    assert s.state is State.VERIFYING and said[-1].texts[-1].startswith("So around means"), said[-1].texts


def test_two_counted_directions_in_one_line_are_two_moves(make_session):
    """'now 2 blocks west and 1 block north' goes 2 west and then 1 north (it was read as one
    diagonal with the last count: "1 block northwest", and the next move ran into a block)."""
    s = make_session()
    _, r = say(s, "move the red block around the green block", "move it to the north of the green block")
    assert r.texts[0].startswith("OK, the red block slides"), r.texts
    start = np.array(s.typist.positions["red"])
    (r,) = say(s, "now 2 blocks west and 1 block north")
    assert "(3 moves so far)" in r.texts[0], r.texts  # the one to the north, then these two
    assert np.allclose(np.array(s.typist.positions["red"]) - start, [-2 * B, 1 * B])


@pytest.mark.parametrize("line, reason", [
    ("move it around the green block", "That is what I am asking you to show me"),
    ("push it toward the blue block", "I can't follow \"toward\" in a typed move"),
    # the words the person used, and the example that says the same as a place
    ("slide it closer to the blue block", "I can't follow \"closer to\" in a typed move: it says how the block "
     "moves, not where it ends up. Tell me the place it goes to, for example 'move the red block to the north of "
     "the green block', 'now 2 blocks to the left' or 'now 2 blocks closer to the green block'"),
    ("put it on the blue block", "typed moves slide blocks on the table"),
    ("move it left and right", "it cannot go both west and east"),
    ("wiggle it a bit", "I don't know the word \"wiggle\""),
    ("blah blah", "I don't know the word \"blah\", so"),  # a word said twice is named once
    ("move it " + "x" * 300, "I don't know the word \"xxxxxxxxxxxxxxxxxxxx...\", so"),  # a long one cut short
    ("move it 12 blocks up", "off the table"),
])
def test_a_move_that_cannot_be_read_is_refused_with_a_reason(make_session, line, reason):
    s = make_session(scene=scene_from_json({
        "schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": B,
        "objects": [{"id": "red", "colour": "red", "position": [0.0, 0.2]},
                    {"id": "green", "colour": "green", "position": [0.0, 0.0]},
                    {"id": "blue", "colour": "blue", "position": [0.0, 0.32]}]}))
    say(s, "move the red block around the green block", "move it to the east of the green block")
    (r,) = say(s, line)
    assert reason in r.texts[0] and r.acts[-1].expects.value == "demonstration"
    assert len(s.typist.slides) == 1 and s.state is State.RECORDING


def test_round_to_its_north_in_words(make_session):
    s = make_session()
    _, r = say(s, "move the red block around the green block", "push it round to the east of the green block")
    assert r.texts[0].startswith("OK, the red block slides round the green block to the east of the green block")
    assert s.typist.slides[0].around == "green"
    (r,) = say(s, "now clockwise to its north")
    assert s.typist.slides[1].turn == -1 and s.typist.slides[1].around == "green"


def test_what_is_mined_is_what_was_shown(make_session):
    """A typed 'around' (east, north, west, south of the green block): the green block stays
    put, the red block keeps moving, keeps about the same distance and goes round one way;
    nothing about orientation (typed moves turn nothing)."""
    s = make_session()
    say(s, "move the red block around the green block", "move the red block to the east of the green block",
        "now to its north", "now to its west", "now to its south")
    demo = s._typed_demo()
    assert demo.yaw is None
    series = demo_series(demo, TL)
    for key, fraction in [("always mos(landmark) = s", 1.0), ("always mos(theme) = m", 1.0),
                          ("step qtc_c3(theme,landmark) =", 1.0), ("always qdc(theme,landmark) = close", 1.0),
                          ("always qtc_c3(theme,landmark) = +", 1.0)]:
        p = pattern(key)
        assert holds(p, series.series[(p.feature, p.roles)])[0] == pytest.approx(fraction), key
    assert not any(m.pattern.feature == "turn" for m in start_lesson([demo], TL).mined)


def test_the_voice_context_of_a_demonstration_names_the_block_it_moves(make_session, chat_scene):
    """What the recognizer's choice is told while a demonstration is awaited (agent.voice.agent_context):
    the request's theme before any move, the block moved last after one; nothing outside a
    demonstration. A spoken move heard with another colour is then read as about that block."""
    from types import SimpleNamespace

    from agent.voice import agent_context

    s = make_session()
    context = agent_context(SimpleNamespace(sessions={"a": s}), chat_scene)
    assert context("a", "utterance").mover is None
    say(s, "push the blue one toward the green one")
    assert context("a", "demonstration").mover == "blue" and context("a", "yes_no").mover is None
    say(s, "move the green block 1 block to the left")
    assert context("a", "demonstration").mover == "green"
    assert context("b", "demonstration").mover is None  # no such session: the scene alone


def test_the_voice_context_of_a_demonstration_says_how_the_last_move_was_said(make_session, chat_scene):
    """Whether the person said their last move of the demonstration relative to a block (agent.voice.
    agent_context's Context.relative, from Session.last_move_relative): unknown before the first move,
    True after "to the east of the blue block", False after "two blocks up", unknown again once the
    demonstration is over; nothing outside a demonstration."""
    from types import SimpleNamespace

    from agent.voice import agent_context

    s = make_session()
    context = agent_context(SimpleNamespace(sessions={"a": s}), chat_scene)
    say(s, "push the blue one toward the green one")
    assert context("a", "demonstration").relative is None
    say(s, "move it to the east of the green block")
    assert context("a", "demonstration").relative is True and context("a", "yes_no").relative is None
    say(s, "now move it 2 blocks up")
    assert context("a", "demonstration").relative is False
    say(s, "now to its north")
    assert context("a", "demonstration").relative is True
    say(s, "cancel")
    assert context("a", "demonstration").relative is None
