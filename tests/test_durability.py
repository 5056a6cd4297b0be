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


def _restored(make_session, a):
    b = make_session(a.sid)
    b.restore(json.loads(json.dumps(a.snapshot())))
    return b


def test_snapshot_restore_mid_grouped_question_which_part_and_another_demo(make_session):
    """A grouped question, its 'which part is wrong?' and a second demonstration ('here is another
    one') continue after a restore exactly as they would have: a fresh copy every turn."""
    a = make_session("g")
    a.handle_text("Can you move the red block around the green block?")
    asked = a.handle_demo(synthetic.around(clockwise=True, wobble=0.25)).acts[-1]
    assert asked.question["kind"] == "group" and len(asked.question["parts"]) >= 2
    script = iter(["no", "2", "no", "yes", "no", "yes", "no", "yes", "no", "yes"])
    while a.state.value == "verifying":
        b = _restored(make_session, a)
        assert b.expects is a.expects and b.which == a.which
        assert (b.prompt().text, b.prompt().question) == (a.prompt().text, a.prompt().question)
        said = next(script)
        ra, rb = a.handle_text(said), b.handle_text(said)
        assert rb.texts == ra.texts and rb.acts[-1].question == ra.acts[-1].question
    assert a.store.get("around") is not None
    a.handle_text("here is another one")
    assert a.state.value == "await_demo" and a.more_of == "around"
    b = _restored(make_session, a)
    assert b.more_of == "around" and b.prompt().text == a.prompt().text
    demo = synthetic.around(clockwise=True, wobble=0.1)
    ra, rb = a.handle_demo(demo), b.handle_demo(demo)
    assert rb.texts == ra.texts and rb.acts[-1].question == ra.acts[-1].question
    while a.state.value == "verifying":
        b = _restored(make_session, a)
        ra, rb = a.handle_text("yes"), b.handle_text("yes")
        assert rb.texts == ra.texts


def test_snapshot_keeps_typed_moves_and_the_table(make_session):
    a = make_session("t")
    a.handle_text("Can you move the red block around the green block?")
    a.handle_text("move the red block to the east of the green block")
    b = make_session("t")
    b.restore(json.loads(json.dumps(a.snapshot())))
    assert b.state.value == "recording" and len(b.typist.slides) == 1
    ra, rb = (s.handle_text("now to its north") for s in (a, b))
    assert ra.texts == rb.texts


def test_a_restored_session_keeps_its_last_performance_and_demonstration(make_session, performer):
    """After a restore, "what did you do?" says what the agent did before, and the last demonstration
    and performance (what showme chat and a client draw) are there, the same frames."""
    import numpy as np

    a = make_session("p", performer=performer)
    a.handle_text("Can you move the red block around the green block?")
    a.handle_demo(synthetic.around(clockwise=True, wobble=0.25))
    while a.state.value == "verifying":
        a.handle_text("yes")
    assert a.n_performed == 1 and a.last_result is not None
    recap = a.handle_text("what did you do?").texts
    assert not recap[0].startswith("I haven't done anything")
    b = _restored(make_session, a)  # no performer: nothing is done again, only remembered
    assert b.handle_text("what did you do?").texts == recap
    assert np.allclose(b.last_demo.pos, a.last_demo.pos, atol=1e-5) and b.last_demo.objects == a.last_demo.objects
    assert np.allclose(b.last_demo.t, a.last_demo.t, atol=1e-5) and b.last_demo.binding == a.last_demo.binding
    ea, eb = a.last_result.execution, b.last_result.execution
    assert (eb is None) == (ea is None) and b.last_result.ok == a.last_result.ok
    if ea is not None:
        assert np.allclose(eb.pos, ea.pos, atol=1e-5) and eb.objects == ea.objects and eb.colours == ea.colours
        assert [r.status for r in eb.steps] == [r.status for r in ea.steps]
    c = _restored(make_session, b)  # a restored session's own snapshot keeps them too
    assert c.handle_text("what did you do?").texts == recap


def test_restore_refuses_another_schema(make_session):
    import pytest

    doc = make_session("x").snapshot()
    with pytest.raises(ValueError, match="schema"):
        make_session("x").restore({**doc, "schema": 99})


def test_kill_9_mid_lesson_then_restart_continues_with_the_same_question(tmp_path, service_factory):
    """`showme run` killed with SIGKILL while a question is pending; restarted on the same store, the
    client (the same session id) gets the same question again, and what was confirmed is kept."""
    import signal

    import zenoh

    from agent.bus.config import free_port, loopback_config
    from agent.bus.keys import Keys
    from agent.bus.messages import ConceptList, DialogueStartRequest
    from agent.bus.node import request, wait_until
    from turns_client import DialogueClient

    keys = Keys()
    port, store = free_port(), tmp_path / "c.db"
    proc = service_factory(port, store, "--no-sim", "--no-perform")
    assert proc.stdout.readline(), (tmp_path / "service-0.log").read_text()[-3000:]
    with zenoh.open(loopback_config(connect=[f"tcp/127.0.0.1:{port}"])) as s:
        with DialogueClient(s, keys, timeout_s=30) as c:
            c.say("Can you move the red block toward the green block?")
            c.confirm_all(c.show(synthetic.around(clockwise=True, wobble=0.25)))  # 'toward' learned
            c.say("Can you move the red block around the green block?")
            first = c.show(synthetic.around(clockwise=True, wobble=0.25))[-1]
            confirmed = first.question.patterns  # "yes" to the first (grouped) question confirms these
            pending = c.say("yes")[-1]
            assert pending.expects.value == "yes_no" and pending.text != first.text
            sid = c.sid
            c.sid = None  # the session must outlive this client object (no dialogue/end)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        again = service_factory(port, store, "--no-sim", "--no-perform")
        assert again.stdout.readline(), (tmp_path / "service-1.log").read_text()[-3000:]
        wait_until(lambda: list(s.info.peers_zid()), 30, "the client to reconnect")
        (env,) = request(s, keys.dialogue_start(), DialogueStartRequest(session_id=sid), timeout_s=30)
        assert env.data.resumed and env.data.agent == "agent/svc"
        resumed = env.data.prompt  # where we were: the same pending question
        assert resumed.text == pending.text and resumed.question == pending.question
        with DialogueClient(s, keys, session_id=sid, timeout_s=30) as c:
            assert c.sid == sid
            c.confirm_all(c.say("yes"))
        (env,) = request(s, keys.concepts(), timeout_s=10)
        assert isinstance(env.data, ConceptList) and sorted(x.name for x in env.data.concepts) == ["around", "toward"]
        assert len(_stored(store, "toward").confirmed) >= 1
        def fields(p):
            return p.template, p.feature, tuple(p.roles), p.op, p.value

        assert confirmed and {fields(p) for p in confirmed} <= {fields(p) for p in _stored(store, "around").confirmed}


def _stored(path, name):
    from agent.store import ConceptStore

    with ConceptStore(path) as st:
        return st.get(name)


def test_snapshot_restore_keeps_which_block_was_asked(make_session):
    """A restore between "Which block do you mean, ...?" and its answer ("the red one") goes on with
    the request, as the session before it would have."""
    a = make_session("w")
    assert a.handle_text("move the block around the green block").texts[0].startswith("Which block do you mean")
    b = _restored(make_session, a)
    r = b.handle_text("the red one")
    assert r.texts == ["Can you show me what around means?"]
    assert b.pending.binding == {"theme": "red", "landmark": "green"}
