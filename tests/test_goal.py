"""Multi-object goals through the dialogue (agent/session.py): "build a row of blocks", "stack the
blocks", "line up the blocks" ask for a demonstration, learn it with the paper's dynamic binding,
ask about it in English and perform it in pybullet; real spaCy, real pybullet (DIRECT), real zenoh."""

import dataclasses
import re

import numpy as np
import pytest

from agent.core import features as F
from agent.core import synthetic
from agent.core.concepts import DYNAMIC_ROLES, Pattern, set_binding, set_members
from agent.dialogue import State
from agent.teacher import TruthfulTeacher
from nlg.replies import goal_phrase, set_phrase
from sim.scene import Block
from test_sequence import is_even_row
from test_stack import is_stack

ENGLISH_FEATURES = {"on", "turn", "align"}

RAW = re.compile(r"\b(" + "|".join(sorted(set(F.FEATURES.names()) - ENGLISH_FEATURES, key=len, reverse=True))
                 + r")\b|last_moved|next_moved|compare its|[<>=]")
"""What a question in English never says: a feature's name (qdc, cardir, mos, qtc_c1...), a role's
id, the generic fallback wording, an operator (the names 'on', 'turn' and 'align' are English words)."""


def _raw(text):
    """The raw words of a question that are not English (empty when it reads as English)."""
    return [m.group(0) for m in RAW.finditer(text)]


def teacher_for(kind):
    """A truthful teacher of rows or stacks: its evidence is six other synthetic ones of three
    to five blocks (as in tests/test_stack.py)."""
    make = getattr(synthetic, kind)
    witnesses = [make(ids=("a", "b", "c", "d", "e")[:n], rng=np.random.default_rng(100 + s))
                 for s, n in enumerate((3, 4, 5, 3, 4, 5))]
    return TruthfulTeacher.from_demos(witnesses, roles=(), dynamic=True)


def teach(session, first, teacher, enough_after=None):
    """Answer every question truthfully from the reply `first` on (or, with `enough_after`,
    that many, then "that's enough questions"); the questions asked and the last reply."""
    reply, asked = first, []
    while session.state is State.VERIFYING:
        act = reply.acts[-1]
        assert act.act.value == "ask_confirm", reply.texts
        asked.append(act)
        if enough_after is not None and len(asked) > enough_after:
            reply = session.handle_text("that's enough questions")
            break
        reply = session.handle_text(teacher.reply(act.question))
    return asked, reply


def patterns_of(act):
    """The patterns a question asked about: the parts of a grouped question, or its one pattern."""
    return [Pattern.from_json(p) for p in act.question.get("patterns") or [act.question]]


def check_english(asked):
    for act in asked:
        assert act.question["roles"] == list(DYNAMIC_ROLES), act.question
        assert not _raw(act.text), f"{act.text!r} says {_raw(act.text)}"
        assert "the block moved last" in act.text and "the next block moved" in act.text, act.text


def final_row(result):
    ex = result.execution
    return is_even_row(ex.pos[-1], [ex.objects.index(o) for o in result.plan.order], 0.05)


def final_stack(result):
    ex = result.execution
    assert ex.z is not None
    return is_stack(ex.pos[-1], ex.z[-1], [ex.objects.index(o) for o in result.plan.order], 0.05)


# -- the dialogue, in a session -----------------------------------------------------------


