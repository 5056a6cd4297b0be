"""Twenty lessons at once over zenoh against one agent (agent.node.AgentNode, no performer),
one thread per dialogue session: every session completes its own lesson, and no session
hears another's turns (each teaches its own action with its own pair of blocks)."""

import re
import threading

from agent.bus.keys import Keys
from agent.client import Client
from sim.capture import demo_message
from agent.core import synthetic
from paper import paper_group

KEYS = Keys()
ACTIONS = ("around", "toward", "away from", "next to", "past")
PAIRS = (("red", "green"), ("blue", "green"), ("red", "blue"), ("green", "blue"))
COLOURS = re.compile(r"\b(red|green|blue)\b")


def lesson(client, action, theme, landmark, barrier, out):
    (ask,) = client.say(f"move the {theme} block {action} the {landmark} block")
    out["ask"] = ask
    barrier.wait(60)  # every session has asked for its demonstration before any is shown
    turns = client.show(demo_message(synthetic.around(theme, landmark, clockwise=True, wobble=0.25)))
    questions = []
    while turns[-1].act.value == "ask_confirm" and len(questions) < 4:
        questions.append(turns[-1].text)
        turns = client.say("yes")
    if turns[-1].act.value == "ask_confirm":
        questions.append(turns[-1].text)
        turns = client.say("that's enough questions")
    out["questions"] = questions
    out["end"] = turns[-1]


def test_concurrency_twenty_sessions_without_cross_talk(agent_node):
    node, session = agent_node
    plans = [(ACTIONS[i % len(ACTIONS)], *PAIRS[i // len(ACTIONS)]) for i in range(20)]
    assert len(set(plans)) == 20
    barrier = threading.Barrier(20)
    results = [dict() for _ in plans]
    errors = []
    clients = []
    try:
        for _ in plans:
            clients.append(Client(session, KEYS, timeout_s=30).conversation().__enter__())
        assert len({c.sid for c in clients}) == 20

        def work(i):
            try:
                lesson(clients[i], *plans[i], barrier, results[i])
            except BaseException as err:  # reported below, with the session it came from
                errors.append((i, repr(err)))
                barrier.abort()

        threads = [threading.Thread(target=work, args=(i,), daemon=True) for i in range(20)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not any(t.is_alive() for t in threads), "a session did not finish its lesson within 60 s"
        assert not errors, errors
        for (action, theme, landmark), res, client in zip(plans, results, clients):
            assert res["ask"].text == f"Can you show me what {action} means?"
            # the paper's four questions, asked at once
            assert res["questions"][0] == paper_group(theme, landmark, action), (client.sid, action, theme, landmark)
            assert res["end"].expects.value == "utterance" and action in res["end"].text
            for speaker, text in client.transcript:
                assert set(COLOURS.findall(text)) <= {theme, landmark}, (client.sid, speaker, text)
            said = " ".join(t for s, t in client.transcript if s == "agent")
            # a question may say "moving toward" of any action: what is named is what X "means"
            mentioned = {a for a in ACTIONS if re.search(rf"\b{a} means\b", said)}
            assert mentioned == {action}, (client.sid, mentioned, said)
    finally:
        for client in clients:
            client.__exit__(None, None, None)
