"""The dialogue service shared by many clients (issue 11), over real zenoh on loopback: limits with
a code for programs and plain words for people, sessions in parallel while one performs, two
agents on one bus owning each session once and sharing what they learn, one writer per store."""

import contextlib
import json
import os
import signal
import threading
import time

import pytest
import zenoh

from agent.bus.config import free_port, loopback_config
from agent.bus.keys import ANY, Keys
from agent.bus.messages import DialogueInput, DialogueStartRequest, DialogueTurn, Error, SimProgress, encode
from agent.bus.node import Inbox, RemoteError, publish, request, wait_until
from sim.capture import demo_message
from turns_client import DialogueClient
from agent.core import synthetic
from agent.node import MAX_DEMO_FRAMES, MAX_UTTERANCE_CHARS, AgentNode
from agent.store import ConceptStore, StoreError

KEYS = Keys()
CODES = ("bad_json", "bad_payload", "too_large", "too_long", "too_many_frames", "session_mismatch", "bad_envelope")


def _error(errors, timeout_s=10):
    item = errors.get(timeout_s)
    assert item is not None, "no error on error/agent/<sid>"
    return item.message(Error).data


def _plain(text):
    import re

    assert not any(code in text for code in CODES), text
    assert not re.search(r"[a-z]+_[a-z]+", text), text  # no identifiers


