"""The dialogue state machine's table (agent/dialogue.py)."""

import pytest

from agent.dialogue import TRANSITIONS, Event, InvalidTransition, State, allowed_events, next_state, reachable


@pytest.mark.parametrize("state,event,expected", [
    (State.IDLE, Event.UNKNOWN_CONCEPT, State.AWAIT_DEMO),
    (State.IDLE, Event.KNOWN_CONCEPT, State.PERFORMING),
    (State.IDLE, Event.AGAIN, State.PERFORMING),
    (State.AWAIT_DEMO, Event.DEMO_STARTED, State.RECORDING),
    (State.AWAIT_DEMO, Event.DEMO_UNUSABLE, State.AWAIT_DEMO),
    (State.RECORDING, Event.DEMO_DONE, State.VERIFYING),
    (State.RECORDING, Event.DEMO_UNUSABLE, State.AWAIT_DEMO),
    (State.RECORDING, Event.AGAIN, State.AWAIT_DEMO),
    (State.VERIFYING, Event.ANSWERED, State.VERIFYING),
    (State.VERIFYING, Event.QUEUE_EMPTY, State.PERFORMING),
    (State.VERIFYING, Event.ENOUGH, State.PERFORMING),
    (State.VERIFYING, Event.AGAIN, State.AWAIT_DEMO),
    (State.PERFORMING, Event.PERFORM_DONE, State.IDLE),
])
def test_dialogue_table_rows(state, event, expected):
    assert next_state(state, event) is expected


def test_dialogue_every_state_reachable():
    assert reachable(State.IDLE) == frozenset(State)


@pytest.mark.parametrize("state", [s for s in State if s is not State.IDLE])
@pytest.mark.parametrize("event", [Event.CANCEL, Event.TIMEOUT])
def test_dialogue_cancel_and_timeout_from_everywhere(state, event):
    assert next_state(state, event) is State.IDLE


@pytest.mark.parametrize("state", list(State))
def test_dialogue_every_state_can_get_back_to_idle(state):
    assert State.IDLE in reachable(state)


def test_dialogue_invalid_transition_names_allowed_events():
    with pytest.raises(InvalidTransition) as err:
        next_state(State.IDLE, Event.DEMO_DONE)
    text = str(err.value)
    assert "'demo_done'" in text and "'idle'" in text
    assert "unknown_concept" in text and "known_concept" in text
    assert err.value.state is State.IDLE and err.value.event is Event.DEMO_DONE


def test_dialogue_allowed_events_agree_with_table():
    for state in State:
        for event in Event:
            assert (event in allowed_events(state)) == ((state, event) in TRANSITIONS)


def test_dialogue_states_and_events_are_wire_strings():
    assert [s.value for s in State] == ["idle", "await_demo", "recording", "verifying", "performing"]
    assert next_state("verifying", "enough") is State.PERFORMING
