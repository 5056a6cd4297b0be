"""Saying where a typed demonstration begins ("first put the red block to the north of the blue
block", "it starts next to the blue block"): nlu/parse.py `Move.setup`, agent/typed.py
`Typist.place`, agent/session.py. The block is put there before the recording starts, the agent
says where in words, and the demonstration the learner sees begins there: it no longer holds the
approach from wherever the block stood."""

import io
from pathlib import Path

import numpy as np
import pytest

from agent.dialogue import State

# the default chat scene (agent.app.CHAT_SCENE): the red block starts 8.5 blocks from the blue one


def _type(session, lines):
    reply = None
    for line in lines:
        reply = session.handle_text(line)
    return reply


def _start_of(demo, mover, landmark):
    """Where `mover` stands against `landmark` in the demonstration's first frame: (distance in
    blocks, compass bearing in degrees, 0 north, 90 east)."""
    d = demo.pos[0, demo.index(mover)] - demo.pos[0, demo.index(landmark)]
    return float(np.hypot(*d)) / demo.block_size, float(np.degrees(np.arctan2(d[0], d[1]))) % 360


@pytest.mark.parametrize("line, bearing", [
    ("first put the red block to the north of the blue block", 0),
    ("it starts to the north of the blue block", 0),
    ("start with it to the west of the blue block", 270),
    ("begin with the red block south of the blue block", 180),
    ("to start, put it to the east of the blue block", 90),
    ("put it to the north of the blue block to begin with", 0),
    ("at the start it is to the west of the blue block", 270),
    ("the red block started 3 blocks south of the blue block", 180),
])
def test_a_setup_puts_the_block_where_the_demonstration_begins(make_session, line, bearing):
    s = make_session()
    _type(s, ["move the red block around the blue block"])
    reply = s.handle_text(line)
    said = reply.texts[-1]
    assert said.startswith("OK, I put the red block ") and "blue block" in said, said
    assert "That is where your demonstration begins" in said
    assert s.state is State.RECORDING and s.typist.slides == [] and len(s.typist.placed) == 1
    # "where is the red block?" sees it there already
    assert "the blue block" in s.handle_text("where is the red block?").texts[0]
    _type(s, ["now to its west" if bearing != 270 else "now to its north", "done"])
    assert s.state is State.VERIFYING
    gap, seen = _start_of(s.last_demo, "red", "blue")
    assert gap == pytest.approx(3 if "3 blocks" in line else 2, abs=0.1)
    assert min(abs(seen - bearing), 360 - abs(seen - bearing)) < 5
    # one move recorded: the block stands still, then slides once (no approach from 8.5 blocks away)
    red = s.last_demo.pos[:, s.last_demo.index("red")]
    assert float(np.linalg.norm(red - red[0], axis=1).max()) / s.last_demo.block_size < 4.5


def test_a_plain_move_still_slides_from_where_the_block_stands(make_session):
    s = make_session()
    _type(s, ["move the red block around the blue block", "it moves to the north of the blue block", "done"])
    gap, _ = _start_of(s.last_demo, "red", "blue")
    assert gap > 8  # the approach is part of it, as before


def test_a_lesson_from_a_setup_is_not_asked_about_the_approach(make_session):
    """From where the red block stands the typed around used to end 'closer to the blue block than
    it started' (it came 6.5 blocks nearer on the way in): a question the person never meant."""
    lessons = {}
    for first in ("it moves to the north of the blue block", "it starts to the north of the blue block"):
        s = make_session(sid=first[:9])
        reply = _type(s, ["move the red block around the blue block", first, "now to its west", "now to its south",
                          "now to its east", "now to its north", "done"])
        asked = []
        while s.state is State.VERIFYING and len(asked) < 20:
            asked.append(reply.texts[-1])
            reply = s.handle_text("yes")
        lessons[first] = asked
        s.handle_text("forget around")  # the next lesson learns it anew
    assert all(len(asked) >= 2 for asked in lessons.values()), lessons
    approach = [q for q in lessons["it moves to the north of the blue block"] if "closer" in q and "started" in q]
    assert approach  # without the setup the approach is asked about
    assert not [q for q in lessons["it starts to the north of the blue block"] if "closer" in q or "farther" in q]


