"""One conversation, inputs in and acts out (agent/session.py), on the real parser and store."""

import numpy as np
import pytest

from agent.core import synthetic
from agent.core.concepts import Demonstration
from agent.dialogue import State
from nlg.replies import LEARN_MORE

PAPER_QUESTIONS = [
    "Is the green block always stationary?",
    "Is the red block always moving?",
    "Is the red block always about the same distance from the green block?",
    "Does the red block always move in the same direction relative to the green block?",
]
PAPER_PARTS = ["the green block is always stationary", "the red block is always moving",
               "the red block is always about the same distance from the green block",
               "the red block always moves in the same direction relative to the green block"]
PAPER_GROUP = ("So around means: the green block is always stationary, and the red block is always moving, is always "
               "about the same distance from the green block and always moves in the same direction relative to the "
               "green block. Is that right?")
"""The paper's four questions, asked at once (one question confirming several patterns)."""
TYPED_AROUND = ["move the red block to the east of the green block", "now to its north", "now to its west",
                "now to its south", "done"]


def step(session, item):
    return session.handle_demo(item) if isinstance(item, Demonstration) else session.handle_text(item)


def play(session, script):
    """Run (input, [(act, expects), ...] or None) rows; each reply's acts must match the row."""
    replies = []
    for item, expected in script:
        reply = step(session, item)
        got = [(a.act.value, a.expects.value) for a in reply.acts]
        if expected is not None:
            assert got == expected, f"after {item!r}: {got} ({reply.texts})"
        replies.append(reply)
    return replies


def answer_all(session, word="yes"):
    texts = []
    while session.state is State.VERIFYING:
        texts += step(session, word).texts
    return texts


ASK = [("ask_confirm", "yes_no")]


def test_session_paper_dialogue_asks_the_four_questions(make_session):
    s = make_session()
    r1, r2 = play(s, [
        ("Can you move the red block around the green block?", [("ask_demo", "demonstration")]),
        (synthetic.around(clockwise=True, wobble=0.25), ASK),
    ])
    assert r1.texts == ["Can you show me what around means?"]
    assert r2.texts == [PAPER_GROUP]
    q = r2.acts[0].question
    assert q["kind"] == "group" and q["parts"] == PAPER_PARTS and len(q["patterns"]) == 4
    assert q["template"] == "always" and q["feature"] == "mos" and q["binding"] == {"theme": "red", "landmark": "green"}
    assert 0 < q["confidence"] <= 1
    # "no" asks which part is wrong; the answer names it, the rest is confirmed
    (which,) = play(s, [("no", [("ask_confirm", "utterance")])])
    assert which.texts[0].startswith("Which part is wrong? 1: the green block is always stationary; 2:")
    assert which.acts[0].question["kind"] == "which"
    r = s.handle_text("the third")
    assert r.texts[0] == "I see: the red block does not have to be about the same distance from the green block all the time."
    queue = s.lesson.queue
    assert [m.pattern.key for m in queue.rejected] == ["step qdc(theme,landmark) ="]
    assert {"always mos(landmark) = s", "always mos(theme) = m", "step qtc_c3(theme,landmark) ="} <= \
        {m.pattern.key for m in queue.confirmed}
    assert s.answers[0]["wrong"] == ["step qdc(theme,landmark) ="]


def test_session_grouped_no_naming_the_part_and_dont_know(make_session):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK)])
    r = s.handle_text("no, it does not stay the same distance")
    assert r.texts[0] == "I see: the red block does not have to be about the same distance from the green block all the time."
    t = make_session("b")
    play(t, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK), ("no", [("ask_confirm", "utterance")])])
    # not knowing which part: the agent asks about each part that still decides something
    r = t.handle_text("I don't know")
    assert r.texts[0] == "Then let me ask about each part." and r.texts[1] == "Is the green block always stationary?"


def test_session_another_demonstration_keeps_only_what_both_show(make_session, store):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK)])
    answer_all(s)
    first = store.get("around")
    r = s.handle_text("here is another one")
    assert r.texts == ["Go ahead: show me around once more."] and s.state is State.AWAIT_DEMO
    r = s.handle_demo(synthetic.around(clockwise=True, wobble=0.1, radius=0.14, start_angle=0.5))
    answer_all(s)
    again = store.get("around")
    assert len(again.demos) == 2 and set(first.confirmed) <= set(again.confirmed)
    assert s.state is State.IDLE


