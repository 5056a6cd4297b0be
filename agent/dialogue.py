"""The dialogue state machine (DESIGN.md section 3, STYLE.md section 6): acts, expectations, states, events and one declared table.

Pure: no I/O, no clocks. `next_state(state, event)` looks the pair up in TRANSITIONS; a pair
that is not there raises InvalidTransition naming the state and the events allowed there,
which the session turns into a polite reply.

    idle --unknown_concept--> await_demo --demo_started--> recording --demo_done--> verifying
    verifying --answered--> verifying,  verifying --queue_empty/enough--> performing
    idle --known_concept/again--> performing --perform_done--> idle
    recording --demo_unusable/again--> await_demo;  await_demo --demo_unusable--> await_demo
    any state but idle --cancel/timeout--> idle
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import Enum


class Act(str, Enum):
    """What an agent turn does (DESIGN.md section 5); on the bus as dialogue.turn's `act`."""

    ASK_DEMO = "ask_demo"
    ASK_CONFIRM = "ask_confirm"
    INFORM = "inform"
    PERFORM_START = "perform_start"
    PERFORM_DONE = "perform_done"
    EXPLAIN = "explain"
    ERROR = "error"


class Expects(str, Enum):
    """What the agent waits for after a turn; on the bus as dialogue.turn's `expects`."""

    UTTERANCE = "utterance"
    YES_NO = "yes_no"
    DEMONSTRATION = "demonstration"
    NONE = "none"


class State(str, Enum):
    """Where a conversation is."""

    IDLE = "idle"
    AWAIT_DEMO = "await_demo"
    RECORDING = "recording"
    VERIFYING = "verifying"
    PERFORMING = "performing"


class Event(str, Enum):
    """What happened to a conversation."""

    UNKNOWN_CONCEPT = "unknown_concept"
    """A request names an action the agent has not learned: it asks for a demonstration."""
    KNOWN_CONCEPT = "known_concept"
    """A request names a learned action: the agent performs it."""
    DEMO_STARTED = "demo_started"
    """The first typed move of a demonstration, or a whole recording, arrived."""
    DEMO_DONE = "demo_done"
    """The demonstration is complete and usable: mining is done, questions follow."""
    DEMO_UNUSABLE = "demo_unusable"
    """The demonstration cannot be used (too short, nothing moved...): ask for another."""
    ANSWERED = "answered"
    """A yes/no/unknown answer to the current question; more questions remain."""
    QUEUE_EMPTY = "queue_empty"
    """No question left: the concept is stored and performed."""
    ENOUGH = "enough"
    """"That's enough questions": stop asking, store what was confirmed, perform."""
    AGAIN = "again"
    """"Show it again": perform the last action again (idle), or restart a demonstration (recording);
    "here is another one" while questions are asked: a further demonstration (verifying)."""
    PERFORM_DONE = "perform_done"
    """The performance ended (well or not)."""
    CANCEL = "cancel"
    """"Cancel": drop what is going on."""
    TIMEOUT = "timeout"
    """No user turn for too long while the agent waits."""


class InvalidTransition(ValueError):
    """An event that is not allowed in a state; the message names the allowed ones."""

    def __init__(self, state: State, event: Event) -> None:
        allowed = allowed_events(state)
        super().__init__(f"event {event.value!r} is not allowed in state {state.value!r}; "
                         f"allowed: {', '.join(e.value for e in allowed) or 'none'}")
        self.state = state
        """The state the machine was in."""
        self.event = event
        """The event refused."""


TRANSITIONS: Mapping[tuple[State, Event], State] = {
    (State.IDLE, Event.UNKNOWN_CONCEPT): State.AWAIT_DEMO,
    (State.IDLE, Event.KNOWN_CONCEPT): State.PERFORMING,
    (State.IDLE, Event.AGAIN): State.PERFORMING,
    (State.AWAIT_DEMO, Event.DEMO_STARTED): State.RECORDING,
    (State.AWAIT_DEMO, Event.DEMO_UNUSABLE): State.AWAIT_DEMO,
    (State.RECORDING, Event.DEMO_DONE): State.VERIFYING,
    (State.RECORDING, Event.DEMO_UNUSABLE): State.AWAIT_DEMO,
    (State.RECORDING, Event.AGAIN): State.AWAIT_DEMO,
    (State.VERIFYING, Event.ANSWERED): State.VERIFYING,
    (State.VERIFYING, Event.QUEUE_EMPTY): State.PERFORMING,
    (State.VERIFYING, Event.ENOUGH): State.PERFORMING,
    (State.VERIFYING, Event.AGAIN): State.AWAIT_DEMO,
    (State.PERFORMING, Event.PERFORM_DONE): State.IDLE,
    **{(s, Event.CANCEL): State.IDLE for s in State if s is not State.IDLE},
    **{(s, Event.TIMEOUT): State.IDLE for s in State if s is not State.IDLE},
}
"""The whole machine: (state, event) -> next state. Anything else is an InvalidTransition."""


def allowed_events(state: State) -> tuple[Event, ...]:
    """The events TRANSITIONS accepts in `state`, in Event order."""
    return tuple(e for e in Event if (state, e) in TRANSITIONS)


def next_state(state: State, event: Event) -> State:
    """The state after `event` in `state`; InvalidTransition when the table has no such pair."""
    try:
        return TRANSITIONS[(State(state), Event(event))]
    except KeyError:
        raise InvalidTransition(State(state), Event(event)) from None


def reachable(start: State = State.IDLE) -> frozenset[State]:
    """Every state the table can reach from `start` (a check that no state is dead)."""
    seen = {start}
    frontier = [start]
    while frontier:
        s = frontier.pop()
        for (src, _event), dst in TRANSITIONS.items():
            if src is s and dst not in seen:
                seen.add(dst)
                frontier.append(dst)
    return frozenset(seen)