def test_a_setup_after_the_first_move_is_refused_and_changes_nothing(make_session):
    s = make_session()
    _type(s, ["move the red block around the blue block", "move it to the north of the blue block"])
    before = {k: v.copy() for k, v in s.typist.positions.items()}
    said = s.handle_text("it starts to the west of the blue block").texts[-1]
    assert said.startswith("Your demonstration has already begun (1 move so far)"), said
    assert "'undo'" in said and "'show it again'" in said
    assert len(s.typist.slides) == 1 and s.typist.placed == []
    assert all(np.allclose(before[k], v) for k, v in s.typist.positions.items())
    assert s.state is State.RECORDING


def test_where_it_begins_and_the_moves_in_one_line(make_session):
    s = make_session()
    said = _type(s, ["move the red block around the blue block",
                     "first put it to the north of the blue block, then to its west"]).texts[-1]
    assert said.startswith("OK, I put the red block to the north of the blue block, 2 blocks from it to begin "
                           "with (that is where your demonstration starts); then the red block slides to the west "
                           "of the blue block"), said
    assert len(s.typist.placed) == 1 and len(s.typist.slides) == 1


def test_a_setup_to_a_taken_place_or_off_the_table_is_refused(make_session):
    s = make_session()
    _type(s, ["move the red block around the blue block"])
    said = s.handle_text("it starts 20 blocks north of the blue block").texts[-1]
    assert said == "I can't make that move: that would put the red block off the table.", said
    assert s.state is State.AWAIT_DEMO and s.typist is None
    # the red block stands 2 blocks south of the green one
    said = s.handle_text("first put the blue block 2 blocks south of the green block").texts[-1]
    assert said == ("I can't make that move: there is no room for the blue block there: the red block is in the "
                    "way."), said
    assert s.state is State.AWAIT_DEMO and s.typist is None


def test_undo_and_done_after_only_a_setup(make_session):
    s = make_session()
    start = s.scene.get("red").position
    _type(s, ["move the red block around the blue block", "it starts to the north of the blue block"])
    said = s.handle_text("done").texts[-1]
    assert said.startswith("You have said where the demonstration begins, but not moved anything from there yet")
    said = s.handle_text("undo").texts[-1]
    assert said.startswith("OK, the red block is back where it stood"), said
    assert np.allclose(s.typist.positions["red"], start[:2]) and np.allclose(s.typist.start["red"], start[:2])
    assert s.typist.placed == []


def test_a_setup_survives_a_snapshot(make_session):
    s = make_session(sid="one")
    _type(s, ["move the red block around the blue block", "it starts to the north of the blue block",
              "now to its west"])
    doc = s.snapshot()
    t = make_session(sid="one")
    t.restore(doc)
    _type(t, ["now to its south", "done"])
    gap, bearing = _start_of(t.last_demo, "red", "blue")
    assert gap == pytest.approx(2, abs=0.1) and min(bearing, 360 - bearing) < 5


def test_the_setup_is_not_read_into_other_words(parser):
    from nlu.parse import Move, Request

    for line in ("it moves to the north of the blue block", "now to its west", "move it 2 blocks closer to it"):
        parsed = parser.parse(line, expects="demonstration")
        assert isinstance(parsed, Move) and not parsed.setup, line
    assert parser.parse("start over", expects="demonstration").kind == "cancel"
    assert parser.parse("how do i start", expects="demonstration").kind == "help"
    first = parser.parse("first move the red block around the green block", expects="utterance")
    assert isinstance(first, Request) and first.predicate.concept_name == "around"


