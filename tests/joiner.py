"""A second client in its own process that joins a session by its id and shows a demonstration
(for tests/test_client.py):

    python tests/joiner.py ENDPOINT SESSION_ID DEMO.json

Prints one JSON line, {"resumed": bool, "reply": text, "expects": ...}, its reply to the
demonstration; then waits until stdin closes and stops listening without ending the session.
Not a test module (no test_ prefix)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agent.client import Client  # noqa: E402


def main(endpoint: str, sid: str, demo_path: str) -> None:
    demo = json.loads(Path(demo_path).read_text())
    with Client.connect(endpoint, timeout_s=60) as client:
        chat = client.conversation(session_id=sid)
        reply = chat.show(demo["data"] if "data" in demo else demo)
        print(json.dumps({"resumed": chat.resumed, "reply": reply.text, "expects": reply.expects.value}), flush=True)
        sys.stdin.read()
        chat.close()


if __name__ == "__main__":
    main(*sys.argv[1:4])