def test_goal_build_a_row_asks_learns_and_performs_a_row(make_session, store, performer, chat_scene):
    s = make_session(performer=performer)
    r = s.handle_text("build a row of blocks")
    assert r.texts == ["Can you show me what row means?"] and r.acts[-1].expects.value == "demonstration"
    assert s.state is State.AWAIT_DEMO
    assert set_members(s.pending.binding) == ("red", "green", "blue")  # "the blocks": every block of the scene
    asked, last = teach(s, s.handle_demo(synthetic.row()), teacher_for("row"))
    assert asked  # one grouped question may hold the two patterns that make a row (below)
    check_english(asked)
    keys = {p.key for a in asked for p in patterns_of(a)}
    assert {"step qdc(last_moved,next_moved) =", "step cardir(last_moved,next_moved) ="} <= keys
    assert last.texts[-2:] == ["OK. Let me build the red, green and blue blocks into a row.",
                               "Done: I built the red, green and blue blocks into a row."]
    assert s.state is State.IDLE
    concept = store.get("row")
    assert concept is not None and concept.params["dynamic"] and set(DYNAMIC_ROLES) <= set(concept.roles)
    result = performer.last
    assert result.ok, result.message
    assert sorted(result.plan.order) == sorted(chat_scene.ids)
    ok, why = final_row(result)
    assert ok, why
    # known now: performed straight away, in a new arrangement of the blocks
    r = s.handle_text("line up the blocks")
    assert [(t.previous.value, t.state.value) for t in r.transitions] == [("idle", "performing"), ("performing", "idle")]
    assert r.texts == ["OK. Let me line up the red, green and blue blocks.", "Done: I lined up the red, green and blue blocks."]
    assert performer.last is not result and performer.last.ok
    ok, why = final_row(performer.last)
    assert ok, why


def test_goal_stack_the_blocks_asks_learns_and_performs_a_stack(make_session, store, performer):
    s = make_session(performer=performer)
    assert s.handle_text("stack the blocks").texts == ["Can you show me what stack means?"]
    asked, last = teach(s, s.handle_demo(synthetic.stack()), teacher_for("stack"))
    check_english(asked)
    on = [(a, k) for a in asked for k, p in enumerate(patterns_of(a)) if p.feature == "on"]
    assert on and all(a.question.get("parts", [a.text])[k] in ("the block moved last is always under the next block "
                                                               "moved", "Is the block moved last always under the next "
                                                               "block moved?") for a, k in on)
    assert last.texts[-2:] == ["OK. Let me stack the red, green and blue blocks.", "Done: I stacked the red, green and blue blocks."]
    assert Pattern("always", "on", DYNAMIC_ROLES, "=", "under") in store.get("stack").confirmed
    result = performer.last
    assert result.ok, result.message
    assert [st["op"] for st in result.plan.steps].count("place") == 2
    ok, why = final_stack(result)
    assert ok, why
    # "what does stack mean?" reads the goal's patterns in English
    expl = s.handle_text("What does stack mean?").texts[0]
    assert expl.startswith("To make a stack: ") and "the block moved last is always under the next block moved" in expl


def test_goal_enough_questions_performs_a_row_of_the_named_blocks(make_session, store, performer, chat_scene):
    s = make_session(performer=performer)
    assert s.handle_text("line up the red, green and blue blocks").texts == ["Can you show me what row means?"]
    assert set_members(s.pending.binding) == ("red", "green", "blue")
    asked, last = teach(s, s.handle_demo(synthetic.row(rng=np.random.default_rng(3))), teacher_for("row"),
                        enough_after=1)
    n = len(store.get("row").confirmed)  # the first (grouped) question confirmed several at once
    assert n >= 2 and last.texts[0] == f"OK, no more questions. I will go by the {n} things you confirmed."
    assert last.texts[-1] == "Done: I lined up the red, green and blue blocks."
    ok, why = final_row(performer.last)
    assert ok, why
    # in a scene of four, "the red, green and blue blocks" are the ones that move
    scene = chat_scene.with_objects(list(chat_scene.objects) + [Block("yellow", "yellow", 0.05, (-0.3, 0.25))])
    s = make_session(sid="b", performer=performer, scene=scene)
    r = s.handle_text("line up the red, green and blue blocks")
    assert r.texts == ["OK. Let me line up the red, green and blue blocks.", "Done: I lined up the red, green and blue blocks."]
    assert performer.last.ok, performer.last.message
    assert sorted(performer.last.plan.order) == ["blue", "green", "red"]
    ok, why = final_row(performer.last)
    assert ok, why
    # two blocks make one pair: "the same distance and direction at every step" has nothing to
    # compare and holds, as the planner judged it
    r = s.handle_text("line up the red and blue blocks")
    assert r.texts == ["OK. Let me line up the red and blue blocks.", "Done: I lined up the red and blue blocks."]
    assert performer.last.ok, performer.last.message
    assert sorted(performer.last.plan.order) == ["blue", "red"]