def test_the_chat_draws_where_the_demonstration_begins(tmp_path):
    from agent.bus.config import loopback_config
    from agent.commands.chat import chat

    out = io.StringIO()
    lines = ["move the red block around the blue block", "help", "it starts to the north of the blue block",
             "cancel"]
    assert chat(lines, out, config=loopback_config(), store_path=tmp_path / "c.db", pictures=tmp_path / "pics",
                timeout_s=120) == 0
    text = out.getvalue()
    assert "'first put the red block to the south of the blue block'" in text  # the help says how
    pictures = [line.split(": ", 2)[2] for line in text.splitlines() if line.startswith("chat: picture of")]
    assert [Path(p).name for p in pictures] == ["01-start.png"], text
    assert Path(pictures[0]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_undo_of_a_second_setup_goes_back_to_the_first(make_session):
    s = make_session()
    _type(s, ["move the red block around the blue block", "it starts to the north of the blue block",
              "no, it starts to the west of the blue block"])
    blue = s.scene.get("blue").position
    said = s.handle_text("undo").texts[-1]
    assert said.startswith("OK, I took that back: the red block starts where you put it before."), said
    assert np.allclose(s.typist.start["red"], (blue[0], blue[1] + 0.1))


def test_done_when_only_another_block_moved_says_so(make_session):
    """The request is about the red block but every typed move moved the green one: the lesson had
    nothing to learn from ('Now I know the word, but nothing about how ...') and then failed."""
    s = make_session()
    said = _type(s, ["move the red block next to the blue block", "the green block starts to the east of the blue block",
                     "now next to the blue block", "done"]).texts[-1]
    assert said.startswith("In what you showed me, the red block did not move: only the green block did."), said
    assert s.state is State.RECORDING and s.store.names() == []
    said = _type(s, ["move the red block next to the blue block", "done"]).texts[-1]
    assert said.startswith("So next to means"), said  # its own move: learned as usual


def test_the_remote_chat_draws_where_the_demonstration_begins(agent_node, tmp_path):
    """`showme chat --remote` has no session at hand: it draws the table of dialogue/setup/<sid>."""
    from agent.bus.keys import Keys
    from agent.client import Client
    from agent.commands.chat import Pictures

    _, session = agent_node
    out = io.StringIO()
    pictures = Pictures(tmp_path / "pics", out)
    with Client(session, Keys(), timeout_s=20).conversation() as chat:
        chat.say("move the red block around the blue block")
        pictures.after(chat)
        assert not pictures.written
        chat.say("it starts to the north of the blue block")
        pictures.after(chat)
        pictures.after(chat)  # drawn once
    assert [p.name for p in pictures.written] == ["01-start.png"], out.getvalue()
    assert pictures.written[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("line, word, meant", [
    ("frist put it to the north of the blue block", "frist", "first"),
    ("it strats to the north of the blue block", "strats", "starts"),
    ("begni with it to the north of the blue block", "begni", "begin"),
])
def test_a_slip_of_a_setup_word_is_asked_not_taken_for_a_move(make_session, line, word, meant):
    """'frist put it ...' used to slide the block there as a move: the one word that says where the
    demonstration begins was dropped, so the approach was recorded as the person had said it not be."""
    s = make_session()
    _type(s, ["move the red block around the blue block"])
    said = s.handle_text(line).texts[-1]
    assert said.startswith(f'I don\'t know the word "{word}". Did you mean "{meant}"?'), said
    assert s.typist is None or (s.typist.slides == [] and s.typist.placed == [])
    said = s.handle_text(line.replace(word, meant)).texts[-1]
    assert said.startswith("OK, I put the red block to the north of the blue block"), said


def test_a_slip_in_a_move_that_cannot_be_read_is_named(make_session):
    s = make_session()
    _type(s, ["move the red block around the blue block", "it starts to the north of the blue block"])
    for line, word, meant in (("now to its nroth", "nroth", "north"),
                              ("move it to the west of the bleu block", "bleu", "blue")):
        said = s.handle_text(line).texts[-1]
        assert said.startswith(f'I don\'t know the word "{word}", so I can\'t make that move. Did you mean '
                               f'"{meant}"?'), said
    assert s.typist.slides == []
