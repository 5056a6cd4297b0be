"""Scale-out on zenoh: a router (`showme router`) and three `showme run` agents behind it, each with its
own store, and a client behind the router too. New sessions spread over the agents (exactly one answers
each), a concept learned through one agent is performed through another, and when an agent is killed
(SIGKILL) mid-lesson its session continues on another agent with the same pending question."""

import json
import signal
import subprocess
import sys
from pathlib import Path

import zenoh

from agent.bus.config import free_port, loopback_config
from agent.bus.keys import Keys
from agent.bus.messages import DialogueStartRequest
from agent.bus.node import alive_peers, request, wait_until
from turns_client import DialogueClient
from agent.core import synthetic

SHOWME = str(Path(sys.executable).with_name("showme"))
KEYS = Keys()


def _owner(session, sid):
    (env,) = request(session, KEYS.dialogue_start(), DialogueStartRequest(session_id=sid), timeout_s=20)
    assert env.data.resumed and env.data.session_id == sid
    return env.data.agent


def test_three_agents_behind_a_router(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = {}
    try:
        router = subprocess.Popen([SHOWME, "router", "--listen", endpoint], stdout=subprocess.PIPE,
                                  stderr=open(tmp_path / "router.log", "w"), text=True)
        procs["router"] = router
        assert json.loads(router.stdout.readline())["ready"] == "router", (tmp_path / "router.log").read_text()
        for name in ("a0", "a1", "a2"):
            procs[name] = subprocess.Popen(
                [SHOWME, "run", "--mode", "client", "--connect", endpoint, "--store", str(tmp_path / f"{name}.db"),
                 "--instance", name, "--no-sim"], stdout=subprocess.PIPE,
                stderr=open(tmp_path / f"{name}.log", "w"), text=True)
        for name in ("a0", "a1", "a2"):
            line = procs[name].stdout.readline()
            assert line and json.loads(line)["ready"] == f"agent/{name}", (tmp_path / f"{name}.log").read_text()[-3000:]
        with zenoh.open(loopback_config(connect=[endpoint], mode="client")) as s:
            wait_until(lambda: {i for r, i in alive_peers(s, KEYS) if r == "agent"} == {"a0", "a1", "a2"}, 30,
                       "three agents")
            clients = {}
            for _ in range(30):  # new sessions spread: until each agent holds one
                c = DialogueClient(s, KEYS, timeout_s=60).__enter__()
                owner = _owner(s, c.sid)
                if owner in clients:
                    c.__exit__(None, None, None)
                    continue
                clients[owner] = c
                if len(clients) == 3:
                    break
            assert set(clients) == {"agent/a0", "agent/a1", "agent/a2"}
            # learned through a0 ...
            t = clients["agent/a0"]
            t.say("Can you move the red block around the green block?")
            done = t.confirm_all(t.show(synthetic.around(clockwise=True, wobble=0.25)))
            # performed (whether the planner matched every confirmed part is bench/perform.py's business)
            assert done[-1].act.value == "perform_done", done[-1].text
            # ... performed through a1
            turns = clients["agent/a1"].say("Can you move the red block around the green block?")
            assert [x.act.value for x in turns] == ["perform_start", "perform_done"], [x.text for x in turns]
            # a lesson on a2, which is killed with a question pending
            k = clients["agent/a2"]
            k.say("Can you move the red block toward the green block?")
            k.show(synthetic.around(clockwise=True, wobble=0.25))
            pending = k.say("yes")[-1]
            assert pending.act.value == "ask_confirm"
            procs["a2"].send_signal(signal.SIGKILL)
            procs["a2"].wait(timeout=30)
            resumed = k.collect()[-1]  # the agent that takes over says where we were
            assert resumed.text == pending.text and resumed.question == pending.question
            new_owner = _owner(s, k.sid)
            assert new_owner in ("agent/a0", "agent/a1")
            nxt = k.say("yes")  # the lesson goes on there, to its end and the performance
            assert nxt[0].text != pending.text, nxt[0].text
            nxt = k.confirm_all(nxt)
            assert nxt[-1].act.value == "perform_done", [t.text for t in nxt]
            for c in clients.values():
                c.__exit__(None, None, None)
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.terminate()
        for proc in procs.values():
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
