"""A bare dialogue client for the service tests (tests/test_service.py, test_durability.py,
test_scaleout.py): subscribes to every session's turns (dialogue/turn/*) and collects a session's
turns up to the one that expects input; the tests read its inboxes' arrival times. Integrators use
agent.client; not a test module."""

from __future__ import annotations

from typing import Any

import zenoh

from agent.bus.keys import ANY, Keys
from agent.bus.messages import DialogueEnd, DialogueInput, DialogueStartRequest, DialogueTurn, Expects
from agent.bus.node import Inbox, RemoteError, alive_peers, publish, request, wait_until
from agent.core.concepts import Demonstration
from sim.capture import demo_message

DEFAULT_TURN_TIMEOUT_S = 60.0


class DialogueClient:
    """One dialogue session with an agent, from the client's side (what `showme chat` and tests use)."""

    def __init__(self, session: zenoh.Session, keys: Keys | None = None, *, session_id: str | None = None,
                 timeout_s: float = DEFAULT_TURN_TIMEOUT_S) -> None:
        self.session = session
        self.keys = keys or Keys()
        self.requested_id = session_id
        self.timeout_s = timeout_s
        self.sid: str | None = None
        self.turns: Inbox | None = None
        self.states: Inbox | None = None
        self.errors: Inbox | None = None
        self.transcript: list[tuple[str, str]] = []
        """(speaker, text) of the whole conversation: speaker 'user' or 'agent'."""

    def __enter__(self) -> "DialogueClient":
        wait_until(lambda: any(r == "agent" for r, _ in alive_peers(self.session, self.keys, timeout_s=1.0)),
                   self.timeout_s, "an agent on the bus")
        # Subscribe before the session exists so that its first state is not missed.
        self.turns = Inbox(self.session, self.keys.dialogue_turn(ANY)).__enter__()
        self.states = Inbox(self.session, self.keys.dialogue_state(ANY)).__enter__()
        self.errors = Inbox(self.session, self.keys.error("agent", ANY)).__enter__()
        (env,) = request(self.session, self.keys.dialogue_start(), DialogueStartRequest(session_id=self.requested_id),
                         timeout_s=self.timeout_s)
        self.sid = env.data.session_id
        return self

    def __exit__(self, *exc: object) -> None:
        if self.sid is not None:
            try:
                request(self.session, self.keys.dialogue_end(), DialogueEnd(session_id=self.sid), timeout_s=5.0,
                        match_timeout_s=1.0)
            except (RemoteError, TimeoutError, zenoh.ZError):
                pass
        for inbox in (self.turns, self.states, self.errors):
            if inbox is not None:
                inbox.__exit__()

    def _mine(self, item: Any) -> bool:
        return item.key.rsplit("/", 1)[-1] == self.sid

    def collect(self) -> list[DialogueTurn]:
        """Agent turns up to the one that waits for the user (expects something)."""
        out: list[DialogueTurn] = []
        while True:
            item = self.turns.wait_for(self._mine, self.timeout_s, f"the agent's turn in session {self.sid}")
            turn = item.message(DialogueTurn).data
            out.append(turn)
            if turn.text:
                self.transcript.append(("agent", turn.text))
            if turn.expects != Expects.NONE:
                return out

    def say(self, text: str) -> list[DialogueTurn]:
        """Send one utterance; the agent's turns in reply."""
        self.transcript.append(("user", text))
        publish(self.session, self.keys.dialogue_input(self.sid), DialogueInput(text=text), session_id=self.sid)
        return self.collect()

    def show(self, demo: Demonstration) -> list[DialogueTurn]:
        """Send a whole recorded demonstration on demo/<sid>; the agent's turns in reply."""
        self.transcript.append(("user", f"[demonstrates: {demo.n_frames} frames, {demo.source or 'recording'}]"))
        publish(self.session, self.keys.demo(self.sid), demo_message(demo), session_id=self.sid)
        return self.collect()

    def confirm_all(self, turns: list[DialogueTurn], answer: str = "yes", limit: int = 12) -> list[DialogueTurn]:
        """Answer every yes/no question from `turns` (the reply that asked the first) on, whatever the
        question policy asks; the agent's reply to the last answer."""
        for _ in range(limit):
            if turns[-1].expects != Expects.YES_NO:
                return turns
            turns = self.say(answer)
        raise AssertionError(f"still asking after {limit} answers: {turns[-1].text}")

    def state_names(self) -> list[str]:
        """States published for this session so far (drains the inbox)."""
        return [i.message().data.state for i in self.states.drain() if self._mine(i)]


