"""A third-party client of `showme run` that uses only the client library (agent.client): the paper's
dialogue. Run: python tests/client_paper.py ENDPOINT DEMO.json; prints one JSON object on stdout.

DEMO.json is the `data` object of a `demo` message (docs/api.md). The agent is asked to move the red
block around the green block, shown the demonstration, answers "yes" to the paper's four questions
(asked at once) and says "that's enough questions"; then what it understood and what it did are read from the performance and understood keys.
"""

import dataclasses
import json
import sys

from agent.client import Client


def main(endpoint: str, demo_path: str) -> dict:
    with open(demo_path, encoding="utf-8") as f:
        demo = json.load(f)
    out = {"turns": []}
    with Client.connect(endpoint, timeout_s=120) as client, client.conversation() as chat:
        reply = chat.say("Can you move the red block around the green block?")
        out["ask"] = reply.text
        reply = chat.show(demo)
        questions = []
        while reply.expects.value == "yes_no" and len(questions) < 1:  # the paper's four at once, then enough
            questions.append({"text": reply[-1].text, "question": dataclasses.asdict(reply.question)})
            reply = chat.say("yes")
        if reply.expects.value == "yes_no":
            reply = chat.say("that's enough questions")
        out["questions"] = questions
        out["turns"] = [{"act": t.act.value, "text": t.text, "expects": t.expects.value} for t in reply]
        perf, seen = chat.performance, chat.understood
        out["performance"] = None if perf is None else {
            "concept": perf.concept, "ok": perf.ok, "binding": perf.binding, "n_steps": len(perf.steps),
            "n_frames": len(perf.trajectory), "objects": [o.id for o in perf.trajectory[0].objects] if perf.trajectory else []}
        out["understood"] = None if seen is None else {
            "concept": seen.concept, "binding": seen.binding, "n_frames": seen.n_frames, "n_key": len(seen.frames)}
        out["states"] = chat.states
        out["concepts"] = [c.name for c in client.concepts()]
        out["agent"] = chat.agent
    heavy = sorted(m for m in ("numpy", "spacy", "pybullet", "vosk", "agent.node", "agent.session", "sim", "nlu")
                   if m in sys.modules)
    out["heavy_modules"] = heavy
    return out


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1], sys.argv[2])))