def test_session_learns_stores_and_performs(make_session, store, performer):
    s = make_session(performer=performer)
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK)])
    texts = answer_all(s)
    assert "around" in store.names()
    assert "OK. Let me slide the red block around the green block." in texts
    assert s.state is State.IDLE
    # a known concept goes straight to performing
    (r,) = play(s, [("slide the red block around the green block", [("perform_start", "none"), ("perform_done", "utterance")])])
    assert [(t.previous.value, t.state.value) for t in r.transitions] == [("idle", "performing"), ("performing", "idle")]
    assert r.texts[0] == "OK. Let me slide the red block around the green block."
    # the blocks are where the performance left them: "where is the red block?" speaks of its end
    ex = performer.last.execution
    red = ex.objects.index("red")
    assert np.allclose(s.scene.objects[s.scene.ids.index("red")].position, ex.pos[-1, red])
    assert s.scene_now().objects[s.scene.ids.index("red")].yaw == pytest.approx(float(ex.yaw[-1, red]))
    # a known action without the block it goes round: asked in plain words, nothing performed
    (r,) = play(s, [("move the red block around", [("inform", "utterance")])])
    assert r.texts == ["Which block should I move the red block around? Say, for example, "
                       "'move the red block around the green block'."]
    assert s.state is State.IDLE and "role" not in r.texts[0]


def test_session_typed_demonstration(make_session, store):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", [("ask_demo", "demonstration")])]
         + [(t, [("inform", "demonstration")]) for t in TYPED_AROUND[:-1]] + [(TYPED_AROUND[-1], ASK)])
    assert s.state is State.VERIFYING
    first = s.lesson.demos[0]
    assert first.source == "typed:a" and np.allclose(np.diff(first.t), 1 / 30)  # the tracker's sampling
    # green (the landmark) did not move (but for the tracker's jitter); red went to the east,
    # north, west and south of it, 2 blocks away, and ended there
    red, green = first.index("red"), first.index("green")
    assert np.allclose(first.pos[:, green], [0.0, 0.0], atol=0.003)
    for target in [[0.1, 0.0], [0.0, 0.1], [-0.1, 0.0], [0.0, -0.1]]:
        assert np.linalg.norm(first.pos[:, red] - target, axis=1).min() < 0.003
    assert np.allclose(first.pos[-1, red], [0.0, -0.1], atol=0.003)
    texts = answer_all(s)
    assert texts[-1] == "I know what around means now, but I cannot perform actions yet."
    assert "around" in store.names()


@pytest.mark.parametrize("word", ["that's enough questions"])
def test_session_enough_questions_stores_what_was_confirmed(make_session, store, word):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK), ("no", [("ask_confirm", "utterance")]),
             ("the second", None)])
    (r,) = play(s, [(word, [("inform", "none"), ("inform", "none"), ("inform", "utterance")])])
    assert r.texts[1].startswith("Now I know: to slide X around Y, Y stays put")  # the lesson in one sentence
    concept = store.get("around")
    assert [p.key for p in concept.confirmed] == ["always mos(landmark) = s", "step qdc(theme,landmark) =",
                                                  "step qtc_c3(theme,landmark) ="]
    assert [p.key for p in concept.rejected] == ["always mos(theme) = m"]
    assert concept.provenance["answers"][0]["answer"] == "no"
    assert s.state is State.IDLE


def test_session_refinement_asks_only_what_is_new(make_session, store):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK), ("yes", ASK), ("that's enough questions", None)])
    parent = store.get("around")
    assert len(parent.confirmed) == 4
    r = s.handle_text("move the red block around the green block clockwise")
    assert r.texts == ["Can you show me what around clockwise means?"]
    r = s.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    asked = [r.acts[-1].text] + answer_all(s)[:-1]
    assert asked and PAPER_GROUP not in asked and not set(asked) & set(PAPER_QUESTIONS)
    child = store.get("around clockwise")
    assert child.parent == "around"
    assert {p.key for p in parent.confirmed} <= {p.key for p in child.confirmed}


@pytest.mark.parametrize("text,expected", [
    ("What does around mean?", "I don't know what around means."),
    ("What do you know?", "I don't know any actions yet, but I learn them by watching you: ask me to do something "
                           "with the blocks, and show me how."),
    ("forget around", "I don't know what around means."),
    ("cancel", "There is nothing to cancel."),
    ("show it again", "There is nothing to show again yet. Ask me to do something first."),
    ("move the red block aroudn the green block", "I don't know the word \"aroudn\". Did you mean \"around\"? If you "
                                                  "meant \"aroudn\", say the same again and you can show me what it "
                                                  "means."),
    ("move the block around the green block", "Which block do you mean, the red one or the blue one?"),
    ("move the purple block around the green block", "I don't see a purple block. I see a red, a green and a blue block."),
])
def test_session_idle_replies(make_session, text, expected):
    s = make_session()
    r = s.handle_text(text)
    assert r.texts == [expected]
    assert r.acts[-1].expects.value == "utterance" and s.state is State.IDLE and not r.transitions


