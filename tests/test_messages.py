"""Bus messages (agent/bus/messages.py), after Wyoming's tests/test_eventable.py."""

from __future__ import annotations

import json

import pytest

from agent.bus import messages as m

POSE = m.ObjectPose(id="red", colour="red", size=0.05, position=(0.1, -0.2, 0.025),
                    orientation=(0.0, 0.0, 0.0, 1.0), yaw=0.0)
FRAME = m.ScenePoses(t=1.5, objects=(POSE, m.ObjectPose(id="green", colour="#00ff00", size=0.05,
                                                         position=(0.0, 0.0, 0.025))))
MOVE = m.Step(op=m.StepOp.MOVE, obj="red", x=0.1, y=0.2)
ROTATE = m.Step(op=m.StepOp.ROTATE, obj="red", angle=1.57)
SCENE = {"schema": 1, "table": {"size": [1.2, 0.9]}, "block_size": 0.05,
         "objects": [{"id": "red", "colour": "red", "position": [0.0, 0.0]}]}

EXAMPLES = {
    "dialogue.start": m.DialogueStartRequest(session_id="s1"),
    "dialogue.started": m.DialogueStarted(session_id="s1"),
    "dialogue.input": m.DialogueInput(text="move the red block", modality=m.Modality.SPEECH, confidence=0.8),
    "dialogue.turn": m.DialogueTurn(text="Is the green block always static?", act=m.Act.ASK_CONFIRM,
                                    expects=m.Expects.YES_NO,
                                    question=m.Question(template="always", feature="mos", roles=("landmark",),
                                                        binding={"landmark": "green"}, op="=", value="s",
                                                        confidence=0.9)),
    "dialogue.state": m.DialogueState(state="verifying", previous="recording"),
    "dialogue.end": m.DialogueEnd(session_id="s1"),
    "dialogue.ended": m.DialogueEnded(session_id="s1", n_turns=7),
    "audio.chunk": m.AudioChunk(kind=m.AudioKind.CHUNK, seq=3, sample_offset=4800, session_id="s1"),
    "asr.transcript": m.AsrTranscript(text="yes", words=(m.Word(word="yes", conf=0.97, start=0.1, end=0.4),),
                                      is_final=True),
    "scene.poses": FRAME,
    "demo": m.DemoMessage(frames=(FRAME, FRAME), binding={"theme": "red", "landmark": "green"}),
    "sim.reset": m.SimReset(scene=SCENE),
    "sim.state": m.SimState(scene=SCENE, poses=FRAME),
    "sim.execute": m.SimExecute(steps=(MOVE, ROTATE)),
    "sim.progress": m.SimProgress(step=0, n_steps=2, frame=FRAME),
    "sim.result": m.SimResult(status="collision", steps=(
        m.StepResult(index=0, step=MOVE, status="ok", final=(0.1, 0.2, 0.0)),
        m.StepResult(index=1, step=ROTATE, status="collision", collided_with="green", pushed=("green",),
                     message="'green' is in the way")), trajectory=(FRAME,)),
    "demo.understood": m.UnderstoodDemo(concept="around", binding={"theme": "red", "landmark": "green"},
                                        frames=(FRAME, FRAME), n_frames=90),
    "demo.setup": m.DemoSetup(concept="around", frame=FRAME, table=(1.2, 0.9), placed=("red",)),
    "performance": m.Performance(concept="around", binding={"theme": "red", "landmark": "green"}, ok=True,
                                 message="checked", steps=(m.StepResult(index=0, step=MOVE, status="ok",
                                                                        final=(0.1, 0.2, 0.0)),),
                                 trajectory=(FRAME, FRAME)),
    "sim.drag": m.SimDrag(kind=m.DragKind.PRESS, x=-0.15, y=0.0, obj="red"),
    "concept.list": m.ConceptList(concepts=(m.ConceptSummary(name="slide around", key="slide_around",
                                                             roles=("theme", "landmark")),)),
    "concept.doc": m.ConceptDoc(concept={"schema": 1, "name": "slide around", "roles": ["theme", "landmark"]}),
    "info": m.Info(version="0.1.0", role="sim", capabilities=("sim_reset",), models={"physics": "pybullet"}),
    "error": m.Error(code="bad_scene", message="objects overlap", context={"key": "showme/v1/sim/reset"}),
    "replica.session": m.ReplicaSession(session_id="alice-1", owner="agent/a1", seq=3, snapshot={"state": "idle"}),
    "replica.concept": m.ReplicaConcept(name="around", updated_ms=1765739522000, concept=None),
}


