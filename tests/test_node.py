"""The agent's zenoh adapter (agent/node.py) and `showme run`, over real zenoh on loopback."""

import json
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from agent.bus.config import free_port, loopback_config
from agent.bus.keys import Keys
from agent.bus.messages import (
    ConceptList,
    DialogueInput,
    DialogueStartRequest,
    DialogueTurn,
    Error,
    ConceptDoc,
    encode,
)
from agent.bus.node import Inbox, RemoteError, publish, request, wait_until
from agent.client import Client
from sim.capture import demo_message
from agent.core import synthetic
from paper import paper_group, paper_parts

SHOWME = str(Path(sys.executable).with_name("showme"))
"""The installed console script (a test runs it once by subprocess, STYLE.md section 9)."""

KEYS = Keys()


def paper_dialogue(client, publish_bare=False):
    """The paper's scenario up to its four questions, asked at once; the turn that asks them."""
    (ask,) = client.say("Can you move the red block around the green block?")
    assert ask.text == "Can you show me what around means?" and ask.expects.value == "demonstration"
    demo = synthetic.around(clockwise=True, wobble=0.25)
    if publish_bare:  # a bare Demonstration JSON document on demo/<sid>
        client.session.put(KEYS.demo(client.sid), json.dumps(demo.to_json()))
        turns = client.collect()
    else:
        turns = client.show(demo_message(demo))
    asked = turns[-1]
    assert asked.act.value == "ask_confirm" and asked.expects.value == "yes_no"
    return asked


def test_node_paper_dialogue_over_zenoh(agent_node, store):
    node, session = agent_node
    with Client(session, KEYS, timeout_s=20).conversation() as client:
        asked = paper_dialogue(client, publish_bare=True)
        assert asked.text == paper_group() and list(asked.question.parts) == paper_parts()
        assert asked.question.feature == "mos" and asked.question.binding["landmark"] == "green"
        wait_until(lambda: client.state_names() and True, 5, "states")
        while client.say("yes")[-1].act.value == "ask_confirm":
            pass
        assert "around" in store.names()
        (env,) = request(session, KEYS.concepts(), timeout_s=10)
        assert isinstance(env.data, ConceptList) and [c.key for c in env.data.concepts] == ["around"]
        (doc,) = request(session, KEYS.concept("around"), timeout_s=10)
        assert isinstance(doc.data, ConceptDoc) and doc.data.concept["name"] == "around"
        with pytest.raises(RemoteError) as err:
            request(session, KEYS.concept("zigzag"), timeout_s=10)
        assert err.value.code == "not_found"


def test_node_publishes_states(agent_node):
    node, session = agent_node
    with Client(session, KEYS, timeout_s=20).conversation() as client:
        client.say("Can you move the red block around the green block?")
        client.say("move the red block to the east of the green block")
        client.say("cancel")
        states = []
        wait_until(lambda: states.extend(client.state_names()) or states[-1:] == ["idle"] and len(states) >= 4,
                   5, "the state publications")
        assert states == ["idle", "await_demo", "recording", "idle"]


def test_node_many_sessions_isolated(agent_node):
    node, session = agent_node
    with Client(session, KEYS, timeout_s=20).conversation() as a, Client(session, KEYS, timeout_s=20).conversation() as b:
        assert a.sid != b.sid
        assert a.say("Can you move the red block around the green block?")[0].text == "Can you show me what around means?"
        assert b.say("move the red block toward the green block")[0].text == "Can you show me what toward means?"
        assert a.show(demo_message(synthetic.around(wobble=0.25)))[-1].text == paper_group()
        assert b.say("cancel")[-1].text == "OK, never mind."
        assert a.say("no")[-1].text.startswith("Which part is wrong? 1: the green block is always stationary;")
        assert node.sessions[a.sid].state.value == "verifying" and node.sessions[b.sid].state.value == "idle"