@pytest.mark.parametrize("request_text, answer", [
    ("move the block around the green block", "the red one"), ("move the block around the green block", "red"),
    ("move it around the green block", "the red block"),
])
def test_session_which_block_is_answered_by_naming_the_block(make_session, request_text, answer):
    """ "Which block do you mean, the red one or the blue one?" is answered as a person answers it: by the
    block alone; the request goes on with that block. Anything else is read as itself."""
    s = make_session()
    assert s.handle_text(request_text).texts[0].startswith("Which block do you mean")
    r = s.handle_text(answer)
    assert r.texts == ["Can you show me what around means?"] and s.state is State.AWAIT_DEMO
    assert s.pending.binding == {"theme": "red", "landmark": "green"}
    other = make_session()
    other.handle_text("move the block around the green block")
    assert other.handle_text("what do you know").texts[0].startswith("I don't know any actions yet")
    assert other.handle_text("the red one").texts[0].startswith("Sorry, I did not understand")  # asked once


def test_session_explain_list_forget_after_learning(make_session, store):
    s = make_session()
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK)])
    answer_all(s)
    (explain,) = s.handle_text("What does around mean?").texts
    assert explain.startswith("To slide X around Y: Y is always stationary; X is always moving;")
    assert s.handle_text("What do you know?").texts == ["I know around. " + LEARN_MORE]
    assert s.handle_text("forget around").texts == ["OK. I have forgotten what around means."]
    assert "around" not in store.names()


def drive_to(s, state):
    """Put session s into `state` by real inputs."""
    if state is State.IDLE:
        return
    s.handle_text("Can you move the red block around the green block?")
    if state is State.AWAIT_DEMO:
        return
    s.handle_text(TYPED_AROUND[0])
    if state is State.RECORDING:
        return
    for t in TYPED_AROUND[1:]:
        s.handle_text(t)


@pytest.mark.parametrize("state", [State.AWAIT_DEMO, State.RECORDING, State.VERIFYING])
def test_session_cancel_from_everywhere(make_session, store, state):
    s = make_session()
    drive_to(s, state)
    assert s.state is state
    r = s.handle_text("cancel")
    assert r.texts == ["OK, never mind."] and s.state is State.IDLE
    assert [(t.previous, t.state) for t in r.transitions] == [(state, State.IDLE)]
    assert store.names() == []
    # and the conversation goes on
    assert s.handle_text("Can you move the red block around the green block?").texts == ["Can you show me what around means?"]


@pytest.mark.parametrize("state", [State.AWAIT_DEMO, State.RECORDING, State.VERIFYING])
def test_session_timeout_goes_idle_and_stale_timers_are_dropped(make_session, state):
    s = make_session()
    drive_to(s, state)
    assert s.timeout(s.turn - 1).acts == ()  # stale: an older turn
    assert s.state is state
    r = s.timeout(s.turn)
    assert r.acts[0].act.value == "inform" and s.state is State.IDLE
    assert s.timeout(s.turn).acts == ()  # idle: nothing to time out


def test_session_unusable_demonstration_asks_again(make_session):
    s = make_session()
    s.handle_text("Can you move the red block around the green block?")
    still = Demonstration(t=np.arange(5.0), pos=np.zeros((5, 2, 2)), objects=("red", "green"),
                          binding={"theme": "red", "landmark": "green"})
    r = s.handle_demo(still)
    assert r.acts[-1].act.value == "ask_demo" and r.texts[0].startswith("I cannot use that demonstration:")
    assert s.state is State.AWAIT_DEMO
    r = s.handle_text("done")
    assert r.texts == ["You have not moved anything yet. Tell me each move, like 'move the red block to the east of "
                       "the green block' or 'now 2 blocks to the left', then say 'done'."]
    # a good one is taken afterwards
    assert s.handle_demo(synthetic.around(wobble=0.25)).texts == [PAPER_GROUP]


def test_session_show_it_again_restarts_a_typed_demo(make_session):
    s = make_session()
    drive_to(s, State.RECORDING)
    r = s.handle_text("show it again")
    assert s.state is State.AWAIT_DEMO and r.acts[-1].act.value == "ask_demo"
    assert s.typist is None