@pytest.mark.parametrize("type_name", sorted(m.PAYLOAD_TYPES))
def test_messages_round_trip_every_payload_type(type_name):
    msg = EXAMPLES[type_name]  # a type without an example fails here
    assert type(msg) is m.PAYLOAD_TYPES[type_name]
    raw = m.encode(msg, session_id="s1", turn=4, reply_to="abc", source="sim/t1")
    env = m.decode(raw)
    assert env.type == type_name
    assert env.data == msg
    assert (env.session_id, env.turn, env.reply_to, env.source, env.schema) == ("s1", 4, "abc", "sim/t1", 1)
    doc = json.loads(raw)
    assert list(doc) == list(m.ENVELOPE_FIELDS)
    assert m.encode(env.data, msg_id=env.id, ts_ms=env.ts_ms, session_id="s1", turn=4, reply_to="abc",
                    source="sim/t1") == raw


def test_messages_examples_cover_exactly_the_table():
    assert set(EXAMPLES) == set(m.PAYLOAD_TYPES)


def _env(data, **over):
    doc = {"type": "dialogue.input", "schema": 1, "id": "x1", "ts_ms": 1, "session_id": None, "turn": None,
           "reply_to": None, "source": None, "data": data}
    doc.update(over)
    return json.dumps(doc).encode()


BAD = [
    (b"", "bad_json"),
    (b"\xff\xfe{}", "bad_json"),
    (b"{not json", "bad_json"),
    (b'{"a": NaN}', "bad_json"),
    (b'[1e999]', "bad_json"),
    (b"[" * 100000 + b"]" * 100000, "bad_json"),
    (b"[1, 2]", "bad_envelope"),
    (b'"text"', "bad_envelope"),
    (b"{}", "bad_envelope"),
    (_env({"text": "hi"}, extra=1), "bad_envelope"),
    (_env({"text": "hi"}, id=5), "bad_envelope"),
    (_env({"text": "hi"}, ts_ms="now"), "bad_envelope"),
    (_env({"text": "hi"}, turn=True), "bad_envelope"),
    (_env({"text": "hi"}, schema="1"), "bad_envelope"),
    (_env({"text": "hi"}, schema=2), "bad_schema"),
    (_env({"text": "hi"}, type="dialogue.inptu"), "unknown_type"),
    (_env({"text": "hi"}, type=None), "bad_envelope"),
    (_env({}), "bad_payload"),
    (_env({"text": 3}), "bad_payload"),
    (_env({"text": "hi", "modality": "telepathy"}), "bad_payload"),
    (_env({"text": "hi", "confidence": "high"}), "bad_payload"),
    (_env({"text": "hi", "confidence": True}), "bad_payload"),
    (_env({"text": "hi", "colour": "red"}), "bad_payload"),
    (_env([1, 2]), "bad_payload"),
    (_env({"steps": [{"op": "move", "obj": "red", "x": 1}]}, type="sim.execute"), "bad_payload"),
    (_env({"steps": [{"op": "jump", "obj": "red"}]}, type="sim.execute"), "bad_payload"),
    (_env({"steps": {"op": "move"}}, type="sim.execute"), "bad_payload"),
    (_env({"t": 0, "objects": [{"id": "r", "colour": "red", "size": 1, "position": [1, 2]}]}, type="scene.poses"),
     "bad_payload"),
    (_env({"t": 0, "objects": [{"id": "r", "colour": "red", "size": 1, "position": [1, 2, 10 ** 400]}]},
          type="scene.poses"), "bad_payload"),
    (b" " * (m.MAX_BYTES + 1), "too_large"),
]


@pytest.mark.parametrize("raw,code", BAD, ids=[f"{i}-{c}" for i, (_, c) in enumerate(BAD)])
def test_messages_bad_bytes_give_coded_errors(raw, code):
    with pytest.raises(m.MessageError) as info:
        m.decode(raw)
    assert info.value.code == code
    assert info.value.code in m.ERROR_CODES


def test_messages_unknown_type_lists_the_known_ones():
    with pytest.raises(m.MessageError) as info:
        m.decode(_env({}, type="nope"))
    assert "dialogue.input" in info.value.message and "sim.execute" in info.value.message


@pytest.mark.parametrize("data,field", [({"text": "hi", "colour": "red"}, "colour"), ({}, "text"),
                                        ({"text": "hi", "confidence": "high"}, "confidence")])
