"""A newcomer's first conversation (issue 13): greetings, help, the scene in words, what the
agent did, the lesson's summary; and whole lessons typed the way newcomers type, answered by
a truthful teacher, ending with a concept the agent performs and checks in a new scene."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import numpy as np
import pytest

from agent import realdata
from agent.core.concepts import Pattern
from agent.dialogue import State
from agent.teacher import TruthfulTeacher
from nlg.explain import Seen, motion_words, scene_words, summary

TL = ("theme", "landmark")
INTERNAL = re.compile(r"qtc|qdc|cardir|\bmos\b|move_dir|\(theme|landmark\)|[=<>]|\bstep\b")


def say(s, *lines):
    return [text for line in lines for text in s.handle_text(line).texts]


# --- orientation ------------------------------------------------------------------------------

def test_hello_is_a_greeting_with_what_to_do(make_session):
    s = make_session()
    (text,) = say(s, "hello")
    assert text.startswith("Hello!") and "move the red block around the green block" in text and "help" in text
    assert s.state is State.IDLE


@pytest.mark.parametrize("line", ["help", "/help", "how do I show you?", "what do i do"])
def test_help_explains_the_three_ways_to_demonstrate_with_an_example(make_session, line):
    s = make_session()
    say(s, "push the red block toward the blue one")
    texts = say(s, line)
    assert "three ways" in texts[0] and "1) Type the moves" in texts[0] and "'/demo FILE'" in texts[0] \
        and "'/record'" in texts[0] and "'/stop'" in texts[0]
    assert "'move the red block to the east of the blue block'" in texts[0]  # an example with the request's blocks
    assert texts[-1] == "Can you show me what toward means?" and s.state is State.AWAIT_DEMO


def test_help_while_answering_says_how_to_answer(make_session):
    from agent.core import synthetic

    s = make_session()
    s.handle_text("move the red block around the green block")
    first = s.handle_demo(synthetic.around(wobble=0.25)).texts[-1]
    assert first.startswith("So around means: ") and first.endswith(" Is that right?")  # several parts at once
    texts = say(s, "help")
    assert "answer yes if all of them are right, or no" in texts[0] and "that's enough" in texts[0] \
        and "'what do you mean?'" in texts[0] and texts[-1] == first
    which = say(s, "no")[-1]
    assert which.startswith("Which part is wrong? 1: ")
    texts = say(s, "help")
    assert "tell me which parts are wrong, by their numbers" in texts[0] and texts[-1] == which


def test_what_do_you_mean_on_a_grouped_question_says_each_part_in_plain_words(make_session):
    from agent.core import synthetic

    s = make_session()
    s.handle_text("move the red block around the green block")
    reply = s.handle_demo(synthetic.around(wobble=0.25))
    q = reply.acts[-1].question
    assert q["kind"] == "group"
    text, again = say(s, "what do you mean?")
    n = len(q["parts"])
    assert text.startswith(f"I think around means {n} things together: 1) {q['parts'][0]}")
    assert all(f"{k}) {part}" in text for k, part in enumerate(q["parts"], start=1))
    # a wording that needs a moment's thought is said another way too
    assert "(that is, seen from the green block, the red block sweeps one way only" in text
    assert "whenever I slide the red block around the green block" in text and "say no and I will ask you which" in text
    assert not INTERNAL.search(text) and again == reply.texts[-1]
    say(s, "no")
    text, again = say(s, "huh?")
    assert text.startswith("You said that not all of what I said about around is right. These are the parts: 1) ")
    assert "by their numbers, like '2' or '1 and 3'" in text and again.startswith("Which part is wrong?")
    say(s, "the second")
    assert s.state is State.VERIFYING or s.state is State.IDLE


def test_what_do_you_mean_says_the_question_another_way(make_session):
    s = make_session()
    say(s, "push the red block toward the blue one")
    texts = say(s, "what do you mean?")
    assert texts[0].startswith("I mean: I don't know how to slide the red block toward the blue block yet")
    assert texts[-1] == "Can you show me what toward means?"
    say(s, "move it to the west of the blue block", "move it next to the blue block", "done")
    *_, question = say(s, "no", "I don't know")  # not knowing which part: asked one at a time
    assert s.current is not None and not s.group
    for line in ("what do you mean?", "huh?", "what does that mean?"):
        texts = say(s, line)
        assert texts[0].startswith("I mean: whenever I slide the red block toward the blue block, should it be so "
                                   "that ") and "Say yes or no" in texts[0], texts
        assert not INTERNAL.search(texts[0]) and texts[-1] == question and s.state is State.VERIFYING


def test_another_demonstration_while_asking_keeps_the_answers_so_far(make_session, store):
    """'here is another one' while a grouped question is open: the questions wait, a second
    demonstration is taken, what was answered stays answered, and it survives a restore."""
    import json

    from agent.core import synthetic
    from agent.core.concepts import Pattern

    s = make_session()
    s.handle_text("move the red block around the green block")
    first = s.handle_demo(synthetic.around(clockwise=True, wobble=0.25)).acts[-1].question
    assert first["kind"] == "group"
    say(s, "no", "the third")  # one part wrong, the others confirmed
    told = [Pattern.from_json(p) for k, p in enumerate(first["patterns"])]
    assert s.state is State.VERIFYING
    (text,) = say(s, "here is another one")
    assert text == "Go ahead: show me around once more. I will keep what you have told me so far."
    assert s.state is State.AWAIT_DEMO and s.lesson is None
    b = make_session()  # the wait for the demonstration is kept across a restart
    b.restore(json.loads(json.dumps(s.snapshot())))
    for t in (s, b):
        t.handle_demo(synthetic.around(clockwise=True, wobble=0.1, radius=0.14, start_angle=0.5))
        assert t.lesson is None or len(t.lesson.demos) == 2
        asked = []
        while t.state is State.VERIFYING:
            asked += [m.pattern for m in t.group] or [t.current.pattern]
            c = make_session()  # and so are the answers before and after it
            c.restore(json.loads(json.dumps(t.snapshot())))
            assert c.prompt().question == t.prompt().question
            t.handle_text("none of them" if t.which else "yes")
        assert not set(asked) & set(told), "a part already answered is asked again"
        concept = store.get("around")
        assert len(concept.demos) == 2 and set(told) - {told[2]} <= set(concept.confirmed)
        assert told[2] not in concept.confirmed
        assert [a["answer"] for a in concept.provenance["answers"] if a.get("earlier")] == ["no"]


def test_the_scene_in_words(make_session):
    s = make_session()
    (text,) = say(s, "what blocks are there?")
    assert text.startswith("I see three blocks: a red, a green and a blue one.")
    assert "The red block is in the middle of the table, 2 blocks south of the green block." in text
    assert "The blue block is at the back on the right, 7 blocks northeast of the green block." in text
    (text,) = say(s, "where is the blue block?")
    assert text == "The blue block is at the back on the right, 7 blocks northeast of the green block."
    (text,) = say(s, "where is the purple block?")
    assert text == "I don't see a purple block. I see a red, a green and a blue block."


def test_the_scene_during_typed_moves_is_where_the_moves_put_the_blocks(make_session):
    s = make_session()
    say(s, "push the red block toward the blue one", "move it 2 blocks to the left", "move it next to the blue block")
    texts = say(s, "where is the red block?")
    assert texts[0] == "The red block is at the back on the right, right next to the blue block, on its west side."
    assert texts[-1] == "Go on with the next move (2 moves so far), or say 'done' when you have finished."
    assert s.state is State.RECORDING


def test_scene_words_counts_colours_and_says_what_is_next_to_what():
    blocks = [Seen("red", "red", 0.0, 0.0), Seen("red_2", "red", 0.055, 0.0), Seen("blue", "blue", -0.5, -0.4)]
    text = scene_words(blocks, (1.2, 0.9), 0.05)
    assert text.startswith("I see two red blocks and one blue block.")
    assert "right next to the red 2 block, on its west side" in text
    assert "The blue block is at the front on the left" in text


def test_motion_words_say_what_a_block_did():
    a = np.linspace(-np.pi / 2, np.pi, 60)  # three quarters of the way round, counterclockwise
    path = 0.1 * np.stack([np.cos(a), np.sin(a)], axis=1)
    text = motion_words("red", "green", path, np.zeros_like(path), 0.05)
    assert text == ("the red block started 2 blocks south of the green block, went counterclockwise round it, "
                    "about three quarters of the way, and ended 2 blocks west of it; the green block stayed put")


def test_the_lesson_ends_with_what_was_learned_in_one_sentence():
    paper = [Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
             Pattern("step", "qdc", TL, "="), Pattern("step", "qtc_c3", TL, "=")]
    assert summary("slide X around Y", paper, sweep=2 * np.pi) == (
        "Now I know: to slide X around Y, Y stays put and X keeps moving, stays about the same distance from Y "
        "and goes round Y the same way all along.")
    # where it ends is said too, though more than `limit` durative patterns were confirmed
    next_to = paper[:3] + [Pattern("step", "qtc_c1", TL, "="), Pattern("step", "qdc", TL, ">="),
                           Pattern("final", "qdc", TL, "=", "adjacent")]
    assert summary("slide X next to Y", next_to).endswith(" and ends right next to Y.")
    # without going round (a straight approach), the same pattern is said as it is asked
    assert summary("slide X toward Y", paper[:1] + paper[3:], sweep=0.1) == (
        "Now I know: to slide X toward Y, Y stays put and X always moves in the same direction relative to Y.")


def test_the_lesson_summary_says_every_confirmed_part_short():
    # what the typed around lesson of the default scene confirms (seen in the new user's trial):
    # the summary used to stop at five and leave out the last two
    confirmed = [Pattern("always", "mos", ("landmark",), "=", "s"), Pattern("always", "mos", ("theme",), "=", "m"),
                 Pattern("start_end", "cardir", TL, "!="), Pattern("start_end", "qdc", TL, ">"),
                 Pattern("final", "qdc", TL, "<=", "close"), Pattern("start_end", "qtc_c1", TL, "!="),
                 Pattern("start_end", "move_dir", ("theme",), "!="), Pattern("step", "qtc_c3", TL, "=")]
    text = summary("slide X around Y", confirmed, sweep=0.5)
    assert text == ("Now I know: to slide X around Y, Y stays put and X keeps moving, always moves in the same "
                    "direction relative to Y, ends within 3 blocks of Y, ends on another side of Y, ends closer to Y "
                    "than it started, does something else at the end than at the start (coming closer to Y, keeping "
                    "its distance or moving away) and heads another way at the end than at the start."), text
    assert not INTERNAL.search(text)
    # a block stationary at the start and at the end is said once
    ends = [Pattern("initial", "mos", ("landmark",), "=", "s"), Pattern("final", "mos", ("landmark",), "=", "s"),
            Pattern("always", "mos", ("theme",), "=", "m")]
    assert summary("slide X past Y", ends) == (
        "Now I know: to slide X past Y, Y is stationary at the start and at the end and X keeps moving.")


def test_what_did_you_do_describes_the_last_performance(make_session, performer, teachers):
    s = make_session(performer=performer)
    (text,) = say(s, "what did you do?")
    assert text.startswith("I haven't done anything yet.")
    *_, reply = lesson(s, TRANSCRIPTS["around, the docs"], teachers)
    summary_line = next(t for t in reply.texts if t.startswith("Now I know:"))
    assert summary_line.startswith("Now I know: to slide X around Y, Y stays put and X keeps moving")
    (text,) = say(s, "what did you do?")
    assert not INTERNAL.search(text), text
    if s.last_result.execution is None:  # the planner found no way: nothing was done, and it says so
        assert text.startswith("I tried to slide the red block around the green block, but ")
        return
    assert text.startswith(("I slid the red block around the green block: the red block started ",
                            "First I put the red block where it could begin. Then I slid the red block around "
                            "the green block: the red block started "))
    assert "went counterclockwise round it" in text and "the green block stayed put" in text
    assert text.endswith("it matches.") == bool(s.last_result.ok)


# --- whole lessons, typed as newcomers type ---------------------------------------------------

ISSUE = {
    # issue 13's first transcript: the questions and asides of a newcomer, then two moves
    "toward, the issue": ["hello", "what blocks are there?", "push the red block toward the blue one",
                          "how do I show you?", "/help", "move the red block to the west of the blue block",
                          "move the red block next to the blue block", "done"],
    # docs/dialogue.md's example
    "around, the docs": ["Can you move the red block around the green block?",
                         "move the red block to the east of the green block", "now to its north", "now to its west",
                         "now to its south", "done"],
    # the casual lessons' defects: 'it' on the first move, counts without a verb
    "toward, it and counts": ["push the blue one toward the green one", "move it 2 blocks to the left",
                              "now 2 blocks down", "done"],
    "away, more blocks": ["nudge the blue block away from the green block", "move it 2 blocks up",
                          "then 4 blocks to the right", "done"],
}
NEWCOMERS = {
    "away, shove": ["shove the red block away from the green block", "push it 4 blocks down", "done"],
    "past, slide": ["slide the red block past the green block", "move it 2 blocks to the right", "now 6 blocks up",
                    "done"],
    "next to, put": ["put the red block next to the blue block", "move it next to the blue block", "done"],
    "toward, nudge": ["nudge the blue block towards the green one", "slide it 4 blocks left and then 3 blocks down",
                      "done"],
    "around, round": ["move the red block round the green block", "push it round to the east of the green block",
                      "now round to its north", "then round to its west", "and round to its south", "done"],
}
ACTIONS = {"around": "SlideAround", "toward": "SlideToward", "away_from": "SlideAway", "next_to": "SlideNext",
           "past": "SlidePast"}
MAX_QUESTIONS = 6


def _checks():
    """bench/perform.py's independent checkers, written from the actions' definitions."""
    path = Path(__file__).resolve().parent.parent / "bench" / "perform.py"
    spec = importlib.util.spec_from_file_location("bench_perform", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.CHECKS


@pytest.fixture(scope="module")
def teachers():
    demos = realdata.load()
    cache = {}

    def teacher(action):
        if action not in cache:
            cache[action] = TruthfulTeacher.from_demos([d.demo for d in realdata.select(demos, action)], TL)
        return cache[action]

    return teacher


def lesson(s, lines, teacher_for):
    """Type the lines, then answer every question truthfully; (questions asked, the action)."""
    reply = None
    for line in lines:
        reply = s.handle_text(line)
        assert not any(t.startswith(("I can't make that move", "Sorry", "I don't know the word")) for t in reply.texts), \
            (line, reply.texts)
    assert s.state is State.VERIFYING, reply.texts
    action = ACTIONS[s.pending.concept]
    teacher = teacher_for(action)
    asked = 0
    while s.state is State.VERIFYING:
        q = reply.acts[-1].question
        firm = s.lesson.queue.firm or {}
        # nothing the demonstration itself broke on some key frames is asked (a soft preference)
        assert all(firm.get(Pattern.from_json(p), True) for p in q.get("patterns") or [q]), q
        asked += 1
        reply = s.handle_text(teacher.reply(q))
    return asked, action, reply


TRANSCRIPTS = {**ISSUE, **NEWCOMERS}




PLANNER_SHORT: dict[str, str] = {}
"""Lessons whose concept the planner cannot perform yet, and why (reported; the mark goes when it can)."""


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(reason=PLANNER_SHORT[n], strict=False))
                                  if n in PLANNER_SHORT else n for n in TRANSCRIPTS])
def test_a_typed_lesson_ends_with_a_concept_performed_and_checked_in_a_new_scene(name, make_session, performer,
                                                                                 teachers):
    s = make_session(performer=performer)
    start = {b.id: b.position for b in s.scene.objects}
    asked, action, reply = lesson(s, TRANSCRIPTS[name], teachers)
    result = s.last_result
    assert result is not None and result.execution is not None, reply.texts
    assert {b.id: b.position for b in s.scene.objects} != start  # a new scene
    traj = result.execution.to_demonstration(dict(s.last_done.binding))
    a, b = traj.index(s.last_done.binding["theme"]), traj.index(s.last_done.binding["landmark"])
    independent = bool(_checks()[action](traj.pos, a, b, traj.block_size))
    said = " ".join(reply.texts)
    assert not INTERNAL.search(said), said
    assert result.ok and independent, f"{name}: {asked} questions; {said}"


def test_a_grouped_question_never_says_two_things_that_contradict_each_other(make_session, teachers):
    """'stays on the same side of the green block the whole time' (held on 90% of the issue's
    typed toward) and 'ends up on a different side' cannot both be true: never in one question,
    and after a yes to one the other is not asked."""
    from agent.core.concepts import Pattern
    from agent.core.scoring import exclusive

    s = make_session()
    reply = None
    for line in TRANSCRIPTS["toward, the issue"]:
        reply = s.handle_text(line)
    teacher = teachers("SlideToward")
    said_yes: list[Pattern] = []
    while s.state is State.VERIFYING:
        q = reply.acts[-1].question
        parts = [Pattern.from_json(p) for p in q.get("patterns") or [q]]
        assert not any(exclusive(a, b) for k, a in enumerate(parts) for b in parts[k + 1:]), q["parts"]
        if q["kind"] != "which":
            assert not any(exclusive(a, b) for a in parts for b in said_yes), q
        answer = teacher.reply(q)
        if answer == "Yes.":
            said_yes += parts
        reply = s.handle_text(answer)


def test_a_grouped_question_says_the_same_thing_at_the_start_and_the_end_once():
    from agent.core.concepts import Pattern
    from nlg.questions import group_question, names_for

    names = names_for({"theme": "red", "landmark": "blue"})
    parts = [Pattern("step", "qdc", TL, ">="), Pattern("final", "mos", ("landmark",), "=", "s"),
             Pattern("initial", "mos", ("landmark",), "=", "s")]
    assert group_question(parts, names, "toward") == (
        "So toward means: the red block never gets farther from the blue block, and the blue block is stationary "
        "at the start and at the end. Is that right?")


def test_yes_when_nothing_was_asked_says_so(make_session):
    s = make_session()
    (text,) = say(s, "yes")
    assert text.startswith("I have not asked you anything just now.") and s.state is State.IDLE


def test_the_start_and_end_question_about_coming_and_going_reads_plainly():
    from agent.core.concepts import Pattern
    from nlg.questions import names_for, question

    p = Pattern("start_end", "qtc_c1", TL, "!=")
    text = question(p, names_for({"theme": "red", "landmark": "green"}))
    assert text == ("Does the red block change between the start and the end in whether it moves toward the green "
                    "block, keeps its distance or moves away from it (for example toward it at first, away from it "
                    "at the end)?")
    assert "among" not in text and "something different" not in text


QUESTIONS_SHORT: dict[str, str] = {}
"""Lessons that ask more than MAX_QUESTIONS, and why (reported; the mark goes when they do not)."""


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.xfail(reason=QUESTIONS_SHORT[n], strict=False))
                                  if n in QUESTIONS_SHORT else n for n in TRANSCRIPTS])
def test_a_typed_lesson_asks_at_most_six_questions(name, make_session, teachers):
    s = make_session()
    asked, _, _ = lesson(s, TRANSCRIPTS[name], teachers)
    assert asked <= MAX_QUESTIONS