def test_session_inputs_out_of_place_get_polite_replies(make_session):
    s = make_session()
    r = s.handle_demo(synthetic.around())
    assert r.acts[0].act.value == "error" and "not waiting for a demonstration" in r.texts[0]
    drive_to(s, State.VERIFYING)
    r = s.handle_text("move the red block around the green block")
    assert r.texts[0].startswith("Please answer yes or no") and s.state is State.VERIFYING
    r = s.handle_text("What do you know?")
    assert [a.act.value for a in r.acts] == ["explain", "ask_confirm"]


def test_session_many_sessions_are_isolated(make_session, store):
    a, b = make_session("a"), make_session("b")
    a.handle_text("Can you move the red block around the green block?")
    b.handle_text("move the red block toward the green block")
    assert a.pending.concept == "around" and b.pending.concept == "toward"
    a.handle_demo(synthetic.around(wobble=0.25))
    assert b.state is State.AWAIT_DEMO and a.state is State.VERIFYING
    b.handle_text("cancel")
    assert a.state is State.VERIFYING
    answer_all(a)
    # one store shared: b sees what a taught
    assert b.handle_text("What do you know?").texts == ["I know around. " + LEARN_MORE]



def test_session_which_part_numbers_the_parts_as_the_grouped_question_said_them(make_session):
    """A part that lists alternatives ("keeps doing one thing the whole time: moving toward ...,
    or moving away ...") is said last among its subject's; "Which part is wrong?" numbers the
    parts in that same order, so "the third" is the third part the person heard (a clean
    synthetic circle asks such a group first)."""
    from agent.core.patterns import Pattern

    s = make_session()
    s.handle_text("move the red block around the green block")
    group = s.handle_demo(synthetic.around(clockwise=True))
    q = group.acts[-1].question
    assert q["kind"] == "group"
    heard = group.texts[-1]
    assert any(":" in part for part in q["parts"][:-1]) is False  # the listing part is the last one said
    which = s.handle_text("no")
    parts = which.acts[-1].question["parts"]
    assert parts == q["parts"]
    places = [heard.index(part.split(" ", 3)[-1]) for part in parts]  # each part's predicate in the sentence
    assert places == sorted(places), (heard, parts)
    for k, part in enumerate(parts, start=1):
        assert f"{k}: {part}" in which.texts[-1]
    s.handle_text("the third")
    assert s.answers[-1]["wrong"] == [Pattern.from_json(q["patterns"][2]).key]


def test_session_a_broken_performer_is_reported_in_plain_words(make_session, store):
    """The performer is an outside thing (a simulator in another process): when it raises, the
    person hears what happened in plain words, never an exception's name, and the concept stays."""
    def broken(concept, scene, binding):
        raise RuntimeError("the performing process stopped")

    s = make_session(performer=broken)
    play(s, [("Can you move the red block around the green block?", None),
             (synthetic.around(clockwise=True, wobble=0.25), ASK)])
    texts = answer_all(s)
    said = texts[-1]
    assert said.startswith("I could not slide the red block around the green block. Something went wrong"), texts
    assert "Error" not in said and "process" not in said
    assert "around" in store.names() and s.state is State.IDLE


def test_a_new_word_is_taught_by_showing_and_performed_when_said_another_way(make_session, performer, store):
    """A word the lexicon does not know, and that is no typing slip of one it does, is a new word to
    learn: "move the red block in a zigzag toward the green block" asks for a demonstration of
    "toward zigzag" (it refused every such request before: "I don't know the word "zigzag". Can you
    say it another way?"). Learned from typed moves, it is performed when asked with the new word
    as the verb ("zigzag the red block toward the blue block": the same words, another order),
    explained and forgotten by either order of its words, and a typing slip still asks what was meant."""
    s = make_session(performer=performer)
    assert s.handle_text("move the red block in a zigzag toward the green block").texts == \
        ["Can you show me what toward zigzag means?"]
    assert s.state is State.AWAIT_DEMO and s.pending.parent is None
    for line in ["the red block starts 6 blocks west of the green block", "now 2 blocks east", "now 1 block north",
                 "now 2 blocks east", "now 1 block south", "done"]:
        said = s.handle_text(line).texts
    assert s.state is State.VERIFYING, said
    answer_all(s)
    assert store.names() == ["toward zigzag"]
    said = s.handle_text("zigzag the red block toward the blue block").texts
    assert said[0] == "OK. Let me zigzag the red block toward the blue block.", said
    assert said[-1].startswith("Done: I zigzagged the red block toward the blue block."), said
    said = s.handle_text("move the red block in a zigzag toward the green block").texts
    assert said[0] == "OK. Let me slide the red block toward the green block zigzag.", said
    explained = s.handle_text("what does zigzag toward mean?").texts[0]
    assert explained.startswith("To slide X toward Y zigzag: Y is always stationary"), explained
    assert "zigzag" not in s.handle_text("move the red block aroudn the green block").texts[0].split("Did you mean")[1]
    assert s.handle_text("forget zigzag toward").texts[0] == "OK. I have forgotten what toward zigzag means."
    assert store.names() == []


