"""Three processes joined through a zenoh router on loopback hold the paper's lesson:
a router-mode session (its own process), `showme run` connecting to it, and this test's
client session connecting to it too (no direct link between the agent and the client)."""

import json
import subprocess
import sys
from pathlib import Path

import zenoh

from agent.bus.config import free_port, loopback_config
from agent.bus.keys import Keys
from agent.client import Client
from sim.capture import demo_message
from agent.core import synthetic
from paper import paper_group

SHOWME = str(Path(sys.executable).with_name("showme"))
ROUTER = """
import sys, zenoh
from agent.bus.config import loopback_config
with zenoh.open(loopback_config(listen=[sys.argv[1]], mode="router")):
    print("ready", flush=True)
    sys.stdin.read()  # until the test closes our stdin
"""


def _start(cmd, log):
    return subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=open(log, "w"), text=True)


def test_router_three_processes_hold_paper_lesson(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    procs = []
    try:
        router = _start([sys.executable, "-c", ROUTER, endpoint], tmp_path / "router.log")
        procs.append(router)
        assert router.stdout.readline().strip() == "ready", (tmp_path / "router.log").read_text()[-2000:]
        agent = _start([SHOWME, "run", "--mode", "peer", "--connect", endpoint, "--store", str(tmp_path / "c.db"),
                        "--instance", "routed", "--no-sim", "--no-perform"], tmp_path / "agent.log")
        procs.append(agent)
        line = agent.stdout.readline()
        assert line, (tmp_path / "agent.log").read_text()[-2000:]
        assert json.loads(line)["ready"] == "agent/routed"
        with zenoh.open(loopback_config(connect=[endpoint], mode="client")) as session, \
                Client(session, Keys(), timeout_s=20).conversation() as client:
            # the client's only link is the router
            assert not list(session.info.peers_zid()) and len(list(session.info.routers_zid())) == 1
            (ask,) = client.say("Can you move the red block around the green block?")
            assert ask.text == "Can you show me what around means?"
            asked = client.show(demo_message(synthetic.around(clockwise=True, wobble=0.25)))[-1]
            assert asked.text == paper_group() and asked.act.value == "ask_confirm"
            assert client.say("yes")[-1].act.value == "ask_confirm"
            end = client.say("that's enough questions")
            assert end[-1].expects.value == "utterance"
            assert any("around" in t.text for t in end)
        agent.terminate()
        assert agent.wait(timeout=30) == 0
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
            proc.wait(timeout=10)
