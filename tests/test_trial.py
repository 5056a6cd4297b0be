"""A newcomer's first conversation (issue 13), each defect the trial found kept from coming
back: the real parser, store and session; real recordings where a recording is shown."""

from __future__ import annotations

import re

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.concepts import Pattern
from agent.core.patterns import candidates
from agent.dialogue import State
from nlg import replies
from nlg.questions import names_for, not_needed, statement

NAMES = names_for({"theme": "red", "landmark": "green"})
TL = ("theme", "landmark")
ASK_AROUND = "Can you move the red block around the green block?"
INTERNAL = re.compile(r"qtc|qdc|cardir|\bmos\b|move_dir|_|\bstep\b|feature|pattern|[=<>!{}]")


def _grouped(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    r = s.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    assert r.acts[-1].question["kind"] == "group", r.texts
    return s


# --- a "no" to a part: what the agent then says it learned -----------------------------------

@pytest.mark.parametrize("pattern,text", [
    (Pattern("always", "qdc", TL, "<=", "close"),
     "the red block does not have to be within 3 blocks of the green block all the time"),
    (Pattern("step", "qdc", TL, "="),
     "the red block does not have to be about the same distance from the green block all the time"),
    (Pattern("start_end", "cardir", TL, "!="),
     "the red block does not have to end up on a different side of the green block than it started"),
    (Pattern("always", "cardir", TL, "!=", "n"), "the red block may sometimes be north of the green block"),
    (Pattern("step", "qdc", TL, ">="), "the red block may get farther from the green block"),
    (Pattern("start_end", "qdc", TL, ">="), "the red block may end up farther from the green block than it started"),
    (Pattern("always", "mos", ("landmark",), "=", "s"), "the green block does not have to be stationary all the time"),
    (Pattern("step", "qtc_c3", TL, "="),
     "the red block does not have to always move in the same direction relative to the green block"),
    (Pattern("final", "align", TL, "=", "face"),
     "the red block does not have to be straight out from a side of the green block at the end"),
])
def test_a_rejected_part_is_said_as_not_needed_not_as_its_opposite(pattern, text):
    """A "no" means the part is not part of the action; "is not always within 3 blocks" (what the
    agent said before) claims the opposite always holds, which the person never said."""
    assert not_needed(pattern, NAMES) == text


def test_every_rejection_reads_as_plain_english():
    roles = [("mos", ("theme",)), ("mos", ("landmark",)), ("move_dir", ("theme",)), ("turn", ("theme",))]
    roles += [(f, TL) for f in ("cardir", "qdc", "qtc_c1", "qtc_c2", "qtc_c3", "qtc_c4", "align", "on")]
    for p in candidates(roles):
        text = not_needed(p, NAMES)
        assert not INTERNAL.search(text) and "  " not in text, (p.key, text)
        assert " not always " not in text and " is not " not in text, (p.key, text)  # never the opposite claim
        assert re.search(r"\b(does not have to|may)\b", text), (p.key, text)
        assert not re.search(r"\bno (closer|farther)\b", text), (p.key, text)  # no double negative
        assert text.startswith(("the red block ", "the green block ")), (p.key, text)


def test_the_session_says_what_a_rejection_taught(make_session):
    s = _grouped(make_session)
    s.handle_text("no")
    r = s.handle_text("the first")
    assert r.texts[0] == "I see: the green block does not have to be stationary all the time."
    assert [m.pattern.key for m in s.lesson.queue.rejected] == ["always mos(landmark) = s"]


# --- "yes" to "Which part is wrong?" -------------------------------------------------------

def test_yes_to_which_part_is_wrong_asks_for_the_number_and_confirms_nothing(make_session):
    s = _grouped(make_session)
    which = s.handle_text("no")
    assert which.texts[0].startswith("Which part is wrong? 1: ")
    n = len(which.acts[0].question["parts"])
    confirmed = len(s.lesson.queue.confirmed)
    for said in ("yes", "yeah"):
        r = s.handle_text(said)
        assert r.texts == [replies.which_number(n)], r.texts
        assert r.acts[0].question["kind"] == "which" and r.acts[0].expects.value == "utterance"
        assert s.which and s.state is State.VERIFYING
        assert len(s.lesson.queue.confirmed) == confirmed  # the yes confirmed nothing
    assert "1 to 4" in replies.which_number(4)
    # then a number is taken as before, and "none" says they are all right
    r = s.handle_text("the third")
    assert r.texts[0].startswith("I see: the red block does not have to")
    t = _grouped(lambda: make_session("b"))
    t.handle_text("no")
    t.handle_text("yes")
    t.handle_text("none of them")
    assert not t.which
    assert t.lesson is None or not t.lesson.queue.rejected  # all four confirmed, nothing rejected


# --- typed demonstrations: "done" too early, "undo" --------------------------------------------

def test_done_before_any_move_says_how_to_move(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    r = s.handle_text("done")
    assert r.texts == [replies.nothing_moved(NAMES)]
    assert "not moved anything yet" in r.texts[0] and "'move the red block to the east of the green block'" in r.texts[0]
    assert "show me again" not in r.texts[0].lower()
    assert r.acts[-1].expects.value == "demonstration" and s.state is State.AWAIT_DEMO


def test_undo_takes_back_the_last_typed_move(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    assert s.handle_text("undo").texts == [replies.nothing_to_undo(True)]
    start = {b.id: np.array(b.position[:2]) for b in s.scene.objects}
    s.handle_text("move the red block to the east of the green block")
    after_east = s.typist.positions["red"].copy()
    s.handle_text("move the red block to the south of the green block")
    for said in ("undo", "take that back"):
        r = s.handle_text(said)
        assert r.texts == [replies.undone(1, "the red block")], r.texts
        assert len(s.typist.slides) == 1 and np.allclose(s.typist.positions["red"], after_east)
        s.handle_text("now to its north")
    s.handle_text("oops")
    s.handle_text("undo")
    assert not s.typist.slides and np.allclose(s.typist.positions["red"], start["red"])
    assert s.handle_text("done").texts == [replies.nothing_moved(NAMES)] and s.state is not State.VERIFYING
    for line in ["move the red block to the east of the green block", "now to its north", "now to its west",
                 "now to its south"]:
        s.handle_text(line)
    assert s.handle_text("done").acts[-1].act.value == "ask_confirm"  # the moves after the undo are used
    assert s.handle_text("undo").texts[0] == replies.nothing_to_undo(False)  # not while asking


def test_undo_when_idle(make_session):
    s = make_session()
    r = s.handle_text("undo")
    assert r.texts == [replies.nothing_to_undo(False)] and s.state is State.IDLE


# --- "what can you do?" -------------------------------------------------------------------------

def test_what_can_you_do_says_it_learns_by_being_shown(make_session):
    s = make_session()
    (empty,) = s.handle_text("what can you do?").texts
    assert "show me how" in empty and "learn" in empty
    s.handle_text(ASK_AROUND)
    s.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    while s.state is State.VERIFYING:
        s.handle_text("yes")
    (known,) = s.handle_text("what can you do?").texts
    assert known.startswith("I know around.") and "show me how" in known


# --- pictures name the blocks as the person did -------------------------------------------------

def test_a_recording_is_drawn_with_the_blocks_the_request_named(make_session, tmp_path):
    from agent import realdata
    from agent.commands.chat import Pictures, named_as_asked
    from sim.render import _track

    (shown,) = realdata.select(realdata.load(realdata.default_path()), "SlideAround:Session1:0")
    assert set(shown.demo.objects) == {"stella_artois", "shell"}  # the recording's own names
    named = named_as_asked(shown.demo, {"theme": "red", "landmark": "green"})
    assert named.binding == {"theme": "red", "landmark": "green"} and set(named.objects) == {"red", "green"}
    assert np.array_equal(named.pos, shown.demo.pos)
    track = _track(named, None)
    assert dict(zip(track.objects, track.colours)) == {"red": "red", "green": "green"}

    s = make_session()
    s.handle_text(ASK_AROUND)
    s.handle_demo(shown.demo)
    drawn = []

    class Spy(Pictures):
        def _draw(self, what, kind, title, table_size=None):
            drawn.append((kind, what))
            return super()._draw(what, kind, title, table_size)

    out = open(tmp_path / "chat.txt", "w")
    Spy(tmp_path, out, session_of=lambda sid: s).after(type("C", (), {"sid": "a"})())
    ((kind, what),) = drawn
    assert kind == "demonstration" and set(what.objects) == {"red", "green"}
    assert (tmp_path / "01-demonstration.png").exists()


# --- a part said "at the start and at the end" is one part, numbered once ----------------------

def test_the_parts_numbered_are_the_parts_said():
    from nlg.questions import group_question, spoken_parts, which_part

    names = names_for({"theme": "red", "landmark": "blue"})
    parts = [Pattern("step", "qdc", TL, ">="), Pattern("final", "mos", ("landmark",), "=", "s"),
             Pattern("initial", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m")]
    said = group_question(parts, names, "toward")
    assert said == ("So toward means: the red block never gets farther from the blue block, and the blue block is "
                    "stationary at the start and at the end, and the red block is always moving. Is that right?")
    spoken = spoken_parts(parts, names)
    assert spoken == [("the red block never gets farther from the blue block", (0,)),
                      ("the blue block is stationary at the start and at the end", (1, 2)),
                      ("the red block is always moving", (3,))]
    assert which_part(parts, names) == (
        "Which part is wrong? 1: the red block never gets farther from the blue block; 2: the blue block is "
        "stationary at the start and at the end; 3: the red block is always moving. Say the numbers of the wrong "
        "parts, or 'I don't know'.")
    for text, _ in spoken:  # every numbered part is in the sentence the person heard, word for word
        assert text.split(" ", 3)[-1] in said


def _twins_in_question(make_session):
    """A grouped question whose parts include the landmark stationary at the start and at the end."""
    from agent.core.concepts import Pattern as P
    from agent.core.scoring import exclusive, implies

    s = _grouped(make_session)
    open_ = {m.pattern: m for m in s.lesson.queue.open}
    twins = [P("initial", "mos", ("landmark",), "=", "s"), P("final", "mos", ("landmark",), "=", "s")]
    other = [m for m in s.lesson.queue.open if m.pattern.template in ("always", "step")
             and not any(implies(m.pattern, t) or implies(t, m.pattern) or exclusive(m.pattern, t) for t in twins)][:2]
    assert all(t in open_ for t in twins) and len(other) == 2
    assert all(s.lesson.queue.decides(t) for t in twins)
    s.group = s._spoken(other + [open_[t] for t in twins])
    s.current, s.which = s.group[0], False
    return s, twins


def test_a_part_said_at_the_start_and_the_end_is_asked_about_each_when_wrong(make_session):
    from agent.teacher import TruthfulTeacher

    s, twins = _twins_in_question(make_session)
    text, q = s._question()
    assert "stationary at the start and at the end" in text and len(q["parts"]) == 3 and len(q["patterns"]) == 4
    n = q["parts"].index("the green block is stationary at the start and at the end")
    assert [k for k, p in enumerate(q["part_of"]) if p == n] == [q["patterns"].index(t.to_json()) for t in twins]
    s.which = True
    which, _ = s._question()
    assert f"{n + 1}: the green block is stationary at the start and at the end" in which
    r = s.handle_text(["the first", "the second", "the third"][n])
    assert r.texts[0] == replies.ask_start_and_end(), r.texts
    # the two are asked one at a time: either may be the wrong one
    assert r.acts[-1].question["kind"] == "pattern" and r.acts[-1].question["template"] in ("initial", "final")
    still_open = {m.pattern for m in s.lesson.queue.open}
    assert set(twins) <= still_open and not {Pattern.from_json(p) for p in q["patterns"]} - set(twins) & still_open
    # a program answering by the patterns (agent.teacher) names the part, not the pattern's number
    said = iter([True, True, False, True])  # the third pattern is false
    t = type("T", (TruthfulTeacher,), {"__call__": lambda self, p: next(said)})([])
    assert t.reply({**q, "kind": "which"}) == "The " + ["first", "second", "third"][q["part_of"][2]] + "."


# --- what else a newcomer types -----------------------------------------------------------------

@pytest.mark.parametrize("text,reply", [
    ("thanks", "You're welcome."), ("thank you!", "You're welcome."), ("thanks a lot", "You're welcome."),
    ("bye", "Goodbye! I'll remember what you taught me."), ("goodbye", "Goodbye! I'll remember what you taught me."),
])
def test_thanks_and_goodbye_are_understood(make_session, text, reply):
    s = make_session()
    assert s.handle_text(text).texts == [reply]


def test_goodbye_in_the_middle_of_a_lesson_does_not_promise_to_remember(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    r = s.handle_text("bye")
    assert r.texts[0] == replies.goodbye(False) and "remember" not in r.texts[0] and "'cancel'" in r.texts[0]
    assert s.state is State.AWAIT_DEMO and r.acts[-1].expects.value == "demonstration"


def test_a_single_move_outside_a_lesson_is_refused_with_a_reason(make_session):
    s = make_session()
    for text in ("move the red block to the east of the green block", "move the red block 2 blocks left"):
        (said,) = s.handle_text(text).texts
        assert said == replies.move_outside_lesson(NAMES) and "did not understand" not in said
        assert s.state is State.IDLE
    assert "'move the red block around the green block'" in said


def test_what_is_next_to_a_block_describes_the_scene(make_session, parser):
    for text in ("what is next to the green block?", "which block is next to the green one", "what is near the blue block"):
        cmd = parser.parse(text, expects="utterance")
        assert cmd.kind == "scene" and cmd.ref is not None, (text, cmd)
    assert parser.parse("what is around?", expects="utterance").kind == "explain"
    assert parser.parse("what is next to", expects="utterance").kind == "explain"
    s = make_session()
    (said,) = s.handle_text("what is next to the green block?").texts
    assert said.startswith("The green block is ") and "the red block" in said


def test_the_scene_in_words_says_each_pair_once(make_session):
    s = make_session()
    (said,) = s.handle_text("what blocks are there?").texts
    assert said.count("the green block") + said.count("The green block") >= 1
    assert "2 blocks south of the green block" in said and "north of the red block" not in said, said
    assert "The green block is in the middle of the table." in said


@pytest.mark.parametrize("text", ["well done", "Well done!", "ok well done", "good job", "nice one"])
def test_praise_is_a_thanks_and_never_ends_a_demonstration(make_session, text):
    """'well done' is praise for the agent, not the demonstration's 'done': in the middle of typed
    moves the demonstration goes on, and the reply says how to end it."""
    s = make_session()
    assert s.handle_text(text).texts == ["Thank you! I haven't done anything yet, though."]
    s.handle_text(ASK_AROUND)
    s.handle_text("move the red block to the east of the green block")
    r = s.handle_text(text)
    assert r.texts[0].startswith("Thank you!") and s.state is State.RECORDING
    assert r.texts[-1] == "Go on with the next move (1 move so far), or say 'done' when you have finished."
    assert len(s.typist.slides) == 1


@pytest.mark.parametrize("text,start", [("done", "Nothing is being shown to me right now, so there is nothing to "
                                                 "finish."),
                                        ("that's enough", "I am not asking you anything right now.")])
def test_done_or_enough_with_nothing_going_on_says_what_one_can_do(make_session, text, start):
    s = make_session()
    (said,) = s.handle_text(text).texts
    assert said.startswith(start) and "'move the red block around the green block'" in said and "'help'" in said
    assert s.state is State.IDLE


def test_hey_there_is_a_greeting_not_a_done(make_session):
    """Fillers are taken off only when the words as said are no command: 'hey there' greets
    ('there' alone is the demonstration's 'done')."""
    s = make_session()
    s.handle_text(ASK_AROUND)
    s.handle_text("move the red block to the east of the green block")
    r = s.handle_text("hey there")
    assert r.texts[0].startswith("Hello!") and s.state is State.RECORDING and len(s.typist.slides) == 1


@pytest.mark.parametrize("text", ["how?", "how", "what should I do?"])
def test_how_while_a_demonstration_is_awaited_is_help(make_session, text):
    s = make_session()
    s.handle_text(ASK_AROUND)
    r = s.handle_text(text)
    assert "three ways" in r.texts[0] and r.texts[-1] == "Can you show me what around means?"


def test_do_it_again_while_asking_says_it_comes_after_the_questions(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    question = s.handle_demo(synthetic.around()).texts[-1]
    r = s.handle_text("can you do it again?")
    assert r.texts == [replies.try_after_questions("around"), question] and s.state is State.VERIFYING
    assert "'that's enough'" in r.texts[0]
    assert s.handle_text("repeat that").texts == [question]  # a repeat of the question is just that


def test_what_does_it_mean_while_it_is_being_taught_says_what_is_known_so_far(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    r = s.handle_text("what does around mean?")
    assert r.texts[0].startswith("That is what I am learning right now: show me what around means")
    s.handle_demo(synthetic.around())
    assert s.handle_text("what does around mean?").texts[0].endswith("Nothing is settled yet.")
    assert s.handle_text("what do you know?").texts[0] == ("I don't know any actions yet. I am learning what "
                                                           "around means right now.")
    s.handle_text("yes")  # the paper's four
    if s.state is State.VERIFYING:
        text = s.handle_text("what does around mean?").texts[0]
        assert text.startswith("That is what I am learning right now. So far you have told me that the green "
                               "block is always stationary") and not INTERNAL.search(text)


def test_next_to_a_block_goes_to_a_free_side(make_session):
    """'move the blue block next to the red block' in the chat scene: the red block's side that
    faces the blue block is taken by the green block, so the blue block goes to a free side."""
    s = make_session()
    s.handle_text("put the blue block next to the red block")
    r = s.handle_text("move the blue block next to the red block")
    assert r.texts[0].startswith("OK, the blue block slides next to the red block"), r.texts
    where = s.handle_text("where is the blue block?").texts[0]
    assert "right next to the red block" in where, where


@pytest.mark.parametrize("text,verb,theme", [("move the red block by the green block", "move", "red"),
                                             ("push the blue block", "push", "blue")])
def test_a_plain_move_with_no_way_to_go_asks_how_instead_of_learning_the_verb(make_session, text, verb, theme):
    s = make_session()
    (said,) = s.handle_text(text).texts
    assert said.startswith(f"How should I {verb} the {theme} block? Say how it goes with another block, like "
                           f"'{verb} the {theme} block around the ") and s.state is State.IDLE
    assert "means" not in said and s.pending is None


def test_what_did_you_do_in_the_middle_of_a_lesson_says_what_is_going_on(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    s.handle_text("move the red block to the east of the green block")
    r = s.handle_text("what did you do?")
    assert r.texts[0] == "I haven't done anything yet: you are showing me what around means, and I am watching."
    assert r.texts[-1].startswith("Go on with the next move") and s.state is State.RECORDING
    s.handle_text("cancel")
    s.handle_text(ASK_AROUND)
    s.handle_demo(synthetic.around())
    assert s.handle_text("what did you do?").texts[0].startswith("I haven't done anything yet: I am asking about")


def test_skip_leaves_a_grouped_question_whole_and_survives_a_restore(make_session):
    """'skip' to "So around means: A, B, C and D?" leaves all four (not one by one, as "I
    don't know" does), counts as one question, and a restored session rebuilds the same queue."""
    import json

    s = make_session()
    s.handle_text(ASK_AROUND)
    first = s.handle_demo(synthetic.around(wobble=0.25)).acts[-1].question
    assert first["kind"] == "group"
    r = s.handle_text("skip")
    assert r.texts[0] == "OK, let's leave those." and "each part" not in " ".join(r.texts)
    parts = {Pattern.from_json(p) for p in first["patterns"]}
    queue = s.lesson.queue if s.lesson is not None else None
    if queue is not None:
        assert parts <= {m.pattern for m in queue.skipped} and queue.n_asked == 1
        b = make_session("b")
        b.restore(json.loads(json.dumps(s.snapshot())))
        assert b.prompt().question == s.prompt().question


def test_a_typing_slip_gets_the_word_it_looks_like(make_session):
    s = make_session()
    (said,) = s.handle_text("move teh red block aroudn the green block").texts
    assert said.startswith('I don\'t know the words "teh" and "aroudn". Did you mean "the" and "around"?')
    (said,) = s.handle_text("wiggle the red block").texts  # no known word is that close: no guess
    assert "Did you mean" not in said


def test_which_word_a_typing_slip_was_meant_to_be_is_understanding():
    """nlu.slips, not nlg: the weighted slip cost and the one closest known word."""
    from nlg import replies
    from nlu.slips import SLIP_COST, looks_like, slip_cost

    assert slip_cost("teh", "the", 2.0) == SLIP_COST["swap"]
    assert slip_cost("arund", "around", 2.0) == SLIP_COST["missing"]
    assert slip_cost("wiggle", "around", 2.0) > 2.0
    assert looks_like("aroudn") == "around" and looks_like("wiggle") is None
    assert looks_like("bat", ["bag", "cat"]) is None  # two as close: no guess
    assert looks_like("bta", ["bat", "cat"]) == "bat"
    assert not hasattr(replies, "_slips")


def test_far_from_is_away_from(parser):
    assert parser.parse("get the red block far from the green block").predicate.concept_name == "away_from"


@pytest.mark.parametrize("text,concept", [("I want the red block to go around the green block", "around"),
                                          ("i would like the red block to move toward the blue block", "toward")])
def test_i_want_it_to_go_is_a_request(parser, text, concept):
    """'to' before a verb is no place ('to go'): the request is read, not a lone move to nowhere."""
    utt = parser.parse(text)
    assert utt.predicate.concept_name == concept and utt.predicate.theme.colours == ("red",)


def test_skip_after_a_no_leaves_the_question_too(make_session):
    s = make_session()
    s.handle_text(ASK_AROUND)
    first = s.handle_demo(synthetic.around(wobble=0.25)).acts[-1].question
    s.handle_text("no")
    r = s.handle_text("skip")
    assert r.texts[0] == "OK, let's leave those."
    if s.lesson is not None:
        assert {Pattern.from_json(p) for p in first["patterns"]} <= {m.pattern for m in s.lesson.queue.skipped}
        assert s.lesson.queue.n_asked == 2


@pytest.mark.parametrize("text", ["what do you mean by stationary?", "what does stationary mean?", "why?"])
def test_a_word_of_the_question_or_why_is_answered_by_saying_the_question_another_way(make_session, text):
    s = make_session()
    s.handle_text(ASK_AROUND)
    question = s.handle_demo(synthetic.around()).texts[-1]
    r = s.handle_text(text)
    assert r.texts[0].startswith("I think around means") and "I don't know what" not in r.texts[0]
    assert r.texts[-1] == question and s.state is State.VERIFYING


def test_a_no_that_names_the_part_at_once_is_one_question_and_survives_a_restore(make_session):
    """"no, the distance changes" answers the grouped question and names its wrong part: no
    "Which part is wrong?" is asked, so it counts as one question (it counted two), live and
    when the session is rebuilt from its snapshot."""
    import json

    s = _grouped(make_session)
    first = s.prompt().question
    assert any("distance" in part for part in first["parts"]), first["parts"]
    r = s.handle_text("no, the distance changes")
    assert not any(t.startswith("Which part is wrong?") for t in r.texts), r.texts
    assert r.texts[0].startswith("I see: ") and "distance" in r.texts[0], r.texts
    assert s.lesson.queue.n_asked == 1
    b = make_session("b")
    b.restore(json.loads(json.dumps(s.snapshot())))
    assert b.lesson.queue.n_asked == 1 and b.prompt().question == s.prompt().question
    # asked, "Which part is wrong?" is a question of its own
    t = _grouped(make_session)
    t.handle_text("no")
    t.handle_text("the first")
    assert t.lesson.queue.n_asked == 2
    c = make_session("c")
    c.restore(json.loads(json.dumps(t.snapshot())))
    assert c.lesson.queue.n_asked == 2 and c.prompt().question == t.prompt().question


def test_enough_before_any_yes_says_so_in_words(make_session):
    """'that's enough questions' at the first question (heard in a spoken trial): no "the 0 things
    you confirmed"."""
    s = make_session()
    s.handle_text(ASK_AROUND)
    s.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    r = s.handle_text("that's enough questions")
    assert r.texts[0] == ("OK, no more questions. You have not confirmed anything yet, so I will go by what you "
                          "showed me."), r.texts
    assert not re.search(r"\b0\b", " ".join(r.texts))
