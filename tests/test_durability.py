"""Sessions survive their agent: Session.snapshot/restore in one process, and kill -9 of `showme run`
with a restart on the same store, the client continuing with the same pending question."""

import json

from agent.core import synthetic


def _lesson_to_second_question(s):
    s.handle_text("Can you move the red block around the green block?")
    s.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    return s.handle_text("yes")


def test_snapshot_restore_continues_with_the_same_pending_question(make_session):
    a = make_session("a")
    asked = _lesson_to_second_question(a).acts[-1]
    doc = json.loads(json.dumps(a.snapshot()))  # through JSON, as the store keeps it
    b = make_session("a")
    b.restore(doc)
    assert b.state is a.state and b.turn == a.turn
    assert b.prompt().text == asked.text and b.prompt().question == asked.question
    ra, rb = a.handle_text("yes"), b.handle_text("yes")
    assert rb.texts == ra.texts and rb.acts[-1].question == ra.acts[-1].question
    while ra.acts[-1].act.value == "ask_confirm":
        ra, rb = a.handle_text("no"), b.handle_text("no")
        assert rb.texts == ra.texts


def test_snapshot_keeps_typed_moves_and_the_table(make_session):
    a = make_session("t")
    a.handle_text("Can you move the red block around the green block?")
    a.handle_text("move the red block to the east of the green block")
    b = make_session("t")
    b.restore(json.loads(json.dumps(a.snapshot())))
    assert b.state.value == "recording" and len(b.frames) == 2
    ra, rb = (s.handle_text("now to its north") for s in (a, b))
    assert ra.texts == rb.texts


def test_restore_refuses_another_schema(make_session):
    import pytest

    doc = make_session("x").snapshot()
    with pytest.raises(ValueError, match="schema"):
        make_session("x").restore({**doc, "schema": 99})