def test_goal_typed_moves_teach_a_set(make_session, store):
    s = make_session()
    s.handle_text("build a row of blocks")
    for line in ("move the green block to the east of the red block", "move the blue block to the east of the green block"):
        assert s.handle_text(line).acts[-1].expects.value == "demonstration"
    r = s.handle_text("done")
    assert s.state is State.VERIFYING and r.acts[-1].question["roles"] == list(DYNAMIC_ROLES)
    demo = s.lesson.demos[0]
    assert demo.source == "typed:a" and set(demo.objects) == {"red", "green", "blue"}
    while s.state is State.VERIFYING:
        r = s.handle_text("yes")
    assert r.texts[-1] == "I know what row means now, but I cannot perform actions yet."
    assert store.get("row").params["dynamic"]


@pytest.mark.parametrize("text, said", [
    ("stack the yellow blocks", "I don't see a yellow block. I see a red, a green and a blue block."),
    ("build a row of four blocks", "I see only 3 blocks like that. I see a red, a green and a blue block."),
])
def test_goal_blocks_that_are_not_there_get_an_answer(make_session, text, said):
    s = make_session()
    assert s.handle_text(text).texts == [said]
    assert s.state is State.IDLE and s.pending is None


def test_goal_demonstration_with_one_block_is_refused(make_session):
    s = make_session()
    s.handle_text("stack the blocks")
    one = synthetic.row(ids=("red",))
    r = s.handle_demo(one)
    assert r.texts == ["I cannot use that demonstration: it shows 1 block; a set needs at least two. Can you show me again?"]
    assert s.state is State.AWAIT_DEMO


def test_goal_one_block_and_another_requests_are_unchanged(make_session):
    s = make_session()
    assert s.handle_text("stack the red block on the green block").texts == ["Can you show me what on means?"]
    assert s.pending.binding == {"theme": "red", "landmark": "green"} and not s.pending.dynamic


def test_goal_wording():
    assert set_phrase(["the red block", "the green block", "the blue block"]) == "the red, green and blue blocks"
    assert set_phrase(["the red block"]) == "the red block"
    assert goal_phrase("stack", "stack", ["the red block", "the blue block"]) == "stack the red and blue blocks"
    assert goal_phrase("line", "row", ["the red block", "the blue block"]) == "line up the red and blue blocks"
    assert goal_phrase("put", "pile", ["the red block", "the blue block"]) == "put the red and blue blocks into a pile"
    assert set_binding(["red", "green", "red"]) == {"set1": "red", "set2": "green"}
    assert set_members({"theme": "x", "set10": "c", "set2": "b", "set1": "a"}) == ("a", "b", "c")


# -- the same over zenoh, performed by the simulator peer -------------------------------------


def test_goal_stack_over_zenoh_performed_by_the_sim_peer(zenoh_endpoint, tmp_path):
    from agent.app import BusPerformer, open_agent
    from agent.bus.config import loopback_config
    from agent.client import Client
    from sim.capture import demo_message

    with open_agent(loopback_config(listen=[zenoh_endpoint]), store_path=tmp_path / "c.db", with_sim=True,
                    instance="goal") as app, Client(app.session, app.keys, timeout_s=60).conversation() as client:
        assert isinstance(app.performer, BusPerformer)
        (ask,) = client.say("stack the blocks")
        assert ask.text == "Can you show me what stack means?" and ask.expects.value == "demonstration"
        teacher = teacher_for("stack")
        turns = client.show(demo_message(synthetic.stack(rng=np.random.default_rng(1))))  # heights go over the wire
        asked = []
        while turns[-1].act.value == "ask_confirm":
            asked.append(turns[-1])
            assert not _raw(turns[-1].text), turns[-1].text
            turns = client.say(teacher.reply(turns[-1].question))
        assert any(p.feature == "on" for t in asked for p in t.question.patterns or [t.question])
        assert [t.text for t in turns[-2:]] == ["OK. Let me stack the red, green and blue blocks.",
                                                "Done: I stacked the red, green and blue blocks."]
        result = app.performer.last
        assert result.ok, result.message
        ok, why = final_stack(result)
        assert ok, why
        assert "stack" in app.store.names()