def test_a_new_word_that_looks_like_a_slip_is_learned_when_said_again(make_session, store):
    """"bounce" is one letter from "once": taken for a slip it was refused for good. Now the agent
    asks, and the same request said again is what was meant: it asks for a demonstration. A word
    that describes a block rather than a way of moving ("the turquoise block") is no action word."""
    s = make_session()
    said = s.handle_text("bounce the red block toward the green block").texts
    assert said == ['I don\'t know the word "bounce". Did you mean "once"? If you meant "bounce", say the same '
                    'again and you can show me what it means.'], said
    assert s.state is State.IDLE
    assert s.handle_text("bounce the red block toward the green block").texts == \
        ["Can you show me what bounce toward means?"]
    assert s.state is State.AWAIT_DEMO
    s.handle_demo(synthetic.straight())
    answer_all(s)
    assert store.names() == ["bounce toward"]
    # a word learned is a known word: no "Did you mean" for it any more, in any request
    assert s.handle_text("bounce the blue block past the red block").texts == ["Can you show me what bounce past means?"]
    s.handle_text("cancel")
    said = s.handle_text("move the turquoise block around the green block").texts[0]
    assert said.startswith('I don\'t know the word "turquoise". Can you say it another way'), said
    said = s.handle_text("move the red block around the shell").texts[0]
    assert said.startswith('I don\'t know the word "shell".'), said
    assert s.state is State.IDLE and store.names() == ["bounce toward"]


def test_between_two_blocks_binds_both_and_is_performed_between_them(make_session, performer, store):
    """"between the red block and the green block" names two blocks. The request used to keep the
    first and drop the second ("Let me slide the blue block between the red block."), and "between the
    red and green blocks" asked "Which one of the red and green blocks do you mean?" and lost the
    request. Now both are bound (roles landmark and landmark2), a typed step can go "between" two
    blocks, the lesson speaks of both, and the concept is performed ending between the two."""
    s = make_session(performer=performer)
    assert s.handle_text("move the blue block between the red block and the green block").texts == \
        ["Can you show me what between means?"]
    assert s.pending.binding == {"theme": "blue", "landmark": "red", "landmark2": "green"}
    for line in ["first put the red block 4 blocks south of the green block",
                 "first put the blue block 3 blocks east of the green block", "now 2 blocks south"]:
        s.handle_text(line)
    said = s.handle_text("now between the red block and the green block").texts[0]
    assert said.startswith("OK, the blue block slides between the red block and the green block"), said
    s.handle_text("done")
    assert s.state is State.VERIFYING
    texts = answer_all(s)
    concept = store.get("between")
    assert concept.roles == ("theme", "landmark", "landmark2")
    assert any(t.startswith("Now I know: to slide X between Y and Z,") for t in texts), texts
    assert "OK. Let me slide the blue block between the red block and the green block." in texts
    ex = performer.last.execution
    at = {o: ex.pos[-1, ex.objects.index(o), :2] for o in ("blue", "red", "green")}
    # the mover ends nearer the midpoint of the two than either is to it, and inside the pair's span
    gap = np.linalg.norm(at["red"] - at["green"])
    mid = (at["red"] + at["green"]) / 2
    assert np.linalg.norm(at["blue"] - mid) < gap / 2, at
    # the other form of the request is the same concept, with both blocks
    said = s.handle_text("what does between mean?").texts[0]
    assert said.startswith("To slide X between Y and Z:"), said
    said = s.handle_text("put the red block between the green and blue blocks").texts
    assert said[0] == "OK. Let me slide the red block between the green block and the blue block.", said


def test_which_one_of_a_set_is_answered_like_which_block(make_session):
    """"around the red and green blocks" asks which one is meant; the answer ("the red one") was
    not understood ("Sorry, I did not understand that") and the request was lost. It is read in
    the set's place, as the answer to "Which block do you mean?" is."""
    s = make_session()
    assert s.handle_text("move the blue block around the red and green blocks").texts == \
        ["Which one of the red and green blocks do you mean?"]
    assert s.handle_text("the red one").texts == ["Can you show me what around means?"]
    assert s.pending.binding == {"theme": "blue", "landmark": "red"}