def test_node_fuzz_errors_and_keeps_serving(agent_node):
    node, session = agent_node
    rng = random.Random(4)
    with Client(session, KEYS, timeout_s=20).conversation() as client, \
            Inbox(session, KEYS.error("agent", client.sid)) as errors:
        sid = client.sid
        junk = [b"", b"{", b"null", b"[1,2]", b'{"type": "dialogue.input"}', b"\xff\xfe\x00",
                encode(DialogueInput(text="hi"))[:-3],
                json.dumps({"type": "dialogue.input", "schema": 1, "id": "x", "ts_ms": 1, "session_id": sid,
                            "turn": None, "reply_to": None, "source": None, "data": {"text": 5}}).encode(),
                json.dumps({"type": "dialogue.input", "schema": 1, "id": "x", "ts_ms": 1, "session_id": sid,
                            "turn": None, "reply_to": None, "source": None, "data": {"text": "a", "evil": 1}}).encode(),
                json.dumps({"type": "dialogue.input", "schema": 99, "id": "x", "ts_ms": 1, "session_id": sid,
                            "turn": None, "reply_to": None, "source": None, "data": {"text": "a"}}).encode(),
                encode(DialogueTurn(text="x", act="inform")),
                b"x" * (2 << 20)]
        junk += [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))) for _ in range(20)]
        block = zenoh.CongestionControl.BLOCK  # the default drops under a burst: every message must arrive
        for payload in junk:
            session.put(KEYS.dialogue_input(sid), payload, congestion_control=block)
        session.put(KEYS.demo(sid), b"{not json", congestion_control=block)
        session.put(KEYS.demo(sid), json.dumps({"t": [0, 1], "pos": "nope", "objects": ["red"]}), congestion_control=block)
        publish(session, KEYS.demo(sid), demo_message(synthetic.around(n_frames=2)))  # readable, too short: bad_demo
        publish(session, KEYS.dialogue_input("nosuchsession"), DialogueInput(text="hello"))
        want = {"bad_json", "bad_envelope", "bad_payload", "bad_schema", "wrong_type", "too_large", "bad_demo"}
        codes = set()
        while not want <= codes:
            item = errors.get(10)
            assert item is not None, f"error codes seen: {sorted(codes)}"
            codes.add(item.message(Error).data.code)
        for payload in [b"{", b"\x00" * 10, b"[]", json.dumps({"type": "dialogue.start"}).encode(),
                        encode(DialogueStartRequest(session_id="BAD ID!"))]:
            with pytest.raises(RemoteError) as err:
                request(session, KEYS.dialogue_start(), payload=payload, timeout_s=10)
            assert err.value.code in ("bad_json", "bad_envelope", "bad_payload")
        # still answering, and the session is unharmed (the bad demos got 'not waiting' turns first)
        publish(session, KEYS.dialogue_input(sid), DialogueInput(text="Can you move the red block around the green block?"))
        ask = next(e.data for e in client.events(20) if e.kind == "turn" and e.data.act.value == "ask_demo")
        assert ask.text == "Can you show me what around means?"


def run_client(port, script_lines, tmp_path):
    script = tmp_path / "script.txt"
    script.write_text("\n".join(script_lines) + "\n")
    out = subprocess.run([SHOWME, "chat", "--remote", "--connect",
                          f"tcp/127.0.0.1:{port}", "--script", str(script)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr[-2000:]
    return [line[len("agent: "):] for line in out.stdout.splitlines() if line.startswith("agent: ")]


@pytest.mark.slow
def test_node_external_client_holds_paper_dialogue_with_service(service_factory, tmp_path):
    port = free_port()
    proc = service_factory(port, tmp_path / "c.db", "--no-sim")
    ready = json.loads(proc.stdout.readline())
    assert ready["ready"] == "agent/svc"
    demo = tmp_path / "around.json"
    demo.write_text(json.dumps(synthetic.around(clockwise=True, wobble=0.25).to_json()))
    said = run_client(port, ["Can you move the red block around the green block?", f"/demo {demo}",
                             "no", "the third", "that's enough questions"], tmp_path)
    assert said[0] == "Can you show me what around means?"
    assert said[1] == paper_group() and said[2].startswith("Which part is wrong?")
    assert said[3] == "I see: the red block does not have to be about the same distance from the green block all the time."
    assert "OK. Let me slide the red block around the green block." in said
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=30) == 0


@pytest.mark.slow
def test_node_kill_mid_lesson_keeps_confirmed_concepts(service_factory, tmp_path):
    port = free_port()
    db = tmp_path / "c.db"
    proc = service_factory(port, db, "--no-sim", "--no-perform")
    json.loads(proc.stdout.readline())
    with zenoh.open(loopback_config(connect=[f"tcp/127.0.0.1:{port}"])) as session:
        with Client(session, KEYS, timeout_s=20).conversation() as client:
            paper_dialogue(client)
            client.say("yes")  # the paper's four at once
            assert client.say("that's enough questions")[-1].expects.value == "utterance"
            client.say("move the red block around the green block clockwise")
            assert client.show(demo_message(synthetic.around(wobble=0.25)))[-1].act.value == "ask_confirm"  # mid-lesson
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
            client.close()  # the service is gone: no dialogue/end
    port2 = free_port()
    proc2 = service_factory(port2, db, "--no-sim", "--no-perform")
    json.loads(proc2.stdout.readline())
    with zenoh.open(loopback_config(connect=[f"tcp/127.0.0.1:{port2}"])) as session:
        wait_until(lambda: list(session.info.peers_zid()), 10, "the restarted service")
        (env,) = request(session, KEYS.concepts(), timeout_s=10)
        assert [c.name for c in env.data.concepts] == ["around"]
        (doc,) = request(session, KEYS.concept("around"), timeout_s=10)
        assert len(doc.data.concept["confirmed"]) == 4  # the four confirmed at once before "enough"
