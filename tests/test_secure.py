"""The secure profile (agent/bus/secure.py): `showme run --secure DIR` in one process, and strangers,
each a real zenoh client in a process of its own. Without a login a client is refused; with another
user's login it can neither read nor write a session it did not open, nor forget a concept, nor reset
the simulator, nor speak for the agent: a witness process logged in as the agent sees that zenoh
(the ACL on the listening end) never let those messages through, while the stranger's own session works."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
import zenoh

from agent.bus.config import free_port
from agent.bus.keys import Keys
from agent.bus.messages import DialogueInput, DialogueStartRequest, DialogueTurn
from agent.bus.node import Inbox, publish, request, wait_until
from agent.bus.secure import acl, config, make_profile
from agent.core.concepts import Concept
from agent.store import ConceptStore

SHOWME = str(Path(sys.executable).with_name("showme"))
ZCLIENT = str(Path(__file__).with_name("zclient.py"))
K = Keys()


def _zclient(profile, *args, timeout=90):
    out = subprocess.run([sys.executable, ZCLIENT, str(profile), *args], capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.splitlines()[-1])


@pytest.fixture(scope="module")
def secure_agent(tmp_path_factory):
    """(profile dir, store path): a profile with alice (teacher) and bob (user), a store that knows
    'around' and 'past', and `showme run --secure` serving it (the agent is the router)."""
    d = tmp_path_factory.mktemp("secure")
    profile = d / "profile"
    make_profile(profile, {"alice": "teacher", "bob": "user"}, endpoint=f"tls/127.0.0.1:{free_port()}")
    store = d / "c.db"
    with ConceptStore(store) as s:
        s.put(Concept(name="around", roles=("theme", "landmark")))
        s.put(Concept(name="past", roles=("theme", "landmark")))
    log = open(d / "agent.log", "w")
    proc = subprocess.Popen([SHOWME, "run", "--secure", str(profile), "--store", str(store), "--instance", "sec",
                             "--no-perform"], stdout=subprocess.PIPE, stderr=log, text=True)
    line = proc.stdout.readline()
    assert line, (d / "agent.log").read_text()[-3000:]
    assert json.loads(line)["ready"] == "agent/sec"
    yield profile, store
    proc.terminate()
    proc.wait(timeout=30)
    log.close()


def test_acl_is_default_deny_and_scopes_users_to_their_sessions():
    doc = acl("showme", {"alice": "teacher", "bob": "user"})
    assert doc["enabled"] and doc["default_permission"] == "deny"
    rules = {r["id"]: r for r in doc["rules"]}
    assert "showme/v1/dialogue/input/bob-$*" in rules["bob-put"]["key_exprs"]
    assert "showme/v1/demo/alice-$*" in rules["alice-put"]["key_exprs"]
    assert not any("demo" in k for k in rules["bob-put"]["key_exprs"])  # only teachers send demonstrations
    assert not any("sim/reset" in k or "replica" in k for r in doc["rules"] if r["id"].startswith(("alice", "bob"))
                   for k in r["key_exprs"] if r["flows"] == ["ingress"])


@pytest.mark.parametrize("who", ["none", "wrong", "tcp"])
def test_a_client_without_a_login_is_refused(secure_agent, who):
    profile, _ = secure_agent
    got = _zclient(profile, "open", who)
    assert got["opened"] is False and "Unable to connect" in got["error"]


def test_a_user_with_its_login_connects(secure_agent):
    assert _zclient(secure_agent[0], "open", "bob") == {"opened": True, "error": ""}


def test_another_users_login_reaches_nothing_of_alices(secure_agent):
    profile, _store = secure_agent
    witness = subprocess.Popen([sys.executable, ZCLIENT, str(profile), "witness"], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert witness.stdout.readline().strip() == "ready"
        with zenoh.open(config(profile, "client-alice")) as s, \
                Inbox(s, f"{K.prefix}/dialogue/turn/alice-$*") as turns:
            (env,) = request(s, K.dialogue_teach_as("alice"), DialogueStartRequest(), timeout_s=10)
            sid = env.data.session_id
            assert sid.startswith("alice-") and env.data.agent == "agent/sec" and env.data.teaching
            publish(s, K.dialogue_input(sid), DialogueInput(text="Can you move the red block toward the green block?"),
                    session_id=sid)
            ask = turns.get(20).message(DialogueTurn).data
            assert ask.text == "Can you show me what toward means?"
            got = _zclient(profile, "stranger", "bob", sid)
            # bob's own session works, but he may not make the agent forget
            assert got["own_session"].startswith("bob-")
            assert got["forget_reply"] == "Sorry, only a teacher can make me forget what I have learned."
            assert sorted(got["concepts"]) == ["around", "past"]  # his "forget around" in alice's session never arrived
            assert got["teach_own"] == 0 and got["teach_victim"] == 0, got  # zenoh dropped both queries
            # nothing of alice's session reached him; his attempts got no answer
            assert got["victim_turns"] == 0 and not any(sid in k for k in got["heard"]), got["heard"]
            assert got["start_victim"] == "error not_owner", got  # bob's key, alice's id: the agent refuses
            assert got["start_as_victim"] == 0 and got["end_victim"] == 0, got  # alice's keys: zenoh drops the query
            assert got["sim_reset"] == 0, got  # the sim peer would have answered had the query reached it
            # alice's session is untouched: still waiting for her demonstration
            publish(s, K.dialogue_input(sid), DialogueInput(text="how do I show you?"), session_id=sid)
            said = [turns.get(20).message(DialogueTurn).data]
            while said[-1].expects.value == "none":  # the help, then what the agent waits for
                said.append(turns.get(20).message(DialogueTurn).data)
            assert said[-1].expects.value == "demonstration", said
        witness.stdin.close()
        seen = json.loads(witness.stdout.read().splitlines()[-1])
    finally:
        if witness.poll() is None:
            witness.kill()
        witness.wait(timeout=10)
    keys = [k for k, _src in seen]
    bob = got["own_session"]
    assert f"{K.prefix}/dialogue/input/{bob}" in keys  # control: what bob may send arrives
    inputs_to_alice = [src for k, src in seen if k == f"{K.prefix}/dialogue/input/{sid}"]
    assert inputs_to_alice and all(src is None or not src.startswith("chat/bob") for src in inputs_to_alice)
    assert len(inputs_to_alice) == 2, inputs_to_alice  # alice's two, never bob's "cancel"
    assert not any(k.endswith(f"/demo/{sid}") or k.endswith(f"/demo/{bob}") for k in keys), "demos of bob got through"
    assert not any("/replica/concept/" in k for k in keys), "bob's forged replica got through"
    assert not any(k.startswith(f"{K.prefix}/error/agent/") and src != "agent/sec" for k, src in seen)
    # the teaching key: alice's query reached the witness, bob's (his own or alice's) never did
    teach_queries = [k for k, _src in seen if k.startswith("query ")]
    assert teach_queries == [f"query {K.dialogue_teach_as('alice')}"], teach_queries  # alice's one, not bob's two


def _say(s, turns, sid, text):
    publish(s, K.dialogue_input(sid), DialogueInput(text=text), session_id=sid)
    return turns.get(20).message(DialogueTurn).data.text


def test_only_a_teaching_session_changes_concepts(secure_agent):
    """A teacher's plain session (dialogue/start/alice) may not forget; her teaching session
    (dialogue/teach/alice, which the ACL lets only teachers query) may."""
    profile, store = secure_agent
    with zenoh.open(config(profile, "client-alice")) as s, Inbox(s, f"{K.prefix}/dialogue/turn/alice-$*") as turns:
        (plain,) = request(s, K.dialogue_start_as("alice"), DialogueStartRequest(), timeout_s=10)
        assert plain.data.teaching is False
        said = _say(s, turns, plain.data.session_id, "forget past")
        assert said == "Sorry, only a teacher can make me forget what I have learned."
        (env,) = request(s, K.concepts(), timeout_s=10)
        assert "past" in [c.name for c in env.data.concepts]
        (teach,) = request(s, K.dialogue_teach_as("alice"), DialogueStartRequest(), timeout_s=10)
        assert teach.data.teaching is True
        said = _say(s, turns, teach.data.session_id, "forget past")
        assert "past" in said and "only a teacher" not in said, said
        (env,) = request(s, K.concepts(), timeout_s=10)
        assert "past" not in [c.name for c in env.data.concepts]


def test_a_separate_secure_router_with_two_agents(tmp_path):
    """`showme router --secure DIR` and two agents joining it with `showme run --secure DIR --connect`:
    the router's ACL holds for sessions on either agent (bob cannot open a teaching session), and a
    concept alice makes one agent forget is forgotten by the other too."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    profile = tmp_path / "profile"
    make_profile(profile, {"alice": "teacher", "bob": "user"}, endpoint=endpoint)
    for name in ("a0", "a1"):
        with ConceptStore(tmp_path / f"{name}.db") as s:
            s.put(Concept(name="around", roles=("theme", "landmark")))
    procs = []
    try:
        router = subprocess.Popen([SHOWME, "router", "--secure", str(profile)], stdout=subprocess.PIPE,
                                  stderr=open(tmp_path / "router.log", "w"), text=True)
        procs.append(router)
        assert json.loads(router.stdout.readline())["ready"] == "router", (tmp_path / "router.log").read_text()
        for name in ("a0", "a1"):
            procs.append(subprocess.Popen([SHOWME, "run", "--secure", str(profile), "--connect", endpoint, "--store",
                                           str(tmp_path / f"{name}.db"), "--instance", name, "--no-sim", "--no-perform"],
                                          stdout=subprocess.PIPE, stderr=open(tmp_path / f"{name}.log", "w"), text=True))
        for name, proc in zip(("a0", "a1"), procs[1:]):
            line = proc.stdout.readline()
            assert line and json.loads(line)["ready"] == f"agent/{name}", (tmp_path / f"{name}.log").read_text()[-3000:]
        with zenoh.open(config(profile, "client-bob")) as bob:
            for owner in ("bob", "alice"):  # no agent ever sees the query: nothing answers
                try:
                    got = request(bob, K.dialogue_teach_as(owner), DialogueStartRequest(), timeout_s=3,
                                  match_timeout_s=10)
                except TimeoutError:
                    got = []
                assert got == [], got
        with zenoh.open(config(profile, "client-alice")) as s, Inbox(s, f"{K.prefix}/dialogue/turn/alice-$*") as turns:
            agents = set()
            for i in range(12):  # new sessions spread over both agents
                (env,) = request(s, K.dialogue_teach_as("alice"),
                                 DialogueStartRequest(session_id=f"alice-t{i}"), timeout_s=10)
                assert env.data.teaching
                agents.add(env.data.agent)
                if len(agents) == 2:
                    break
            assert agents == {"agent/a0", "agent/a1"}
            said = _say(s, turns, env.data.session_id, "forget around")
            assert "around" in said and "only a teacher" not in said, said
        for name in ("a0", "a1"):  # each agent's own store lost it (replicated on replica/concept)
            def gone(name=name):
                with ConceptStore(tmp_path / f"{name}.db") as st:
                    return st.get("around") is None
            wait_until(gone, 20, f"{name} to forget around")
    finally:
        for proc in procs:
            proc.terminate()
        for proc in procs:
            proc.wait(timeout=30)
