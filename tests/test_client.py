"""The client library (agent/client.py): a client process against `showme run`, both flavours, the errors."""

import asyncio
import json
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from agent.bus.config import free_port, loopback_config
from agent.bus.keys import Keys
from agent.bus.messages import DemoMessage, to_json
from agent.client import AgentError, AsyncClient, Client, NoAgentError, Reply, client_config
from agent.core import synthetic
from paper import paper_group, paper_parts
from sim.capture import demo_message

HERE = Path(__file__).resolve().parent
KEYS = Keys()



def test_client_imports_only_zenoh_and_the_wire_contract():
    code = ("import sys, agent.client; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('agent', 'sim', 'nlu', 'nlg', 'numpy', 'spacy', 'pybullet', 'vosk')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(["agent", "agent.bus", "agent.bus.config", "agent.bus.keys", "agent.bus.messages",
                                      "agent.client",
                                      "agent.dialogue"])


@pytest.mark.slow
def test_client_process_holds_the_paper_dialogue_with_showme_run(service_factory, tmp_path):
    port = free_port()
    proc = service_factory(port, tmp_path / "c.db")
    ready = json.loads(proc.stdout.readline())
    assert f"tcp/127.0.0.1:{port}" in ready["endpoints"]
    demo = tmp_path / "around.json"
    demo.write_text(json.dumps(to_json(demo_message(synthetic.around(clockwise=True, wobble=0.25)))))
    done = subprocess.run([sys.executable, str(HERE / "client_paper.py"), f"tcp/127.0.0.1:{port}", str(demo)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout)
    assert out["heavy_modules"] == []  # the client process loaded none of the agent
    assert out["ask"] == "Can you show me what around means?"
    assert [q["text"] for q in out["questions"]] == [paper_group()]
    first = out["questions"][0]["question"]
    assert (first["template"], first["feature"], first["binding"]["landmark"]) == ("always", "mos", "green")
    assert first["kind"] == "group" and first["parts"] == paper_parts() and len(first["patterns"]) == 4
    assert [t["act"] for t in out["turns"]][-3:] == ["inform", "perform_start", "perform_done"]
    assert out["turns"][-1]["expects"] == "utterance"
    perf = out["performance"]
    assert perf["concept"] == "around" and perf["binding"] == {"theme": "red", "landmark": "green"}
    assert perf["ok"] is True and perf["n_steps"] > 0 and perf["n_frames"] > 30
    assert {"red", "green"} <= set(perf["objects"])
    seen = out["understood"]
    assert seen["concept"] == "around" and seen["binding"] == {"theme": "red", "landmark": "green"}
    assert 2 <= seen["n_key"] < seen["n_frames"]
    assert out["states"][:4] == ["idle", "await_demo", "recording", "verifying"] and out["states"][-1] == "idle"
    assert out["concepts"] == ["around"] and out["agent"] == "agent/svc"
    status = subprocess.run([str(Path(sys.executable).with_name("showme")), "status", "--connect",
                             f"tcp/127.0.0.1:{port}", "--json"], capture_output=True, text=True, timeout=60)
    assert status.returncode == 0, status.stderr
    alive = {(r["role"], r["instance"]): r for r in map(json.loads, status.stdout.splitlines())}
    assert alive[("agent", "svc")]["version"] and "dialogue_start" in alive[("agent", "svc")]["capabilities"]
    assert alive[("sim", "svc")]["what"] == "simulator"


def test_client_showme_run_listens_on_7447_by_default_and_says_when_it_is_taken(tmp_path):
    import argparse
    import socket

    from agent.bus.config import config_from_args, endpoints
    from agent.commands import run

    parser = argparse.ArgumentParser()
    run.add_arguments(parser)
    assert endpoints(config_from_args(parser.parse_args([]))) == ["tcp/127.0.0.1:7447"]
    assert endpoints(config_from_args(parser.parse_args(["--connect", "tcp/127.0.0.1:1"]))) == []
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        done = subprocess.run([str(Path(sys.executable).with_name("showme")), "run", "--listen", f"tcp/127.0.0.1:{port}",
                               "--store", str(tmp_path / "c.db"), "--no-sim", "--no-perform"],
                              capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines()[-1] == (
        f"showme run: cannot listen on tcp/127.0.0.1:{port}: the port is taken (another `showme run`?); "
        "give another with --listen tcp/127.0.0.1:PORT, or --connect to join the bus there")


def test_client_async_flavour_and_errors(agent_node):
    node, session = agent_node

    async def lesson():
        async with await AsyncClient.of(session, KEYS, timeout_s=20).conversation() as chat:
            ask = await chat.say("Can you move the red block around the green block?")
            assert isinstance(ask, Reply) and ask.text == "Can you show me what around means?"
            assert ask.expects.value == "demonstration"
            first = await chat.show(to_json(demo_message(synthetic.around(wobble=0.25))))
            assert first[-1].text == paper_group() and first.question.feature == "mos"
            assert chat.understood is not None and chat.understood.concept == "around"
            # bytes that are no message: the code on error/agent/<sid>, plain words in the turn
            session.put(KEYS.dialogue_input(chat.sid), b"{not json")
            bad = await chat.reply()
            assert [e.code for e in bad.errors] == ["bad_json"] and bad.expects.value == "yes_no"
            assert bad.text == "Sorry, I could not read that message." and "json" not in bad.text.lower()
            return chat.sid, (await chat.say("no"))[-1].text

    sid, second = asyncio.run(lesson())
    assert second.startswith("Which part is wrong? 1: the green block is always stationary")
    assert sid not in node.sessions  # the async with ended it


def test_client_demo_in_millimetres_is_a_clear_error_and_the_lesson_goes_on(agent_node):
    """A client's tracker that gives millimetres where the docs say metres: the agent says what
    looks wrong and asks again (instead of a lesson about blocks thousands of block sizes apart),
    and the same demonstration in metres is then taught."""
    import dataclasses

    _, session = agent_node
    demo = demo_message(synthetic.around(clockwise=True, wobble=0.25))
    in_mm = DemoMessage(frames=tuple(dataclasses.replace(f, objects=tuple(
        dataclasses.replace(o, position=tuple(1000 * v for v in o.position)) for o in f.objects)) for f in demo.frames),
        binding=demo.binding)
    with Client(session, KEYS, timeout_s=20).conversation() as chat:
        chat.say("Can you move the red block around the green block?")
        reply = chat.show(in_mm)
        assert [e.code for e in reply.errors] == ["bad_demo"]
        assert reply.expects.value == "demonstration" and "millimetres" in reply.text, reply.text
        assert chat.show(demo).text == paper_group()


def test_client_unusable_demo_is_an_error_and_a_turn(agent_node):
    node, session = agent_node
    with Client(session, KEYS, timeout_s=20).conversation() as chat:
        chat.say("Can you move the red block around the green block?")
        still = synthetic.around(wobble=0.25)
        frames = demo_message(still).frames[:2]  # too short
        reply = chat.show(DemoMessage(frames=frames, binding={"theme": "red", "landmark": "green"}))
        assert [e.code for e in reply.errors] == ["bad_demo"]
        assert reply.expects.value == "demonstration" and "bad_demo" not in reply.text
        with pytest.raises(TypeError, match="sim.capture.demo_message"):
            chat.show(still)  # a Demonstration needs converting first
        session.put(KEYS.demo(chat.sid), b"{not json")
        reply = chat.reply()
        assert [e.code for e in reply.errors] == ["bad_json"]  # its own code, not bad_demo
        assert reply.expects.value == "demonstration" and "json" not in reply.text.lower()
    with Client(session, KEYS, timeout_s=20).conversation() as other:
        node.sessions.pop(other.sid)  # the agent lost the session: gone from memory and ended in its store
        node.store.put_session(other.sid, node.node.source, 1 << 30, None)
        with pytest.raises(AgentError) as err:
            other.say("hello")
        assert err.value.code == "unknown_session" and err.value.key == KEYS.error("agent", other.sid)


def test_client_says_when_there_is_no_agent(zenoh_endpoint):
    with pytest.raises(NoAgentError, match="cannot reach"):
        Client.connect(zenoh_endpoint)
    with zenoh.open(loopback_config(listen=[zenoh_endpoint])), Client.connect(zenoh_endpoint, timeout_s=0.5) as client:
        assert client.peers() == []
        with pytest.raises(NoAgentError, match="no agent alive under showme/v1"):
            client.conversation()


def test_client_config_keeps_scouting_off():
    conf = client_config(["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"])
    assert json.loads(conf.get_json("connect/endpoints")) == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]
    assert json.loads(conf.get_json("scouting/multicast/enabled")) is False
    assert json.loads(conf.get_json("listen/endpoints")) == []


def test_client_readme_example_runs(tmp_path):
    readme = (HERE.parent / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Embedding it in a program", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert len(code.strip().splitlines()) <= 11  # ten lines and a blank one
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    lines = done.stdout.splitlines()
    assert lines[0] == "Can you show me what around means?"
    assert lines[1].startswith("So around means: the green block is always stationary") and lines[1].endswith("-> yes")
    assert lines[-1].startswith("Done: I slid the red block around the green block.") and lines[-1].endswith(" frames")
    assert int(lines[-1].split()[-2]) > 30
    assert (tmp_path / "concepts.db").exists()


def test_client_docs_name_every_error_code_a_peer_sends():
    import re

    root = HERE.parent
    said = set()
    for path in [*root.glob("agent/**/*.py"), *root.glob("sim/**/*.py"), *root.glob("nlu/**/*.py")]:
        text = path.read_text(encoding="utf-8")
        said |= set(re.findall(r'MessageError\(\s*"([a-z_]+)"', text))
        said |= set(re.findall(r'(?:publish_error|_refuse|_reply_err)\(\s*[a-z_.]+,\s*"([a-z_]+)"', text))
        said |= set(re.findall(r'(?:\berror_body\(|\bError\(code=)\s*"([a-z_]+)"', text))
    docs = (root / "docs" / "api.md").read_text(encoding="utf-8")
    table = set(re.findall(r"^\| `([a-z_]+)` \| (?:decode|sim|agent|asr|tts|any|caller side|client library|decode, peers)",
                           docs, re.M))
    assert said and said <= table, sorted(said - table)


def test_client_replies_are_to_its_own_inputs_when_another_client_joins_the_session(agent_node, zenoh_endpoint):
    """A second client that resumes a session by its id (its own zenoh session) and talks in it:
    the agent's turns carry the id of the input they answer (`reply_to`), and each client's reply
    is the answer to its own utterance, not the other's (it was the other's when it came first)."""
    import time

    from agent.bus.node import Inbox

    node, session = agent_node
    with Client(session, KEYS, timeout_s=20).conversation() as mine, \
            zenoh.open(loopback_config(connect=[zenoh_endpoint], mode="client")) as elsewhere:
        assert mine.say("Can you move the red block around the green block?").expects.value == "demonstration"
        theirs = Client(elsewhere, KEYS, timeout_s=20).conversation(session_id=mine.sid)
        assert theirs.resumed
        theirs.send("what do you know?")  # sent first: the agent answers it first
        time.sleep(0.5)
        mine.send("help")
        got = mine.reply()
        assert got.text.startswith("You can show me in three ways") and "know any actions" not in got.text, got.text
        assert "know any actions" in theirs.reply().text
        with Inbox(session, KEYS.dialogue_turn(mine.sid)) as turns:
            time.sleep(0.3)
            asked = mine.send("what blocks are there?")
            item = turns.get(20)
            assert item is not None and item.message().reply_to == asked
            assert mine.reply().text.startswith("I see three blocks")
        theirs.close()  # stops listening; the session goes on


def test_another_client_process_demonstrating_in_the_session_is_not_this_clients_reply(agent_node, zenoh_endpoint,
                                                                                         tmp_path):
    """Two client processes in one session over zenoh on tcp/127.0.0.1 (the second resumed it by
    its id): the other shows the demonstration, and the agent's question about it is its reply,
    not the next reply of this client, whose "help" is answered as help. Demonstrations come on
    demo/<sid>, outside the session's subscription: the turns answering another client's were
    taken as this client's (the question came back as the answer to "help")."""
    demo = tmp_path / "around.json"
    demo.write_text(json.dumps(to_json(demo_message(synthetic.around(clockwise=True, wobble=0.25)))))
    with zenoh.open(loopback_config(connect=[zenoh_endpoint], mode="client")) as own, \
            Client(own, KEYS, timeout_s=30).conversation() as mine:
        assert mine.say("Can you move the red block around the green block?").expects.value == "demonstration"
        other = subprocess.Popen([sys.executable, str(HERE / "joiner.py"), zenoh_endpoint, mine.sid, str(demo)],
                                 stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            line = other.stdout.readline()
            assert line, other.stderr.read()[-3000:]
            theirs = json.loads(line)
            assert theirs["resumed"] and theirs["expects"] == "yes_no" and theirs["reply"].startswith("So around means")
            got = mine.say("help")  # the question's turns reached this client first, then the answer to help
            assert not got.text.startswith("So around means"), got.text
            assert "yes" in got.text.lower() and got.expects.value == "yes_no", got.text  # how to answer the question
            assert mine.say("yes").expects.value in ("yes_no", "utterance")
        finally:
            other.stdin.close()
            assert other.wait(timeout=30) == 0, other.stderr.read()[-3000:]


def test_a_client_sees_where_a_typed_demonstration_begins(agent_node):
    """"it starts to the north of the blue block" over the bus: dialogue/setup/<sid> (demo.setup)
    comes before the turn that says so, with every block where the demonstration will begin, and
    again, emptied of placings, when 'undo' takes it back; the demonstration then starts there."""
    node, session = agent_node
    client = Client(session, KEYS, timeout_s=20)
    with client.conversation() as chat:
        chat.say("move the red block around the blue block")
        said = chat.say("it starts to the north of the blue block")
        assert said.text.startswith("OK, I put the red block to the north of the blue block, 2 blocks from it.")
        setup = chat.setup
        assert setup is not None and setup.concept == "around" and setup.placed == ("red",)
        assert setup.table == (1.2, 0.9)
        at = {o.id: o.position for o in setup.frame.objects}
        assert set(at) == {"red", "green", "blue"}
        assert (at["red"][0], at["red"][1]) == (pytest.approx(at["blue"][0]), pytest.approx(at["blue"][1] + 0.1))
        chat.say("undo")
        assert chat.setup is not setup and chat.setup.placed == ()
        assert chat.setup.frame.objects[0].position[:2] == (0.0, -0.1)  # back where it stood
        chat.say("first put the red block to the west of the blue block")
        for line in ("now to its north", "now to its east", "done"):
            reply = chat.say(line)
        assert reply.expects.value == "yes_no"
        red = next(o for o in chat.understood.frames[0].objects if o.id == "red")
        assert red.position[:2] == (pytest.approx(0.2, abs=0.01), pytest.approx(0.2, abs=0.01))