def test_messages_bad_payload_names_the_field(data, field):
    with pytest.raises(m.MessageError) as info:
        m.decode(_env(data))
    assert field in info.value.message
    assert info.value.context["field"] == field


def test_messages_nested_field_path_is_named():
    raw = _env({"steps": [{"op": "move", "obj": "red", "x": 0.1, "y": "far"}]}, type="sim.execute")
    with pytest.raises(m.MessageError, match=r"steps\[0\]\.y"):
        m.decode(raw)


def test_messages_expect_gives_wrong_type():
    raw = m.encode(m.DialogueInput(text="hi"))
    with pytest.raises(m.MessageError) as info:
        m.decode(raw, expect=m.SimExecute)
    assert info.value.code == "wrong_type"
    assert m.decode(raw, expect=(m.SimExecute, m.DialogueInput)).type == "dialogue.input"


def test_messages_demo_limit_is_larger_than_default():
    frames = tuple(m.ScenePoses(t=i / 30, objects=(POSE,)) for i in range(9000))
    raw = m.encode(m.DemoMessage(frames=frames, binding={"theme": "red"}))
    assert m.MAX_BYTES < len(raw) < m.DEMO_MAX_BYTES
    assert len(m.decode(raw, max_bytes=m.DEMO_MAX_BYTES).data.frames) == 9000
    assert len(m.decode(raw, max_bytes=None).data.frames) == 9000  # its own type's limit
    with pytest.raises(m.MessageError) as info:
        m.decode(raw)
    assert info.value.code == "too_large"
    poses = m.encode(m.ScenePoses(t=0.0, objects=tuple(POSE for _ in range(12000))), max_bytes=m.DEMO_MAX_BYTES)
    with pytest.raises(m.MessageError, match="too_large"):
        m.decode(poses, max_bytes=None)  # a frame never gets the demo's limit
    big_poses = m.ScenePoses(t=0.0, objects=tuple(POSE for _ in range(12000)))
    with pytest.raises(m.MessageError, match="too_large"):
        m.encode(big_poses)


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_messages_encode_refuses_non_json_numbers(value):
    with pytest.raises(m.MessageError) as info:
        m.encode(m.ScenePoses(t=value))
    assert info.value.code == "bad_payload"


@pytest.mark.parametrize("data", [
    {"type": "dialogue.input", "data": {"text": "hi", "confidence": 5}},
    {"type": "dialogue.input", "data": {"text": "hi", "confidence": -0.1}},
    {"type": "audio.chunk", "data": {"kind": "chunk", "seq": -1, "sample_offset": 0}},
    {"type": "audio.chunk", "data": {"kind": "chunk", "seq": 0, "sample_offset": 0, "rate": 0}},
    {"type": "asr.transcript", "data": {"text": "yes", "words": [{"word": "yes", "conf": 1.5, "start": 0, "end": 1}]}},
])
def test_messages_documented_ranges_are_checked(data):
    doc = {"schema": 1, "id": "x", "ts_ms": 1, "session_id": None, "turn": None, "reply_to": None, "source": None,
           **data}
    with pytest.raises(m.MessageError, match="must be") as info:
        m.decode(json.dumps(doc).encode())
    assert info.value.code == "bad_payload"


def test_messages_encoding_string_carries_type_and_schema():
    assert m.encoding_of("dialogue.input") == "application/json;showme.dialogue.input/1"


def test_messages_enums_are_strings_on_the_wire():
    doc = json.loads(m.encode(EXAMPLES["dialogue.turn"]))
    assert doc["data"]["act"] == "ask_confirm" and doc["data"]["expects"] == "yes_no"
    assert [a.value for a in m.Act] == ["ask_demo", "ask_confirm", "inform", "perform_start", "perform_done",
                                        "explain", "error"]
    assert [e.value for e in m.Expects] == ["utterance", "yes_no", "demonstration", "none"]


def test_messages_step_to_op_is_the_executor_form():
    assert MOVE.to_op() == {"op": "move", "obj": "red", "x": 0.1, "y": 0.2}
    assert ROTATE.to_op() == {"op": "rotate", "obj": "red", "angle": 1.57}


def test_messages_decode_error_of_a_non_error_body():
    assert m.decode_error(b"Timeout").code == "bad_reply"
    assert m.decode_error(m.error_body("no_scene", "reset first")).code == "no_scene"