def test_limits_give_a_code_to_programs_and_plain_words_to_people(agent_node):
    node, session = agent_node
    with DialogueClient(session, KEYS, timeout_s=20) as client, \
            Inbox(session, KEYS.error("agent", ANY)) as errors:
        (turn,) = client.say("move the red block " + "very " * (MAX_UTTERANCE_CHARS // 5))
        err = _error(errors)
        assert err.code == "too_long" and err.context["limit"] == MAX_UTTERANCE_CHARS
        assert turn.act.value == "error" and "too long" in turn.text and turn.expects.value == "utterance"
        _plain(turn.text)

        # a documented range: confidence is in [0, 1]
        doc = json.loads(encode(DialogueInput(text="hello", confidence=0.5), session_id=client.sid))
        doc["data"]["confidence"] = 5
        session.put(KEYS.dialogue_input(client.sid), json.dumps(doc), congestion_control=zenoh.CongestionControl.BLOCK)
        err = _error(errors)
        assert err.code == "bad_payload" and "confidence" in err.message
        (turn,) = client.collect()  # a session's input that cannot be read: plain words too (docs/api.md)
        assert turn.act.value == "error" and turn.expects.value == "utterance"
        _plain(turn.text)

        # the envelope's session must be the key's
        publish(session, KEYS.dialogue_input(client.sid), DialogueInput(text="what do you know?"), session_id="other")
        err = _error(errors)
        assert err.code == "session_mismatch" and node.sessions[client.sid].turn == 0  # nothing was handled

        assert client.say("Can you move the red block around the green block?")[0].act.value == "ask_demo"
        # bytes that are no message: the code on the error key, and plain words for the person
        session.put(KEYS.demo(client.sid), b"\xff\xfe not json", congestion_control=zenoh.CongestionControl.BLOCK)
        assert _error(errors).code == "bad_json"
        (turn,) = client.collect()
        assert turn.expects.value == "demonstration" and "json" not in turn.text.lower()
        _plain(turn.text)
        # a readable demonstration that cannot be used: bad_demo, and the reason in plain words
        (turn,) = client.show(synthetic.around(n_frames=2))
        assert _error(errors).code == "bad_demo" and turn.act.value == "ask_demo"
        assert turn.text.startswith("I cannot use that demonstration:")
        _plain(turn.text)
        # too many frames
        (turn,) = client.show(synthetic.around(n_frames=MAX_DEMO_FRAMES + 1))
        err = _error(errors)
        assert err.code == "too_many_frames" and str(MAX_DEMO_FRAMES) in err.message
        assert "too long for me" in turn.text and turn.expects.value == "demonstration"
        _plain(turn.text)
        # and the lesson goes on
        asked = client.show(synthetic.around(wobble=0.25))[-1]
        assert asked.act.value == "ask_confirm" and "green block is always stationary" in asked.text, asked.text


def test_sessions_per_client_and_in_all_are_limited(zenoh_pair, parser, store, chat_scene):
    server, session = zenoh_pair
    with AgentNode(server, KEYS, store=store, parse=parser.parse, scene_factory=lambda: chat_scene, instance="lim",
                   max_sessions=3, max_sessions_per_client=2):
        wait_until(lambda: request(session, KEYS.info("agent", "lim"), timeout_s=5), 10, "the agent")
        ask = DialogueStartRequest()
        for _ in range(2):
            request(session, KEYS.dialogue_start_as("alice"), ask, timeout_s=10)
        with pytest.raises(RemoteError) as err:
            request(session, KEYS.dialogue_start_as("alice"), ask, timeout_s=10)
        assert err.value.code == "too_many_sessions" and err.value.context == {"limit": 2, "client": "alice",
                                                                               "key": err.value.context["key"]}
        (env,) = request(session, KEYS.dialogue_start_as("bob"), ask, timeout_s=10)
        assert env.data.session_id.startswith("bob-") and env.data.agent == "agent/lim"
        with pytest.raises(RemoteError) as err:
            request(session, KEYS.dialogue_start_as("carol"), ask, timeout_s=10)
        assert err.value.code == "too_many_sessions" and err.value.context["limit"] == 3
        # an owner cannot name another owner's session
        with pytest.raises(RemoteError) as err:
            request(session, KEYS.dialogue_start_as("bob"), DialogueStartRequest(session_id="alice-x"), timeout_s=10)
        assert err.value.code == "not_owner"


def test_one_performs_while_the_others_chat(tmp_path):
    """Twenty sessions on the whole service (sim peer, performer, store): while one session
    performs, every other session's text turns are answered; the announcement comes before the
    performance, progress while it runs (timings are bench/service.py's business). As in `showme
    run`, the performance is planned in a child process and executed by the sim peer in another;
    a performing child that dies is replaced at the next performance."""
    from agent.app import open_agent

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_agent(loopback_config(listen=[endpoint]), KEYS, store_path=tmp_path / "c.db",
                    perform_process=True, sim_process=True) as app, \
            zenoh.open(loopback_config(connect=[endpoint])) as session:
        assert app.can_perform and app.performer.pid not in (None, os.getpid())
        assert app.sim.pid not in (None, os.getpid(), app.performer.pid)
        with DialogueClient(session, KEYS, timeout_s=120) as teacher, \
                Inbox(session, KEYS.dialogue_progress(ANY)) as progress:
            teacher.say("Can you move the red block around the green block?")
            turns = teacher.confirm_all(teacher.show(synthetic.around(clockwise=True, wobble=0.25)))
            assert [t.act.value for t in turns[-2:]] == ["perform_start", "perform_done"], [t.text for t in turns]
            chatters = [DialogueClient(session, KEYS, timeout_s=60).__enter__() for _ in range(19)]
            try:
                times: dict[str, list[tuple[float, float]]] = {c.sid: [] for c in chatters}
                performing = threading.Event()
                done = threading.Event()
                errors = []

                def chat(client):
                    try:
                        performing.wait(60)
                        while not done.is_set():
                            t0 = time.monotonic()
                            (turn,) = client.say("what do you know?")
                            times[client.sid].append((t0, time.monotonic()))
                            assert "around" in turn.text, turn.text
                    except BaseException as err:  # reported below
                        errors.append(repr(err))

                threads = [threading.Thread(target=chat, args=(c,), daemon=True) for c in chatters]
                for t in threads:
                    t.start()
                planned_nothing = []
                for _attempt in range(3):  # under load the planner may find no way in time: nothing moves then
                    progress.drain()
                    publish(session, KEYS.dialogue_input(teacher.sid), DialogueInput(text="do it again"),
                            session_id=teacher.sid)
                    start = teacher.turns.wait_for(teacher._mine, 60, "perform_start")
                    t_start = start.t_mono
                    performing.set()
                    assert start.message(DialogueTurn).data.act.value == "perform_start"
                    end = teacher.turns.wait_for(teacher._mine, 120, "perform_done")
                    t_end = end.t_mono
                    assert end.message(DialogueTurn).data.act.value == "perform_done"
                    if app.performer.last is not None and app.performer.last.execution is not None:
                        break
                    planned_nothing.append(end.message(DialogueTurn).data.text)
                else:
                    pytest.fail(f"three performances moved nothing: {planned_nothing}")
                done.set()
                for t in threads:
                    t.join(60)
                assert not errors, errors[:3]
                steps = [p for p in progress.drain() if p.key.endswith(teacher.sid)]
                assert steps, "no progress while performing"
                assert all(t_start <= p.t_mono <= t_end for p in steps)
                assert all(isinstance(p.message(SimProgress).data, SimProgress) for p in steps)
                assert t_end - t_start > 0.5, "the announcement came only with the result"
                during = {sid: [r for s, r in ts if s >= t_start and r <= t_end] for sid, ts in times.items()}
                assert all(during.values()), {s: len(v) for s, v in during.items()}
                assert sum(map(len, during.values())) >= 2 * len(chatters)
                assert app.performer.last.execution is not None and app.performer.n_started == 1  # by the sim peer
                os.kill(app.performer.pid, signal.SIGKILL)
                wait_until(lambda: not app.performer.alive, 10, "the performing child to die")
                turns = teacher.say("do it again")
                assert turns[-1].act.value == "perform_done" and app.performer.n_started == 2
                assert app.performer.last.execution is not None and "stopped" not in turns[-1].text, turns[-1].text
            finally:
                for c in chatters:
                    c.__exit__(None, None, None)


@contextlib.contextmanager
def _two_agents(endpoint, tmp_path, parser, chat_scene):
    """Two agents (own stores) behind a zenoh router, as its clients: with gossip scouting off a router
    does not forward between two peers (it expects peers to meet directly), but it does for clients."""
    router = zenoh.open(loopback_config(listen=[endpoint], mode="router"))
    a_session = zenoh.open(loopback_config(connect=[endpoint], mode="client"))
    b_session = zenoh.open(loopback_config(connect=[endpoint], mode="client"))
    stores = [ConceptStore(tmp_path / f"{n}.db", exclusive=True).__enter__() for n in "ab"]
    agents = [AgentNode(s, KEYS, store=st, parse=parser.parse, scene_factory=lambda: chat_scene, instance=n)
              for s, st, n in zip((a_session, b_session), stores, "ab")]
    for agent in agents:
        agent.__enter__()
    try:
        yield agents
    finally:
        for agent in agents:
            agent.__exit__(None, None, None)
        for store in stores:
            store.close()
        for s in (a_session, b_session, router):  # the router last
            s.close()


def test_two_agents_on_one_bus_own_each_session_once_and_share_concepts(zenoh_endpoint, tmp_path, parser, chat_scene):
    with _two_agents(zenoh_endpoint, tmp_path, parser, chat_scene) as agents:
        with zenoh.open(loopback_config(connect=[zenoh_endpoint], mode="client")) as client:
            wait_until(lambda: sum(1 for a in agents if len(a.membership.live) == 2) == 2, 10, "both agents see both")
            owners = []
            for _ in range(16):
                replies = request(client, KEYS.dialogue_start(), DialogueStartRequest(), timeout_s=10)
                assert len(replies) == 1, [r.data for r in replies]  # exactly one agent answers
                owners.append(replies[0].data.agent)
            assert set(owners) == {"agent/a", "agent/b"}, owners
            # a lesson held by agent b's session; each input answered once
            with Inbox(client, KEYS.dialogue_turn(ANY)) as turns:
                c = DialogueClient(client, KEYS, timeout_s=20).__enter__()
                owner = next(a for a in agents if c.sid in a.sessions)
                other = next(a for a in agents if a is not owner)
                c.say("Can you move the red block around the green block?")
                c.show(synthetic.around(clockwise=True, wobble=0.25))
                pending = c.say("yes")[-1]
                assert pending.expects.value == "yes_no", pending.text  # a second question
                time.sleep(0.5)
                mine = [t for t in turns.drain() if t.key.endswith(c.sid)]
                assert {t.message(DialogueTurn).source for t in mine} == {owner.node.source}
                # the other agent has the session's copy; its owner leaves: the session continues there
                wait_until(lambda: (kept := other.store.session(c.sid)) and kept[1] == 3, 10, "the replica")
                owner.__exit__(None, None, None)  # (exiting it again at the end does nothing)
                wait_until(lambda: len(other.membership.live) == 1, 10, "the owner's token to go")
                resumed = c.collect()  # the new owner says where we were
                assert resumed[-1].text == pending.text and resumed[-1].question == pending.question
                end = c.confirm_all(resumed)
                assert any("around" in t.text for t in end)
                assert "around" in other.store.names()
                c.__exit__(None, None, None)


def test_concepts_learned_through_one_agent_reach_the_other(zenoh_endpoint, tmp_path, parser, chat_scene):
    with _two_agents(zenoh_endpoint, tmp_path, parser, chat_scene) as agents:
        wait_until(lambda: all(len(a.membership.live) == 2 for a in agents), 10, "both agents see both")
        a, b = agents
        concept_session = a.sessions_store
        from agent.core.concepts import Concept

        concept_session.put(Concept(name="around", roles=("theme", "landmark")))
        wait_until(lambda: "around" in b.store.names(), 10, "the concept on agent b")
        b.sessions_store.forget("around")
        wait_until(lambda: "around" not in a.store.names(), 10, "the forgetting on agent a")
        # a third agent that starts later gets what the others know
        with ConceptStore(tmp_path / "c.db", exclusive=True) as st, \
                zenoh.open(loopback_config(connect=[zenoh_endpoint], mode="client")) as s:
            a.sessions_store.put(Concept(name="toward", roles=("theme", "landmark")))
            wait_until(lambda: "toward" in b.store.names(), 10, "toward on agent b")
            with AgentNode(s, KEYS, store=st, parse=parser.parse, scene_factory=lambda: chat_scene, instance="c"):
                assert st.names() == ["toward"] and "around" in st.forgotten()


def test_a_store_has_one_writer(tmp_path):
    path = tmp_path / "c.db"
    with ConceptStore(path, exclusive=True):
        with pytest.raises(StoreError) as err:
            ConceptStore(path, exclusive=True).open()
        assert err.value.code == "locked" and f"pid {__import__('os').getpid()}" in err.value.message
        with ConceptStore(path) as reader:  # a reader (showme learn, tests) does not take the lock
            assert reader.names() == []
    with ConceptStore(path, exclusive=True) as again:  # released on close
        assert again.names() == []


def _gone(pid):
    """Whether process `pid` has ended (a zombie waiting for its reaper counts as ended)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
    except FileNotFoundError:
        return True


def test_the_simulator_runs_in_a_child_process_that_comes_back(tmp_path):
    """`showme run`'s simulator peer (agent.sim_process): a child process, a zenoh client of the
    agent's session that every other client reaches (sim/state, alive/sim/<instance>); killed, it is
    started again and serves the table again; it ends with the agent."""
    from agent.app import open_agent
    from agent.bus.messages import SimState
    from agent.bus.node import alive_peers

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with open_agent(loopback_config(listen=[endpoint]), KEYS, store_path=tmp_path / "c.db", perform=False,
                    instance="kid", sim_process=True) as app, \
            zenoh.open(loopback_config(connect=[endpoint])) as session:
        first = app.sim.pid
        assert first not in (None, os.getpid()) and app.sim.ready["ready"] == "sim/kid"
        wait_until(lambda: ("sim", "kid") in alive_peers(session, KEYS, timeout_s=0.5), 30, "alive/sim/kid")
        (state,) = request(session, KEYS.sim_state(), None, timeout_s=30)
        assert isinstance(state.data, SimState)
        assert {o["id"] for o in state.data.scene["objects"]} == {"red", "green", "blue"}
        os.kill(first, signal.SIGKILL)
        wait_until(lambda: app.sim.n_started == 2 and app.sim.ready is not None, 120, "another simulator process")
        assert app.sim.pid != first and _gone(first)
        (state,) = request(session, KEYS.sim_state(), None, timeout_s=30)
        assert state.data.scene["objects"]
        second = app.sim.pid
    wait_until(lambda: _gone(second), 30, "the simulator process to end with the agent")


def test_the_service_tells_its_children_to_stop_all_at_once(tmp_path):
    """Ctrl-C reaches the whole process group: the children leave when the agent says, not on
    their own (a simulator child that left first was started again by the agent's watcher while
    the agent was shutting down); the agent tells them together (agent.app.stop_children) and each
    leaves without waiting for the other's close; a performance asked after that does not start
    another child and says why in plain words."""
    import sys

    from agent.app import stop_children
    from agent.perform_worker import ProcessPerformer
    from agent.sim_process import SimProcess, child_settings
    from nlg import replies

    conf = loopback_config(listen=[f"tcp/127.0.0.1:{free_port()}"])
    with zenoh.open(conf):
        sim = SimProcess(child_settings(conf, keys_root=KEYS.root, scene=None, instance="stop")).start()
        performer = ProcessPerformer(0).start()
        try:
            pids = (sim.pid, performer.pid)
            if sys.version_info >= (3, 11):  # a terminal's Ctrl-C signals our group, not theirs
                assert all(os.getpgid(pid) not in (os.getpgid(0), None) for pid in pids)
            os.kill(sim.pid, signal.SIGINT)  # the serving simulator ignores it even when it comes
            time.sleep(1.0)
            assert not any(_gone(pid) for pid in pids) and (sim.n_started, performer.n_started) == (1, 1)
            stop_children([performer, sim])
            for pid in pids:  # both leave on being told, before either close() is called
                wait_until(lambda: _gone(pid), 60, f"child {pid} to leave")
            result = performer(None, None, {})
            # what the person reads is worded in nlg.replies, the one place for plain English
            assert not result.ok and result.message == replies.stopped_for_shutdown() and performer.n_started == 1
            assert replies.performed("move the red block", False, result.message) == (
                "I could not move the red block. I stopped before doing it: I am shutting down.")
        finally:
            performer.close()
            sim.close()
    assert sim.n_started == 1 and sim.pid is None


def test_the_simulator_process_ends_when_its_agent_is_killed(tmp_path):
    """kill -9 of the agent's process: its simulator child sees its stdin end and leaves too."""
    import subprocess
    import sys

    script = ("import os, signal, zenoh\n"
              "from agent.bus.config import loopback_config\n"
              "from agent.sim_process import SimProcess, child_settings\n"
              f"conf = loopback_config(listen=['tcp/127.0.0.1:{free_port()}'])\n"
              "session = zenoh.open(conf)\n"
              "sim = SimProcess(child_settings(conf, keys_root='showme', scene=None, instance='orphan')).start()\n"
              "print(sim.pid, flush=True)\n"
              "os.kill(os.getpid(), signal.SIGKILL)\n")
    from pathlib import Path

    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=180,
                          cwd=Path(__file__).resolve().parents[1])
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    child = int(proc.stdout.split()[0])
    wait_until(lambda: _gone(child), 30, "the orphaned simulator process to end")


def test_a_child_is_waited_for_until_one_deadline_and_killed_past_it():
    """agent.children.StopDeadline, the stopping both children of the service share (the
    performer's and the simulator's begin_close / close): the first deadline given holds, a
    child that leaves in time is not killed, one that does not is killed at the deadline."""
    import subprocess
    import sys

    from agent.children import StopDeadline

    stop = StopDeadline(30.0)
    assert not stop.stopping and stop.left_s() == 30.0
    assert stop.begin(time.monotonic() + 1.0) and stop.stopping
    assert not stop.begin(time.monotonic() + 60.0)  # told again (close after stop_children): the first deadline holds
    assert stop.left_s() <= 1.0
    stubborn = subprocess.Popen([sys.executable, "-c", "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(60)"])
    started = time.monotonic()
    stop.wait_or_kill(stubborn, "a test child")
    assert stubborn.returncode == -signal.SIGKILL and time.monotonic() - started < 10
    stop.clear()
    assert not stop.stopping and stop.begin()  # serving again, then a default deadline
    polite = subprocess.Popen([sys.executable, "-c", "pass"])
    stop.wait_or_kill(polite, "a test child")
    assert polite.returncode == 0


def test_the_simulator_child_runs_at_the_agents_priority_unless_told():
    """agent.sim_process.NICE is 0 (bench/sim_nice.py: a niced simulator slowed performing under
    load and did not speed up text turns); `showme run --sim-nice N` lowers it by N."""
    from agent.sim_process import NICE, SimProcess, child_settings

    assert NICE == 0
    own = os.getpriority(os.PRIO_PROCESS, 0)
    conf = loopback_config(listen=[f"tcp/127.0.0.1:{free_port()}"])
    with zenoh.open(conf):
        for nice in (None, 3):
            extra = {} if nice is None else {"nice": nice}
            with SimProcess(child_settings(conf, keys_root=KEYS.root, scene=None, instance=f"nice{nice or 0}", **extra)) as sim:
                assert os.getpriority(os.PRIO_PROCESS, sim.pid) == min(own + (nice or 0), 19)
